# The two commands of the README. Each one sets the machine up first (scripts/setup.sh).
.PHONY: setup serve test lint bench segmenter

VENV ?= .venv

setup:
	@./scripts/setup.sh

## Run the service on its embedded default (SQLite file, in-process jobs) at http://127.0.0.1:8000
serve: setup
	$(VENV)/bin/loom serve

## Run the whole test suite
test: setup
	$(VENV)/bin/python -m pytest -q

lint: setup
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check . && $(VENV)/bin/mypy

## Every benchmark, one after the other (figures recorded in docs/BENCHMARKS.md)
bench: setup
	$(VENV)/bin/python bench/uniqueness.py
	$(VENV)/bin/python bench/matching.py
	$(VENV)/bin/python bench/stereo.py
	$(VENV)/bin/python bench/stereo_lengths.py
	$(VENV)/bin/python bench/real_masks.py
	$(VENV)/bin/python bench/instances.py
	$(VENV)/bin/python bench/scene.py
	$(VENV)/bin/python bench/scene_views.py
	$(VENV)/bin/python bench/service.py
	$(VENV)/bin/python bench/guards.py

## Rebuild the shipped cable segmenter from the dev split (docs/SEGMENTER.md; 72.5 minutes timed on this 2-core machine)
LOOM_DATA ?= ../shared/data
segmenter: setup
	$(VENV)/bin/loom segmenter train --datasets $(LOOM_DATA)/cvf-dlo --init scratch \
		--width 32 --epochs 40 --seed 0 --threads 1 --precision fp32 \
		-o perception/image/models/cable_segmenter.onnx

"""What a Loom segmenter file says of itself: its inference settings, its record, its weights.

The keys live in the ONNX file's ``metadata_props`` (strings), so that any ONNX runtime can
read them and a model never travels without the normalisation it was trained with: a network
fed 0–255 BGR where it learnt normalised RGB answers confidently and wrongly.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final, Literal

__all__ = [
    "FORMAT",
    "RECORD_KEY",
    "WEIGHTS_KEY",
    "InferenceSettings",
    "metadata_props",
    "settings_from_metadata",
]

#: ``loom.format``: files with this value carry the keys below.
FORMAT: Final = "loom-cable-segmenter/1"
#: How the model was trained (data, configuration, held-out scores), JSON.
RECORD_KEY: Final = "loom.record"
#: The trained weights, an ``.npz`` archive in base64 (for ``--init default``).
WEIGHTS_KEY: Final = "loom.weights"


@dataclass(frozen=True, slots=True)
class InferenceSettings:
    """How :class:`~perception.image.model.OnnxMaskModel` feeds the network and reads it."""

    mean: tuple[float, float, float] = (0.5, 0.5, 0.5)
    std: tuple[float, float, float] = (0.25, 0.25, 0.25)
    rgb: bool = True
    stride: int = 16
    output: Literal["auto", "logit", "probability"] = "logit"
    threshold: float = 0.5
    #: Images whose longer side exceeds this are resized down to it before the network (the
    #: scales it was trained at), and its answer resized back.
    max_side: int = 1024


def metadata_props(
    settings: InferenceSettings, record: Mapping[str, Any], weights: str
) -> dict[str, str]:
    """The ``metadata_props`` of an exported segmenter."""
    return {
        "loom.format": FORMAT,
        "loom.mean": json.dumps(list(settings.mean)),
        "loom.std": json.dumps(list(settings.std)),
        "loom.rgb": json.dumps(settings.rgb),
        "loom.stride": str(settings.stride),
        "loom.output": settings.output,
        "loom.threshold": repr(settings.threshold),
        "loom.max_side": str(settings.max_side),
        RECORD_KEY: json.dumps(record, sort_keys=True),
        WEIGHTS_KEY: weights,
    }


def settings_from_metadata(props: Mapping[str, str]) -> InferenceSettings | None:
    """The settings a file declares, or ``None`` for a file that is not a Loom segmenter.

    Raises
    ------
    ValueError
        The file says it is one but a value cannot be read.
    """
    if props.get("loom.format") != FORMAT:
        return None
    try:
        mean = tuple(float(v) for v in json.loads(props["loom.mean"]))
        std = tuple(float(v) for v in json.loads(props["loom.std"]))
        output = props["loom.output"]
        if len(mean) != 3 or len(std) != 3 or output not in ("auto", "logit", "probability"):
            raise ValueError("mean/std need 3 values, output auto|logit|probability")
        return InferenceSettings(
            mean=(mean[0], mean[1], mean[2]),
            std=(std[0], std[1], std[2]),
            rgb=bool(json.loads(props["loom.rgb"])),
            stride=int(props["loom.stride"]),
            output=output,  # type: ignore[arg-type]
            threshold=float(props["loom.threshold"]),
            max_side=int(props["loom.max_side"]),
        )
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise ValueError(f"unreadable segmenter metadata: {exc}") from exc

#!/usr/bin/env bash
# Set up Loom on a fresh machine: system libraries, a virtual environment, the package.
# Idempotent and quick when nothing changed. Used by `make serve` and `make test`.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${LOOM_VENV:-.venv}

# --- Python >= 3.11 ------------------------------------------------------------
PYTHON=""
for candidate in python3.13 python3.12 python3.11 python3; do
  if command -v "$candidate" >/dev/null 2>&1 &&
     "$candidate" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
    PYTHON=$candidate; break
  fi
done
if [ -z "$PYTHON" ]; then
  echo "setup: Loom needs Python >= 3.11 with venv (Debian: apt-get install python3 python3-venv)" >&2
  exit 1
fi

# --- System libraries the wheels load ---------------------------------------------
# open3d links libusb-1.0 (Debian package libusb-1.0-0).
missing=()
ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0' || missing+=(libusb-1.0-0)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing system packages: ${missing[*]}"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
  else
    echo "setup: missing system packages: ${missing[*]}" >&2
    echo "       install them as root, e.g.: sudo apt-get install ${missing[*]}" >&2
    exit 1
  fi
fi

# --- Virtual environment and the package (re-installed when pyproject changes) ----------
if [ ! -x "$VENV/bin/python" ]; then
  "$PYTHON" -m venv "$VENV"
fi
stamp="$VENV/.loom-installed"
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "setup: installing Loom and its dependencies into $VENV (first time: a few minutes)"
  "$VENV/bin/python" -m pip install -q --upgrade pip
  # the training extra too: the tests train tiny segmenters (torch, CPU build)
  "$VENV/bin/python" -m pip install -q -e '.[dev,train]'
  echo "$want" > "$stamp"
fi

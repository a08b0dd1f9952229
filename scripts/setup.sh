#!/usr/bin/env bash
# Idempotent set-up: system packages through apt, then the project and its
# dependencies in .venv/. Fast when everything is already there (a stamp file
# records what was installed).
set -euo pipefail
cd "$(dirname "$0")/.."

stamp=.venv/.setup-stamp
want=$(cat pyproject.toml scripts/*.sh | sha256sum | cut -c1-16)
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    exit 0
fi

bash scripts/system-packages.sh

if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
py=.venv/bin/python
$py -m pip install -q --upgrade pip
# Keep a torch that is already there (a user's CUDA build); otherwise take
# RIEMANN_TORCH, by default the CPU build this project is tested with.
if ! $py -c "import torch" 2>/dev/null; then
    $py -m pip install -q "${RIEMANN_TORCH:-torch==2.13.0}"
fi
$py -m pip install -q -e ".[dev]"
PYTHON=$py bash scripts/setup-sim.sh
echo "$want" >"$stamp"

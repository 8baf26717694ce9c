#!/usr/bin/env bash
# Create (once) the project's virtual environment in .venv and install the project into it.
# torch is installed first, pinned to the CPU build 2.13.0, so that stable-baselines3 does not
# pull a multi-GB CUDA build; the project's own requirement is a range 2.13.0 satisfies.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
# shellcheck disable=SC1091
. .venv/bin/activate
python -m pip install -q --disable-pip-version-check --upgrade pip >/dev/null
if ! python -c "import torch" >/dev/null 2>&1; then
    python -m pip install -q --disable-pip-version-check "torch==2.13.0"
fi
python -m pip install -q --disable-pip-version-check -e ".[rl,studies,dev]"
# plotly.js's partial bundles for quadcosim view (optional: needs npm; the pages open faster with them)
bash scripts/plotly_bundles.sh || true

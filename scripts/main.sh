#!/usr/bin/env bash
# The main job: build the FMU(s), run the paper's scenarios and regenerate results/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
# shellcheck disable=SC1091
. .venv/bin/activate
export MPLBACKEND=Agg PYTHONHASHSEED=0 OMP_NUM_THREADS=1
quadcosim build-fmu --out build/PlanarQuadrotor.fmu
quadcosim paper --out results/paper          # every paper scenario: results/paper/<name>/, summary.md

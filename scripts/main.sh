#!/usr/bin/env bash
# The main job: build the FMUs, run the paper's scenarios and regenerate results/.
#   results/paper/    every paper scenario (per-run folders are git-ignored; summary.md is committed)
#   results/report/   REPORT.md + every figure and table of the paper (quadcosim report)
#   results/ppo/      evaluation of the committed PPO policy through the co-simulation master, beside PD
#   results/controllers/  PD, PID, LQR, MPC and PPO on the same tasks (quadcosim benchmark-controllers)
#   results/studies/  Dask sweeps (region of attraction, gain tuning, robustness) and a flight animation
#   build/crosscheck/  FMI Cross-Check artefacts of the plant FMU (not committed: they hold the FMU itself)
# Retraining the policy is not part of the main job (about 25 minutes): see results/ppo/README.md.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
# shellcheck disable=SC1091
. .venv/bin/activate
export MPLBACKEND=Agg PYTHONHASHSEED=0 OMP_NUM_THREADS=1
# about 16 minutes on two quiet cores (its steps' figures: the two fine maps 305 s and 344 s, the controller benchmark
# 68 s, 2026-12-22; the whole job was not timed end to end); each step says how long it took
START=$SECONDS
LAST=$SECONDS
step() {
    if [ "$LAST" -ne "$START" ] || [ "$SECONDS" -ne "$START" ]; then
        printf '   (%d s; %d s since the start)\n' "$((SECONDS - LAST))" "$((SECONDS - START))"
    fi
    LAST=$SECONDS
    printf '\n== %s\n' "$*"
}
printf 'the main job: builds the FMUs and regenerates results/ (about 16 minutes on two quiet cores)\n'

step "build the FMUs"
quadcosim build-fmu --out build/PlanarQuadrotor.fmu
quadcosim build-fmu --native --out build/PlanarQuadrotorNative.fmu

step "the paper's scenarios"
quadcosim paper --out results/paper

step "the paper regenerated (REPORT.md)"
quadcosim report --out results/report

step "the committed PPO policy against PD (native plant FMU, ~20 s of CPU)"
quadcosim evaluate --policy results/ppo/policy --episodes 100 --seed 12345 --out results/ppo

step "the robust (domain-randomised) policy, and the nominal policy on its randomised episodes"
quadcosim evaluate --policy results/ppo/robust/policy --episodes 100 --seed 12345 --no-plots --out results/ppo/robust
# (into the git-ignored runs/: the evaluation records its command line, so the folder is a relative one)
quadcosim evaluate --policy results/ppo/policy --episodes 100 --seed 12345 --out runs/nom_on_dr --no-plots \
    --episode-env '{"mass_range": 0.15, "inertia_range": 0.15, "wind_max": 0.2}'
cp runs/nom_on_dr/evaluation.json results/ppo/robust/nominal_policy_on_dr_episodes.json
cp runs/nom_on_dr/evaluation.txt results/ppo/robust/nominal_policy_on_dr_episodes.txt

step "controller benchmark: PD, PID, LQR, MPC, PPO and PPO-track (2418 co-simulations, about 70 s on two quiet cores)"
quadcosim benchmark-controllers --out results/controllers --workers 2

step "studies on Dask (native plant FMU; the two fine maps 5-6 min each on two quiet cores)"
# the two fine region-of-attraction maps are 99,856 points each (native plant, compiled loop; their tables are
# not committed, their journals let an interrupted main job resume them): docs/studies.md, benchmarks/RESULTS.md
for s in region_of_attraction region_of_attraction_motor_limits gain_tuning robustness \
         region_of_attraction_fine region_of_attraction_fine_motor_limits; do
    quadcosim sweep "scenarios/sweeps/$s.yaml" --workers 2 --out "results/studies/$s"
done
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
quadcosim run scenarios/paper/step_xy.yaml --out "$tmp/step_xy"
quadcosim run scenarios/thrust_limited_step.yaml --out "$tmp/limited"
quadcosim animate "$tmp/step_xy" --overlay "$tmp/limited" --label "PD, no limits" --label "PD, F1, F2 <= 1.2 N" \
    --out results/studies/flight_step_xy.gif --fps 10 --duration 5 --size 320

step "FMI Cross-Check artefacts"
quadcosim export-crosscheck --out build/crosscheck

step "done: results/ regenerated in $((SECONDS - START)) s"
# committed results hold no timestamps, wall times or absolute paths (run logs: build/, results/studies/*/run-log.json):
# from a clean clone this lists nothing unless the code or the FMU's sources changed what they compute
if git rev-parse --git-dir >/dev/null 2>&1; then
    changed="$(git status --porcelain -- results)"
    if [ -z "$changed" ]; then echo "results/: unchanged"; else printf 'results/ changed:\n%s\n' "$changed"; fi
fi

#!/usr/bin/env bash
# Reproduces the QuadraTot report: Table 1 and Fig. 2-10 from the real robot's logs, then every
# strategy from the three starting vectors on the calibrated MuJoCo simulator and on the
# Gaussian bump (10 seeds per cell, sessions/quadratot_comparison.yaml), the reports, and the
# generated tables of docs/quadratot.md (the calibration points, the comparison beside Table 1).
#   bash recipes/quadratot/reproduce.sh           # from the repository root
#   FIT=1 bash recipes/quadratot/reproduce.sh     # refit the simulator to the logs first (the longest step)
# Runs already complete are left alone, interrupted ones resumed.
set -euo pipefail
cd "$(dirname "$0")/../.."
gaitctl() { python -m gaitctl "$@"; }

if [ "${FIT:-0}" = 1 ]; then
  python recipes/quadratot/fit_model.py
fi
if [ ! -d results/quadratot/real ]; then
  gaitctl import quadratot tests/data/quadratot_logs/log_*.txt --output results/quadratot/real
fi
gaitctl report results/quadratot/real --format md --out results/quadratot/real/report
gaitctl session run sessions/quadratot_comparison.yaml
gaitctl report results/quadratot/sim --format md --out results/quadratot/sim/report
gaitctl report results/quadratot/bump --format md --out results/quadratot/bump/report
python recipes/quadratot/update_docs.py

#!/bin/sh
# The numbers of results/python.md, in one run on one machine. The first argument is a Python
# with phaserl and matplotlib installed, the second one with stable-baselines3; run from the
# checkout's root.
set -eu
PY=${1:-python3}
SB3=${2:-bench/peers/.venv/bin/python}
date -u +"start %FT%TZ"
env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE "$PY" bench/peers/python_policy.py
"$PY" python/examples/pendulum_phase.py --steps 20000 --seeds 1,2,3 --out runs/pendulum
"$SB3" bench/peers/td3_pendulum_sb3.py --steps 20000 --seeds 1,2,3
date -u +"end %FT%TZ"

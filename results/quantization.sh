#!/bin/sh
# What 16- and 8-bit weights cost trained policies (results/quantization.md). For each policy:
# f16 and i8 copies with `phaserl export --weights`, an episode log of the f32 policy's own
# greedy rollouts, `phaserl bench --what quantization` over that log (bytes, time per action,
# output and action errors, greedy agreement), and the evaluation return of each encoding
# (100 episodes for MuJoCo, 1000 for the grid worlds, the same seeds for all three).
#   sh results/quantization.sh HOPPER_F32.phrl WALKER_F32.phrl
set -eu
B=${B:-target/release/phaserl}
W=${W:-/tmp/phaserl-quantization}
mkdir -p "$W"
one() { # NAME POLICY EPISODES ENV-FLAGS...
  name=$1 policy=$2 episodes=$3
  shift 3
  cp "$policy" "$W/$name.phrl"
  for w in f16 i8; do $B export "$W/$name.phrl" --weights $w --out "$W/${name}_$w.phrl" > /dev/null; done
  $B eval "$W/$name.phrl" "$@" --episodes 10 --seed 777 --record "$W/$name.log" > /dev/null
  echo "### $name"
  echo
  $B bench --what quantization --policy "$W/$name.phrl" --log "$W/$name.log" --rounds 5
  echo
  echo "| weights | evaluation return, $episodes episodes (mean +- 95% CI) | mean steps |"
  echo "|---|---:|---:|"
  for p in "$name" "${name}_f16" "${name}_i8"; do
    $B eval "$W/$p.phrl" "$@" --episodes $episodes --seed 54321 --json |
      python3 -c 'import json,sys; d=json.load(sys.stdin); print("| %s | %.1f +- %.1f | %.1f |" % (sys.argv[1], d["mean_return"], d["return_ci95"], d["mean_steps"]))' "${p#$name}"
  done
  echo
}
one hopper_phase_ddpg "$1" 100 --env hopper-v5
one walker_phase_ddpg "$2" 100 --env walker2d-v5
one freeway_phase_dqn tests/data/q_phase.phrl 1000 --env freeway --setting 8:8,pi:0
one wind_phase_drqn tests/data/drqn_phase.phrl 1000 --env wind --p-wind 0.6

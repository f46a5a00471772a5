#!/bin/sh
# Integer execution (format version 5) against f32 and against CMSIS-NN (results/integer.md).
# For each trained policy: an integer export calibrated on 10 greedy episodes of the f32 policy
# (seed 2026; since 2026-12-18 its weights rounded by GPTQ and its biases corrected, the
# exporter's defaults), and for the phase actors a 16-sample nearest table in integers too; then
#  - accuracy: `phaserl bench --what quantization --with` over 10 logged greedy episodes of the
#    f32 policy (seed 777), and the evaluation return of each over 100 episodes (MuJoCo) or
#    1000 (grid worlds), seed 54321 for all (and 12345 and 999 for the phase actors);
#  - on the emulated Cortex-M4F and Cortex-M3: flash, RAM, stack and instructions per action
#    from firmware/budgets.sh, f32 and integer in the same run;
#  - the plain actor beside CMSIS-NN (firmware/peers/cmsis_nn.sh).
#
#   sh results/integer.sh HOPPER_PHASE.phrl WALKER_PHASE.phrl PLAIN_ACTOR.phrl CMSIS_NN_CHECKOUT
set -eu
B=${B:-target/release/phaserl}
W=${W:-/tmp/phaserl-integer}
mkdir -p "$W"
cp "$1" "$W/hopper_phase.phrl"
cp "$2" "$W/walker_phase.phrl"
cp "$3" "$W/plain_actor.phrl"
cp tests/data/q_phase.phrl "$W/freeway_phase_dqn.phrl"
cp tests/data/drqn_phase.phrl "$W/wind_phase_drqn.phrl"
integer() { # NAME EPISODES [EXPORT FLAGS...]
  name=$1 episodes=$2
  shift 2
  $B export "$W/$name.phrl" "$@" --weights i8 --activations i8 --calibrate-episodes "$episodes" \
    --out "$W/${name}_int.phrl"
}
echo "## Exports"
echo
echo '```'
# The phase actors read their observation as int16 (--input-bits 16: finer first-layer steps,
# the layer's sums still int32); the plain actor as int8, as CMSIS-NN's s8 layer takes it.
integer hopper_phase 10 --input-bits 16
integer walker_phase 10 --input-bits 16
integer plain_actor 10
integer freeway_phase_dqn 100
integer wind_phase_drqn 100
for body in hopper walker; do
  cp "$W/${body}_phase.phrl" "$W/${body}_t16.phrl"
  integer "${body}_t16" 10 --table 16 --interp nearest --input-bits 16
  mv "$W/${body}_t16_int.phrl" "$W/${body}_phase_t16_int.phrl"
done
echo '```'
echo
accuracy() { # NAME EPISODES SEEDS ENV-FLAGS...
  name=$1 episodes=$2 seeds=$3
  shift 3
  $B eval "$W/$name.phrl" "$@" --episodes 10 --seed 777 --record "$W/$name.log" > /dev/null
  echo "### $name"
  echo
  others=""
  for f in "$W/${name}_int.phrl" "$W/${name}_t16_int.phrl"; do
    [ -f "$f" ] && others="$others --with $f"
  done
  # shellcheck disable=SC2086
  $B bench --what quantization --policy "$W/$name.phrl" --log "$W/$name.log" --rounds 3 $others
  echo
  echo "| policy | evaluation seed | return, $episodes episodes (mean +- 95% CI) | mean steps |"
  echo "|---|---:|---:|---:|"
  for seed in $seeds; do
    for p in "$name" "${name}_int" "${name}_t16_int"; do
      [ -f "$W/$p.phrl" ] || continue
      $B eval "$W/$p.phrl" "$@" --episodes "$episodes" --seed "$seed" --json |
        python3 -c 'import json,sys; d=json.load(sys.stdin); print("| %s | %s | %.1f +- %.1f | %.1f |" % (sys.argv[1], sys.argv[2], d["mean_return"], d["return_ci95"], d["mean_steps"]))' "$p" "$seed"
    done
  done
  echo
}
echo "## Accuracy"
echo
# The protocol is seed 54321; two more seeds show how far 100 episodes resolve a return.
accuracy hopper_phase 100 "54321 12345 999" --env hopper-v5
accuracy walker_phase 100 "54321 12345 999" --env walker2d-v5
accuracy plain_actor 100 "54321" --env hopper-v5
accuracy freeway_phase_dqn 1000 "54321" --env freeway --setting 8:8,pi:0
accuracy wind_phase_drqn 1000 "54321" --env wind --p-wind 0.6
echo "## On the cores"
echo
firmware/budgets.sh \
  "Hopper phase actor=$W/hopper_phase.phrl" "Hopper phase actor=$W/hopper_phase_int.phrl" \
  "Hopper nearest table, 16 samples=$W/hopper_phase_t16_int.phrl" \
  "Walker phase actor=$W/walker_phase.phrl" "Walker phase actor=$W/walker_phase_int.phrl" \
  "Walker nearest table, 16 samples=$W/walker_phase_t16_int.phrl" \
  "Freeway Phase-DQN=$W/freeway_phase_dqn.phrl" "Freeway Phase-DQN=$W/freeway_phase_dqn_int.phrl" \
  "Wind Phase-DRQN=$W/wind_phase_drqn.phrl" "Wind Phase-DRQN=$W/wind_phase_drqn_int.phrl" \
  "Plain 11-400-300-3 actor=$W/plain_actor.phrl" "Plain 11-400-300-3 actor=$W/plain_actor_int.phrl"
echo
echo "## Beside CMSIS-NN"
echo
echo '```'
firmware/peers/cmsis_nn.sh "$4" "$W/plain_actor_int.phrl"
echo '```'

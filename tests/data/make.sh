#!/bin/sh
# Regenerates the policies and episode logs in this folder, which `tests/it/replay.rs` and the
# three-build step of `.ci/run` replay bit for bit. Run from anywhere: sh tests/data/make.sh
set -eu
cd "$(dirname "$0")/../.."
cargo build --release --quiet --bin phaserl
B=target/release/phaserl
D=tests/data
T=$(mktemp -d)

# A phase-functioned feed-forward Q policy (Phase-DQN, 3 stacked frames) on Freeway On-Ramp.
$B train --env freeway --setting 8:8,pi:0 --algo dqn --variant phase --steps 20000 --seed 1 --quiet --out "$T/q"
cp "$T/q/policy.phrl" $D/q_phase.phrl
$B eval $D/q_phase.phrl --env freeway --setting 8:8,pi:0 --start 5,0 --episodes 5 --record $D/q_phase.log

# A recurrent Q policy (Phase-DRQN, the current frame only) on Flying with Wind.
$B train --env wind --p-wind 0.6 --algo drqn --variant phase --steps 20000 --seed 1 --quiet --out "$T/r"
cp "$T/r/policy.phrl" $D/drqn_phase.phrl
$B eval $D/drqn_phase.phrl --env wind --p-wind 0.6 --start 5,0 --episodes 5 --record $D/drqn_phase.log

# A Hopper-shaped phase actor (random weights) that computes its phase with its estimator
# (height in entry 0, vertical velocity in entry 5), on 100 steps of synthetic observations.
$B init --arch 11,64,64,3 --variant phase --head actor --seed 3 --estimator 0,5,8,-0.5,0.5 --out $D/actor_phase.phrl
OBS=$(awk 'BEGIN { for (t = 0; t < 100; t++) { printf "%s", (t ? ";" : ""); for (i = 0; i < 11; i++) printf "%s%.6f", (i ? "," : ""), sin(0.37 * t + i) } }')
$B act $D/actor_phase.phrl --obs "$OBS" --record $D/actor_phase.log > /dev/null

# The same policies with 16- and 8-bit weights (format version 4), each with its own log: the
# quantized kernels' bits are as much a contract as the f32 ones'.
for w in f16 i8; do
  $B export $D/actor_phase.phrl --weights $w --out $D/actor_phase_$w.phrl
  $B act $D/actor_phase_$w.phrl --obs "$OBS" --record $D/actor_phase_$w.log > /dev/null
done
$B export $D/q_phase.phrl --weights i8 --out $D/q_phase_i8.phrl
$B eval $D/q_phase_i8.phrl --env freeway --setting 8:8,pi:0 --start 5,0 --episodes 5 --record $D/q_phase_i8.log
$B export $D/drqn_phase.phrl --weights f16 --out $D/drqn_phase_f16.phrl
$B eval $D/drqn_phase_f16.phrl --env wind --p-wind 0.6 --start 5,0 --episodes 5 --record $D/drqn_phase_f16.log

# The same policies run in integers (format version 5: int8 activations calibrated on each
# policy's own greedy rollouts, int32 accumulators, fixed-point requantization): the
# spline, a linear phase table, and a GRU policy whose dense layers alone are integer.
$B export $D/q_phase.phrl --weights i8 --activations i8 --calibrate-episodes 100 --out $D/q_phase_int.phrl
$B eval $D/q_phase_int.phrl --env freeway --setting 8:8,pi:0 --start 5,0 --episodes 5 --record $D/q_phase_int.log
$B export $D/drqn_phase.phrl --weights i8 --activations i8 --calibrate-episodes 100 --out $D/drqn_phase_int.phrl
$B eval $D/drqn_phase_int.phrl --env wind --p-wind 0.6 --start 5,0 --episodes 5 --record $D/drqn_phase_int.log
$B export $D/actor_phase.phrl --weights i8 --activations i8 --calibrate-episodes 3 --env hopper-v5 --out $D/actor_phase_int.phrl
$B act $D/actor_phase_int.phrl --obs "$OBS" --record $D/actor_phase_int.log > /dev/null
$B export $D/actor_phase.phrl --table 16 --interp linear --weights i8 --activations i8 --calibrate-episodes 3 --env hopper-v5 --out $D/actor_table_int.phrl
$B act $D/actor_table_int.phrl --obs "$OBS" --record $D/actor_table_int.log > /dev/null

# A trained Hopper Phase-DDPG actor (Table 3's phase L cell, seed 3, 200,000 steps, with its
# phase estimator) in i8 and in integers, and the first 40 steps of each one's greedy rollout. Set HOPPER to that
# run's f32 policy.phrl (phaserl reproduce table3 makes it); skipped without it.
if [ -n "${HOPPER:-}" ]; then
  $B export "$HOPPER" --weights i8 --out $D/hopper_phase_i8.phrl
  $B eval $D/hopper_phase_i8.phrl --env hopper-v5 --episodes 1 --seed 54321 --record $D/hopper_phase_i8.log --record-steps 40
  $B export "$HOPPER" --weights i8 --activations i8 --calibrate-episodes 10 --input-bits 16 --out $D/hopper_phase_int.phrl
  $B eval $D/hopper_phase_int.phrl --env hopper-v5 --episodes 1 --seed 54321 --record $D/hopper_phase_int.log --record-steps 40
fi

rm -r "$T"
ls -l $D

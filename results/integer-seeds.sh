#!/bin/sh
# Returns of the Hopper and Walker phase actors over 43 evaluation seeds (54321, 12345, 999 and
# 1 to 40: those of results/integer.md and 35 more, fixed before any was run; 100 episodes
# each): f32, i8 weights with f32 activations, and the default integer export. One CSV line per
# (policy, seed); summarise with `python3 results/integer-seeds.py OUT.csv`.
#
#   sh results/integer-seeds.sh BIN HOPPER_F32 WALKER_F32 HOPPER_INT WALKER_INT WORK OUT.csv
#
# BIN is a release `phaserl`; the f32 files are the Table 3 Phase-DDPG (L) policies that
# results/integer.sh exports, and the integer files its default exports. WORK receives the
# i8-weight exports.
set -eu
bin=$1 hopper=$2 walker=$3 hopper_int=$4 walker_int=$5 work=$6 out=$7
mkdir -p "$work"
"$bin" export "$hopper" --weights i8 --out "$work/hopper_phase_w8.phrl"
"$bin" export "$walker" --weights i8 --out "$work/walker_phase_w8.phrl"
[ -f "$out" ] || echo "body,policy,seed,mean_return,mean_steps" > "$out"
for seed in 54321 12345 999 $(seq 1 40); do
  for body in hopper walker; do
    case $body in
      hopper) env=hopper-v5; f32=$hopper; int=$hopper_int ;;
      walker) env=walker2d-v5; f32=$walker; int=$walker_int ;;
    esac
    for kind in f32 w8 int; do
      case $kind in f32) p=$f32 ;; w8) p=$work/${body}_phase_w8.phrl ;; int) p=$int ;; esac
      # Resume: a (body, policy, seed) already in OUT is not run again.
      grep -q "^$body,$kind,$seed," "$out" && continue
      "$bin" eval "$p" --env $env --episodes 100 --seed "$seed" --json |
        python3 -c "import json,sys; r=json.load(sys.stdin); print('$body,$kind,$seed,%r,%r' % (r['mean_return'], r['mean_steps']))" >> "$out"
    done
  done
done

#!/bin/sh
# Trains one short run per learner with two phaserl binaries and compares every output file.
# usage: tools/same-bits.sh BEFORE_BIN AFTER_BIN WORKDIR (a refactor must print only "identical")
set -u
before=$1; after=$2; w=$3
rm -rf "$w"; mkdir -p "$w"
runs='dqn|--env freeway --setting 8:8,pi:0 --algo dqn --variant phase --seed 3 --steps 4000 --learning-starts 500 --checkpoint-every 2000
drqn|--env wind --p-wind 0.6 --algo drqn --variant phase --seed 3 --steps 4000 --learning-starts 500 --checkpoint-every 2000
ddpg|--env hopper-v5 --algo ddpg --variant np --protocol s --seed 3 --steps 3000 --learning-starts 500 --eval-every 1500 --eval-episodes 2 --checkpoint-every 1500
td3|--env walker2d-v5 --algo td3 --variant phase --estimator 0,8,8,0.8,1.4 --protocol s --seed 3 --steps 3000 --learning-starts 500 --eval-every 1500 --eval-episodes 2 --checkpoint-every 1500'
status=0
echo "$runs" | while IFS='|' read -r name flags; do
  for side in before after; do
    eval bin=\$$side
    # shellcheck disable=SC2086
    "$bin" train $flags --quiet --threads 1 --out "$w/$side/$name" > "$w/$side-$name.out" 2>&1 || { echo "$side $name failed:"; cat "$w/$side-$name.out"; }
  done
  for f in $(cd "$w/before/$name" && ls -A | grep -v '^\.lock$'); do
    if cmp -s "$w/before/$name/$f" "$w/after/$name/$f"; then
      echo "$name/$f: identical ($(wc -c < "$w/after/$name/$f") bytes)"
    else
      echo "$name/$f: DIFFERS"; status=1
    fi
  done
  ls -A "$w/after/$name" | grep -v '^\.lock$' | while read -r f; do [ -e "$w/before/$name/$f" ] || echo "$name/$f: only after"; done
done

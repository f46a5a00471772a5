#!/bin/sh
# CMSIS-NN beside the runtime (results/integer.md): an image embedding one plain (np) integer
# policy, the runtime's kernels and CMSIS-NN's arm_fully_connected_per_channel_s8 (compiled from
# the checkout named, with Debian's gcc-arm-none-eabi at -O3), built for Cortex-M4F and
# Cortex-M3 and run once under QEMU -icount shift=0. Prints each core's lines: the runtime's
# action, then CMSIS-NN's three layers on the same int8 input, and whether the int8 activations
# agree value by value.
#
#   firmware/peers/cmsis_nn.sh CMSIS_NN_CHECKOUT POLICY.phrl
set -eu
cmsis=$(realpath "$1")
policy=$(realpath "$2")
cd "$(dirname "$0")/.."
for t in m4f m3; do
  case $t in
    m4f) triple=thumbv7em-none-eabihf machine=mps2-an386 cpu=cortex-m4 ;;
    m3) triple=thumbv7m-none-eabi machine=mps2-an385 cpu=cortex-m3 ;;
  esac
  PHASERL_FIRMWARE_POLICY=$policy PHASERL_FIRMWARE_PEER=$cmsis RUSTC=/usr/bin/rustc \
    RUSTC_BOOTSTRAP=1 cargo +nightly build --quiet --release --target $triple \
    --no-default-features --features i8,dsp -Z build-std=core,compiler_builtins \
    -Z build-std-features=compiler-builtins-mem
  echo "== $cpu"
  timeout 600 qemu-system-arm -machine $machine -cpu $cpu -nographic -monitor none \
    -semihosting-config enable=on,target=native -icount shift=0 \
    -kernel target/$triple/release/phaserl-firmware | grep -E "kernel|one action|peer"
done

#!/bin/sh
# Builds the firmware and runs it under QEMU on both cores:
#   Cortex-M4F: thumbv7em-none-eabihf on QEMU's mps2-an386 (hardware single-precision floats)
#   Cortex-M3:  thumbv7m-none-eabi on QEMU's mps2-an385 (floats in software)
# The image embeds every policy and log of tests/data (PHASERL_FIRMWARE_DATA=DIR for another
# folder) and exits 0 only when every log replays bit for bit. Exits non-zero if either core
# fails. Needs Debian's rustc-web, rust-web-src, binutils-arm-none-eabi and qemu-system-arm,
# and the nightly cargo (for -Z build-std): see docs/firmware.md.
#
#   firmware/run.sh [m4f] [m3]     (both when none is named)
set -eu
cd "$(dirname "$0")"
targets=${*:-m4f m3}
status=0
for t in $targets; do
  case $t in
    m4f) triple=thumbv7em-none-eabihf machine=mps2-an386 cpu=cortex-m4 ;;
    m3) triple=thumbv7m-none-eabi machine=mps2-an385 cpu=cortex-m3 ;;
    *) echo "unknown core $t (m4f or m3)" >&2; exit 2 ;;
  esac
  RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 cargo +nightly build --quiet --release --target $triple \
    -Z build-std=core,compiler_builtins -Z build-std-features=compiler-builtins-mem
  image=target/$triple/release/phaserl-firmware
  echo "== $cpu ($triple, QEMU $machine)"
  arm-none-eabi-size "$image"
  if timeout 600 qemu-system-arm -machine $machine -cpu $cpu -nographic -monitor none \
    -semihosting-config enable=on,target=native -icount shift=0 -kernel "$image"; then
    echo "== $cpu: exit 0"
  else
    status=$?
    echo "== $cpu: exit $status"
  fi
done
exit $status

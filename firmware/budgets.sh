#!/bin/sh
# The on-target budget of each policy named: an image embedding that one policy alone (no log,
# so no replay code) is built for Cortex-M4F and Cortex-M3 and run under QEMU once. Prints a
# Markdown table: flash (.vector_table + .text + .rodata + .data, weights included) and static
# RAM (.data + .bss + .uninit) from arm-none-eabi-size, then the stack high-water mark and the
# instructions of one action measured on each emulated core.
#
#   firmware/budgets.sh LABEL=POLICY.phrl ...
set -eu
here=$(pwd)
cd "$(dirname "$0")"
echo "| policy | weights | file bytes | flash bytes (M4F) | static RAM bytes | stack bytes M4F / M3 | instructions per action M4F / M3 |"
echo "|---|---|---:|---:|---:|---:|---:|"
for arg in "$@"; do
  policy=$(cd "$here" && realpath "${arg#*=}")
  # The weight encoding (FORMAT.md): version 4 files end their header with it (0 f32, 1 f16,
  # 2 i8); older ones are f32. The image serves that encoding alone.
  u() { od -An -tu$2 -j$1 -N$2 "$policy" | tr -d ' '; }
  # Version 5 files run their dense layers in integers and always store i8 weights.
  encoding=f32 label=f32
  if [ "$(u 4 2)" -ge 5 ]; then
    encoding=i8 label="i8, integer"
  elif [ "$(u 4 2)" -ge 4 ]; then
    case $(u $((16 + $(u 8 4) - 1)) 1) in 1) encoding=f16 ;; 2) encoding=i8 ;; esac
    label=$encoding
  fi
  flash="" ram="" stack="" insns=""
  for t in m4f m3; do
    case $t in
      m4f) triple=thumbv7em-none-eabihf machine=mps2-an386 cpu=cortex-m4 ;;
      m3) triple=thumbv7m-none-eabi machine=mps2-an385 cpu=cortex-m3 ;;
    esac
    PHASERL_FIRMWARE_POLICY=$policy RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 \
      cargo +nightly build --quiet --release --target $triple \
      --no-default-features --features $encoding,dsp -Z build-std=core,compiler_builtins -Z build-std-features=compiler-builtins-mem
    image=target/$triple/release/phaserl-firmware
    out=$(timeout 600 qemu-system-arm -machine $machine -cpu $cpu -nographic -monitor none \
      -semihosting-config enable=on,target=native -icount shift=0 -kernel "$image")
    line=$(echo "$out" | grep "one action:")
    i=$(echo "$line" | sed 's/.*one action: \([0-9]*\) instructions.*/\1/')
    s=$(echo "$line" | sed 's/.* \([0-9]*\) bytes of stack.*/\1/')
    if [ $t = m4f ]; then
      sizes=$(arm-none-eabi-size -A -d "$image")
      sec() { echo "$sizes" | awk -v s="$1" '$1 == s { n = $2 } END { print n + 0 }'; }
      flash=$(( $(sec .vector_table) + $(sec .text) + $(sec .rodata) + $(sec .data) ))
      ram=$(( $(sec .data) + $(sec .bss) + $(sec .uninit) ))
      stack=$s insns=$i
    else
      stack="$stack / $s" insns="$insns / $i"
    fi
  done
  echo "| ${arg%%=*} | $label | $(stat -c %s "$policy") | $flash | $ram | $stack | $insns |"
done

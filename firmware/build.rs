//! Writes the linker's memory map and the list of embedded policies into `OUT_DIR`.
//!
//! Embedded: every `NAME.phrl` in `PHASERL_FIRMWARE_DATA` (default `../tests/data`, the
//! committed policies and logs), with `NAME.log` when there is one. The workspace and the
//! recurrent state are sized from the policies' own headers, so the RAM figures are what each
//! needs. `PHASERL_FIRMWARE_POLICY=FILE` embeds that one policy alone, without any log (so
//! without the replay code either): the image whose flash and RAM are one policy's budget.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phaserl_export::PolicyFile;

/// QEMU's MPS2 boards (AN385, AN386): 4 MiB of code memory at 0, RAM at 0x2000_0000. On your
/// board, change these to its flash and RAM.
const MEMORY: &str = "MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM : ORIGIN = 0x20000000, LENGTH = 4M
}
";

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap());
    std::fs::write(out.join("memory.x"), MEMORY).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=PHASERL_FIRMWARE_DATA");
    println!("cargo:rerun-if-env-changed=PHASERL_FIRMWARE_POLICY");

    println!("cargo:rerun-if-env-changed=PHASERL_FIRMWARE_PEER");
    println!("cargo::rustc-check-cfg=cfg(peer)");
    if let Some(cmsis) = std::env::var_os("PHASERL_FIRMWARE_PEER") {
        build_peer(Path::new(&cmsis), &out);
    }

    let alone = std::env::var_os("PHASERL_FIRMWARE_POLICY");
    let policies: Vec<PathBuf> = match &alone {
        Some(one) => vec![PathBuf::from(one)],
        None => {
            let dir = std::env::var_os("PHASERL_FIRMWARE_DATA")
                .map_or_else(|| Path::new("../tests/data").to_path_buf(), PathBuf::from);
            println!("cargo:rerun-if-changed={}", dir.display());
            let mut all: Vec<PathBuf> = std::fs::read_dir(&dir)
                .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|e| e == "phrl"))
                .collect();
            all.sort();
            all
        }
    };
    assert!(!policies.is_empty(), "no policy to embed");
    let (mut width, mut state, mut logs) = (1, 1, false);
    let mut cases = String::new();
    for policy in &policies {
        let policy = std::fs::canonicalize(policy).unwrap();
        println!("cargo:rerun-if-changed={}", policy.display());
        let bytes = std::fs::read(&policy).unwrap();
        let file =
            PolicyFile::parse(&bytes).unwrap_or_else(|e| panic!("{}: {e}", policy.display()));
        width = width.max(file.header().max_width());
        state = state.max(file.header().state_len());
        let log = policy.with_extension("log");
        let with_log = alone.is_none() && log.exists();
        logs |= with_log;
        let log = if with_log {
            println!("cargo:rerun-if-changed={}", log.display());
            format!("Some(include_bytes!({:?}))", log.display().to_string())
        } else {
            "None".into()
        };
        let name = policy.file_stem().unwrap().to_string_lossy();
        writeln!(
            cases,
            "    Case {{ name: {name:?}, policy: include_bytes!({:?}), log: {log} }},",
            policy.display().to_string()
        )
        .unwrap();
    }
    let data = format!(
        "/// Values each workspace buffer needs: the widest embedded policy's.\n\
         const WIDTH: usize = {width};\n\
         /// Hidden-state values the most recurrent embedded policy keeps.\n\
         const STATE: usize = {state};\n\
         /// Whether any log is embedded (without one, the replay code is left out).\n\
         const HAS_LOGS: bool = {logs};\n\
         /// The embedded policies and their logs.\n\
         static CASES: &[Case] = &[\n{cases}];\n"
    );
    std::fs::write(out.join("data.rs"), data).unwrap();
}

/// `PHASERL_FIRMWARE_PEER=DIR` (a checkout of ARM-software/CMSIS-NN): CMSIS-NN's per-channel
/// fully connected layer and `peers/cmsis_nn_fc.c` compiled with Debian's `arm-none-eabi-gcc`
/// at `-O3` for this target's core, archived and linked, and `cfg(peer)` set so that the
/// firmware measures it beside the runtime (`src/peer.rs`). Only the two C files the layer needs
/// are compiled; nothing of CMSIS-NN enters the runtime.
fn build_peer(cmsis: &Path, out: &Path) {
    let target = std::env::var("TARGET").unwrap();
    let cpu: &[&str] = match target.as_str() {
        "thumbv7em-none-eabihf" => &["-mcpu=cortex-m4", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"],
        "thumbv7m-none-eabi" => &["-mcpu=cortex-m3", "-mfloat-abi=soft"],
        other => panic!("PHASERL_FIRMWARE_PEER: no CMSIS-NN build for {other}"),
    };
    let sources = [
        cmsis.join("Source/FullyConnectedFunctions/arm_fully_connected_per_channel_s8.c"),
        cmsis.join("Source/NNSupportFunctions/arm_nn_vec_mat_mult_t_per_ch_s8.c"),
        Path::new("peers/cmsis_nn_fc.c").to_path_buf(),
    ];
    println!("cargo:rerun-if-changed=peers/cmsis_nn_fc.c");
    let mut objects = Vec::new();
    for (i, src) in sources.iter().enumerate() {
        let obj = out.join(format!("peer{i}.o"));
        let status = std::process::Command::new("arm-none-eabi-gcc")
            .args(cpu)
            .args(["-mthumb", "-O3", "-ffunction-sections", "-c"])
            .arg(format!("-I{}", cmsis.join("Include").display()))
            .arg(src)
            .arg("-o")
            .arg(&obj)
            .status()
            .expect("arm-none-eabi-gcc (Debian's gcc-arm-none-eabi) builds the peer");
        assert!(status.success(), "compiling {}", src.display());
        objects.push(obj);
    }
    let lib = out.join("libcmsis_nn_peer.a");
    let _ = std::fs::remove_file(&lib);
    let status = std::process::Command::new("arm-none-eabi-ar")
        .arg("crs")
        .arg(&lib)
        .args(&objects)
        .status()
        .expect("arm-none-eabi-ar");
    assert!(status.success(), "archiving the peer");
    println!("cargo:rustc-link-lib=static=cmsis_nn_peer");
    println!("cargo:rustc-cfg=peer");
}

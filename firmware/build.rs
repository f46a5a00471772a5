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

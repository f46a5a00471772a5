//! `--config FILE.toml`: any command reads its flags from a TOML file. For `train` the file is
//! a [`RunSpec`], the form `train` writes a run's whole configuration in (`OUT/config.toml`),
//! so a run folder says how it was made and `phaserl train --config OUT/config.toml --out NEW`
//! makes it again.

use std::ffi::OsString;
use std::path::Path;

use crate::experiments::spec::RunSpec;
use crate::{Error, Result};

/// Replaces `--config FILE` by the flags the TOML file holds: `key = value` becomes
/// `--key value`, `key = true` a bare `--key` (false leaves it out), arrays join with commas.
/// They go right after the command name, so flags written on the command line override them.
/// For `train` the file is a [`RunSpec`], so a key that is no setting is refused by name.
pub(super) fn expand_config(args: Vec<OsString>) -> Result<Vec<OsString>> {
    let Some(at) = args.iter().position(|a| a == "--config") else {
        return Ok(args);
    };
    let path = args
        .get(at + 1)
        .ok_or_else(|| Error::Usage("--config needs a file".into()))?;
    let text = std::fs::read_to_string(path).map_err(Error::io(Path::new(path)))?;
    let in_file = |e: Error| Error::Usage(format!("{}: {e}", path.to_string_lossy()));
    let mut table: toml::Table = text
        .parse()
        .map_err(|e| in_file(Error::Usage(format!("{e}"))))?;
    let flags: Vec<OsString> = if args.get(1).is_some_and(|c| c == "train") {
        // How this invocation runs (not what the run is) may be in the file too.
        let mut invocation = toml::Table::new();
        for key in ["out", "quiet", "resume", "force"] {
            if let Some(v) = table.remove(key) {
                invocation.insert(key.into(), v);
            }
        }
        let mut flags = table_flags(invocation).map_err(in_file)?;
        let run = RunSpec::from_table(table).map_err(in_file)?;
        flags.extend(run.to_flags().into_iter().map(OsString::from));
        flags
    } else {
        table_flags(table).map_err(in_file)?
    };
    let mut out: Vec<OsString> = args[..at].to_vec();
    out.extend(args[at + 2..].iter().cloned());
    // After the program name and the command.
    let split = 2.min(out.len());
    out.splice(split..split, flags);
    Ok(out)
}

/// Any command's TOML table as flags.
fn table_flags(table: toml::Table) -> Result<Vec<OsString>> {
    let scalar = |v: &toml::Value| match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(f) => Some(f.to_string()),
        _ => None,
    };
    let mut flags = Vec::new();
    for (key, value) in &table {
        let flag = OsString::from(format!("--{}", key.replace('_', "-")));
        match value {
            toml::Value::Boolean(true) => flags.push(flag),
            toml::Value::Boolean(false) => {}
            toml::Value::Array(items) => {
                let parts: Option<Vec<String>> = items.iter().map(scalar).collect();
                let joined = parts.ok_or_else(|| {
                    Error::Usage(format!(
                        "config key {key}: arrays of strings or numbers only"
                    ))
                })?;
                flags.extend([flag, OsString::from(joined.join(","))]);
            }
            v => {
                let s = scalar(v)
                    .ok_or_else(|| Error::Usage(format!("config key {key}: unsupported value")))?;
                flags.extend([flag, OsString::from(s)]);
            }
        }
    }
    Ok(flags)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expanded(command: &str, toml: &str) -> Result<Vec<String>> {
        let dir =
            std::env::temp_dir().join(format!("phaserl-config-{command}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("config.toml");
        std::fs::write(&file, toml).unwrap();
        let args: Vec<OsString> = ["phaserl", command, "--config", file.to_str().unwrap()]
            .map(OsString::from)
            .into();
        let out = expand_config(args);
        let _ = std::fs::remove_dir_all(&dir);
        Ok(out?.into_iter().map(|a| a.into_string().unwrap()).collect())
    }

    /// `train --config` reads a `RunSpec` and passes exactly its flags; a key that is no
    /// setting is refused by name; other commands read any table.
    #[test]
    fn train_reads_a_run_spec_and_other_commands_a_table() {
        let spec = RunSpec {
            setting: Some("8:8,pi:0".into()),
            seed: Some(7),
            lr: Some(1e-4),
            huber: Some(true),
            ..RunSpec::default()
        };
        let flags = expanded("train", &spec.to_toml(&["made by the test"])).unwrap();
        assert_eq!(flags[..2], ["phaserl", "train"]);
        assert_eq!(flags[2..], spec.to_flags()[..]);
        let e = expanded("train", "seed = 1\nsede = 2\n").unwrap_err();
        assert!(e.to_string().contains("sede"), "{e}");
        let flags = expanded("eval", "episodes = 5\nstart = [5, 0]\njson = true\n").unwrap();
        assert_eq!(flags[2..], ["--episodes", "5", "--json", "--start", "5,0"]);
    }
}

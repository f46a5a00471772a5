//! `--config FILE.toml`, both ways: any command reads its flags from a TOML file, and `train`
//! writes the run's whole configuration to `OUT/config.toml` in that form, so a run folder says
//! how it was made and `phaserl train --config OUT/config.toml --out NEW` makes it again.

use std::ffi::OsString;
use std::fmt::Write as _;
use std::path::Path;

use crate::{Error, Result};

/// Replaces `--config FILE` by the flags the TOML file holds: `key = value` becomes
/// `--key value`, `key = true` a bare `--key` (false leaves it out), arrays join with commas.
/// They go right after the command name, so flags written on the command line override them.
pub(super) fn expand_config(args: Vec<OsString>) -> Result<Vec<OsString>> {
    let Some(at) = args.iter().position(|a| a == "--config") else {
        return Ok(args);
    };
    let path = args
        .get(at + 1)
        .ok_or_else(|| Error::Usage("--config needs a file".into()))?;
    let text = std::fs::read_to_string(path).map_err(Error::io(Path::new(path)))?;
    let table: toml::Table = text
        .parse()
        .map_err(|e| Error::Usage(format!("{}: {e}", path.to_string_lossy())))?;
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
    let mut out: Vec<OsString> = args[..at].to_vec();
    out.extend(args[at + 2..].iter().cloned());
    // After the program name and the command.
    let split = 2.min(out.len());
    out.splice(split..split, flags);
    Ok(out)
}

/// A run's configuration as `--config` reads it: one `key = value` line per flag, every value
/// the run used written out (defaults included), and comment lines for what no flag sets.
#[derive(Default)]
pub(super) struct RunConfig {
    text: String,
}

impl RunConfig {
    /// A file that starts with a comment saying what it is.
    pub(super) fn new() -> Self {
        let mut c = RunConfig::default();
        c.comment(&format!(
            "The configuration of this run, written by phaserl {}: every flag it used, defaults \
             included. `phaserl train --config config.toml --out NEW` trains it again.",
            env!("CARGO_PKG_VERSION")
        ));
        c
    }

    /// A `# ...` line.
    pub(super) fn comment(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.text, "# {text}");
        self
    }

    /// `key = "value"`, escaped as a TOML basic string.
    pub(super) fn string(&mut self, key: &str, value: &str) -> &mut Self {
        let mut quoted = String::with_capacity(value.len() + 2);
        quoted.push('"');
        for c in value.chars() {
            match c {
                '"' => quoted.push_str("\\\""),
                '\\' => quoted.push_str("\\\\"),
                c if c.is_control() => {
                    let _ = write!(quoted, "\\u{:04X}", u32::from(c));
                }
                c => quoted.push(c),
            }
        }
        quoted.push('"');
        self.line(key, &quoted)
    }

    /// `key = 123`.
    pub(super) fn integer(&mut self, key: &str, value: u64) -> &mut Self {
        self.line(key, &value.to_string())
    }

    /// `key = 0.001`, in the shortest digits that read back as the same number.
    pub(super) fn float(&mut self, key: &str, value: impl std::fmt::Display) -> &mut Self {
        let mut digits = value.to_string();
        if !digits.contains(['.', 'e', 'E', 'i', 'n']) {
            digits.push_str(".0");
        }
        self.line(key, &digits)
    }

    /// `key = true`, or nothing for false (a bare flag that is absent).
    pub(super) fn flag(&mut self, key: &str, on: bool) -> &mut Self {
        if on {
            self.line(key, "true");
        }
        self
    }

    fn line(&mut self, key: &str, value: &str) -> &mut Self {
        let _ = writeln!(self.text, "{} = {value}", key.replace('-', "_"));
        self
    }

    /// Writes the file to `dir/config.toml`, atomically.
    pub(super) fn write(&self, dir: &Path) -> Result<()> {
        crate::files::policy_file::write_atomic(&dir.join("config.toml"), self.text.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What `RunConfig` writes, `expand_config` reads back as the same flags.
    #[test]
    fn written_values_read_back_as_the_same_flags() {
        let mut c = RunConfig::new();
        c.string("setting", "8:8,pi:0")
            .string("odd", "a \"b\" \\ \n")
            .integer("seed", 7)
            .float("lr", 1e-4_f64)
            .float("gamma", 0.99_f32)
            .float("epsilon-end", 1.0_f32)
            .flag("huber", true)
            .flag("quiet", false);
        let dir = std::env::temp_dir().join(format!("phaserl-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        c.write(&dir).unwrap();
        let file = dir.join("config.toml");
        let args: Vec<OsString> = ["phaserl", "train", "--config", file.to_str().unwrap()]
            .map(OsString::from)
            .into();
        let flags: Vec<String> = expand_config(args)
            .unwrap()
            .into_iter()
            .map(|a| a.into_string().unwrap())
            .collect();
        let _ = std::fs::remove_dir_all(&dir);
        let value = |flag: &str| {
            let at = flags.iter().position(|f| f == flag).unwrap();
            flags[at + 1].clone()
        };
        assert_eq!(value("--setting"), "8:8,pi:0");
        assert_eq!(value("--odd"), "a \"b\" \\ \n");
        assert_eq!(value("--seed"), "7");
        assert_eq!(value("--lr").parse::<f64>().unwrap(), 1e-4);
        assert_eq!(value("--gamma").parse::<f32>().unwrap(), 0.99);
        assert_eq!(value("--epsilon-end").parse::<f32>().unwrap(), 1.0);
        assert!(flags.iter().any(|f| f == "--huber"));
        assert!(!flags.iter().any(|f| f == "--quiet"));
    }
}

//! The study's archive (`results/ft-study`): each finished run's small outputs, kept in the
//! repository because the study outlasts a session, and a session's machine (with its `runs/`)
//! may not outlast it.
//!
//! A run whose outputs are archived counts as finished. One that a remaining run reads (a
//! parent to branch from, a TD3-NP (L) policy to take thresholds from) is trained again on
//! this machine, and must come out byte for byte as archived: training is deterministic, so a
//! difference is a defect, and it stops the study rather than mix two learners in one table.

use std::path::Path;

use super::Planned;
use crate::experiments::grid_tables::read_eval;
use crate::files::policy_file::write_atomic;
use crate::{Error, Result};

/// The files of a finished run that the archive keeps (policies and checkpoints, 0.5 to 130 MB
/// each, stay out).
pub const KEPT: [&str; 4] = ["config.toml", "log.csv", "eval.csv", "eval.json"];

/// The files a run trained again must reproduce exactly: what training wrote. (`eval.json`
/// names the policy's path, which depends on where the study runs.)
const REPRODUCED: [&str; 2] = ["log.csv", "eval.csv"];

/// The archive's index, one row per run in the order they finished.
const INDEX: &str = "README.md";
const INDEX_HEADER: &str = "| run | finished | final return (100 episodes) | mean steps |\n\
                            |---|---|---:|---:|\n";

/// Whether `p`'s outputs are in `archive`.
pub fn has(archive: &Path, p: &Planned) -> bool {
    super::super::finished(archive, &p.folder)
}

/// Archives `p`, just finished in `dir`: copies its [`KEPT`] files and adds its row to the
/// index. A run the archive already has is checked against it instead.
pub fn keep(dir: &Path, archive: &Path, p: &Planned, date: &str) -> Result<()> {
    let from = dir.join(&p.folder);
    let to = archive.join(&p.folder);
    if has(archive, p) {
        for name in REPRODUCED {
            let (new, kept) = (read(&from.join(name))?, read(&to.join(name))?);
            if new != kept {
                return Err(Error::Mismatch(format!(
                    "{}: trained again (a remaining run reads it), its {name} differs from {}",
                    from.display(),
                    to.join(name).display()
                )));
            }
        }
        return Ok(());
    }
    std::fs::create_dir_all(&to).map_err(Error::io(&to))?;
    for name in KEPT {
        write_atomic(&to.join(name), &read(&from.join(name))?)?;
    }
    let eval = read_eval(&to.join("eval.json"))?;
    let index = archive.join(INDEX);
    let old = if index.exists() {
        String::from_utf8_lossy(&read(&index)?).into_owned()
    } else {
        INDEX_HEADER.to_owned()
    };
    // A row left from an archive whose files were since removed gives way to the new one.
    let name = format!("| `{}` |", p.folder.display());
    let mut text: String = old
        .lines()
        .filter(|l| !l.starts_with(&name))
        .flat_map(|l| [l, "\n"])
        .collect();
    text.push_str(&format!(
        "{name} {date} | {:.1} | {:.1} |\n",
        eval.mean_return, eval.mean_steps
    ));
    write_atomic(&index, text.as_bytes())
}

fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(Error::io(path))
}

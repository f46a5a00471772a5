//! A run folder's CSV files, in one place: `log.csv` (one line per training episode) and
//! `eval.csv` (one line per evaluation during training). Here they are written as they grow,
//! written whole, and read back with the same strictness everywhere: a header that is not
//! the expected one, or a line that does not parse, is an error naming the file and line.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::algos::EpisodeRecord;
use crate::files::policy_file;
use crate::{Error, Result};

/// The header of a run's `log.csv`.
pub const LOG_HEADER: &str = "episode,env_step,start_phase,steps,return";
/// The header of a run's `eval.csv`.
pub const EVAL_HEADER: &str = "env_step,mean_return,mean_steps";

fn log_line(e: &EpisodeRecord) -> String {
    format!(
        "{},{},{},{},{}\n",
        e.index, e.env_step, e.start_phase, e.steps, e.ret
    )
}

fn eval_line(p: &EvalPoint) -> String {
    format!("{},{},{}\n", p.env_step, p.mean_return, p.mean_steps)
}

/// The CSV log of a run: one line per training episode.
pub fn episodes_csv(episodes: &[EpisodeRecord]) -> String {
    let mut s = format!("{LOG_HEADER}\n");
    for e in episodes {
        s.push_str(&log_line(e));
    }
    s
}

/// The CSV of a run's evaluations during training: one line per evaluation.
pub fn evals_csv(points: &[EvalPoint]) -> String {
    let mut s = format!("{EVAL_HEADER}\n");
    for p in points {
        s.push_str(&eval_line(p));
    }
    s
}

/// One evaluation during training: the policy of that moment, run greedily through the runtime.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvalPoint {
    /// Environment steps trained when it was taken.
    pub env_step: u64,
    /// Mean return over its episodes.
    pub mean_return: f64,
    /// Mean steps per episode.
    pub mean_steps: f64,
}

/// A run folder's growing files: a line of `log.csv` per finished episode and of `eval.csv`
/// per evaluation, each flushed as it comes, so a killed run leaves what it had done. On resume
/// they start again from what the checkpoint holds, so no line is lost or written twice. The
/// first write error is kept and reported by [`LiveLogs::check`].
#[derive(Debug)]
pub struct LiveLogs {
    log: std::fs::File,
    eval: Option<std::fs::File>,
    dir: std::path::PathBuf,
    error: Option<Error>,
}

impl LiveLogs {
    /// Writes `dir`'s `log.csv` with `episodes` (and, with `evals`, `eval.csv` with them),
    /// atomically, and opens both to append to.
    pub fn start(
        dir: &Path,
        episodes: &[EpisodeRecord],
        evals: Option<&[EvalPoint]>,
    ) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
        let open = |name: &str, text: String| -> Result<std::fs::File> {
            let path = dir.join(name);
            policy_file::write_atomic(&path, text.as_bytes())?;
            std::fs::OpenOptions::new()
                .append(true)
                .open(&path)
                .map_err(Error::io(&path))
        };
        Ok(LiveLogs {
            log: open("log.csv", episodes_csv(episodes))?,
            eval: evals.map(|p| open("eval.csv", evals_csv(p))).transpose()?,
            dir: dir.to_path_buf(),
            error: None,
        })
    }

    fn append(&mut self, eval: bool, line: &str) {
        use std::io::Write as _;
        let (file, name) = match (eval, &mut self.eval) {
            (true, Some(f)) => (f, "eval.csv"),
            (true, None) => return,
            (false, _) => (&mut self.log, "log.csv"),
        };
        if let Err(source) = file.write_all(line.as_bytes()) {
            self.error.get_or_insert(Error::Io {
                path: self.dir.join(name).display().to_string(),
                source,
            });
        }
    }

    /// Appends a finished episode to `log.csv`.
    pub fn episode(&mut self, e: &EpisodeRecord) {
        self.append(false, &log_line(e));
    }

    /// Appends an evaluation to `eval.csv`.
    pub fn evaluated(&mut self, p: &EvalPoint) {
        self.append(true, &eval_line(p));
    }

    /// The first write error so far, if any.
    pub fn check(&mut self) -> Result<()> {
        self.error.take().map_or(Ok(()), Err)
    }
}

/// Reads `path` as a CSV with `header`, each line through `parse` (its fields); the first bad
/// line is an error that names the file and the line.
fn read_csv<T>(path: &Path, header: &str, parse: impl Fn(&[&str]) -> Option<T>) -> Result<Vec<T>> {
    let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
    let mut lines = text.lines();
    if lines.next() != Some(header) {
        return Err(Error::Csv {
            path: path.display().to_string(),
            what: format!("not a run's CSV (its first line is not {header:?})"),
        });
    }
    lines
        .enumerate()
        .filter(|(_, l)| !l.is_empty())
        .map(|(i, l)| {
            let fields: Vec<&str> = l.split(',').collect();
            parse(&fields).ok_or_else(|| Error::Csv {
                path: path.display().to_string(),
                what: format!("line {}: not a line of {header:?}", i + 2),
            })
        })
        .collect()
}

/// A run's `log.csv`, read back.
pub fn read_log(path: &Path) -> Result<Vec<EpisodeRecord>> {
    read_csv(path, LOG_HEADER, |f| match f {
        [index, env_step, start_phase, steps, ret] => Some(EpisodeRecord {
            index: index.parse().ok()?,
            env_step: env_step.parse().ok()?,
            start_phase: start_phase.parse().ok()?,
            steps: steps.parse().ok()?,
            ret: ret.parse().ok()?,
        }),
        _ => None,
    })
}

/// A run's `eval.csv`, read back.
pub fn read_evals(path: &Path) -> Result<Vec<EvalPoint>> {
    read_csv(path, EVAL_HEADER, |f| match f {
        [env_step, mean_return, mean_steps] => Some(EvalPoint {
            env_step: env_step.parse().ok()?,
            mean_return: mean_return.parse().ok()?,
            mean_steps: mean_steps.parse().ok()?,
        }),
        _ => None,
    })
}

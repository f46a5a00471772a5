//! The fine-tuning study (`phaserl reproduce ft-study`): does the phase help a TD3 agent that
//! already hops, against the controls the paper's FT column lacks?
//!
//! - **TD3-NP to 1,000,000 steps** on Hopper and Walker, seeds 1 to 3 (the parents).
//! - **Three 200,000-step branches of each** (`train --branch-from`), paired by seed: (a) FT,
//!   `phase` at a tenth of the learning rates, its thresholds from the 1M agent's own motion,
//!   as the paper takes them; (b) its control, `np` at a tenth of the rates; (c) `np` at the
//!   full rates (the parent trained on).
//! - **The soundness check**: `phase` with an estimator whose phase never leaves 0 (thresholds
//!   outside the body's range), so its spline weighs one control point and it is a plain MLP
//!   trained through the phase code, beside TD3-NP (L); Hopper, 200,000 steps, seeds 1 to 3.
//! - **Phase in the actor only** (`--critic-variant np`), Hopper, 200,000 steps, seeds 1 to 3,
//!   its thresholds those of Table 3's Phase-TD3 (L).
//! - **Phase-TD3 from scratch to 1,000,000 steps**, seed 1, both bodies, with Table 3's
//!   thresholds, so that its first 200,000 steps are Table 3's Phase-TD3 (L) seed 1.
//! - **TD3-NP (L)** again (Table 3's own command lines): the thresholds' source; and
//!   **Phase-TD3 (L)** and **Phase-TD3 (FT, L)** again (seeds 1 to 3), for the phase occupancy
//!   of Table 3's TD3 phase policies.
//!
//! Every run is one `phaserl` command line, so the plan (`--plan`) runs on any engine and this
//! module runs it here the same way, `workers` lines at a time, stage by stage: a line whose
//! `eval.json` exists does nothing and an interrupted one resumes from its checkpoint, so the
//! same command finishes an interrupted study. Each finished run's small outputs go to the
//! [`archive`] (`results/ft-study`), which lets the study resume on a new machine too: only
//! the stage-1 runs that a remaining run reads are trained again. `report` reads the finished
//! runs back.

pub mod archive;
mod report;

pub use report::markdown;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phaserl_export::Variant;

use crate::algos::actor_critic::Learner;
use crate::envs::Body;
use crate::experiments::locomotion_table::{
    self, BODIES, CHECKPOINT_EVERY, EVAL_EPISODES, EVAL_SEED, PERIODIC_EVAL, TD3_COLUMNS,
    shell_quote,
};
use crate::{Error, Result};

/// The parents' and the long phase run's budget.
pub const LONG_STEPS: u64 = 1_000_000;
/// Each branch's own steps.
pub const BRANCH_STEPS: u64 = 200_000;
/// Seeds of the parents, the branches and the 200,000-step columns.
pub const SEEDS: u64 = 3;
/// Steps between checkpoints of the 1M runs and the branches (a checkpoint holds the replay,
/// up to a million transitions; its last one, at the end, is what a branch starts from).
pub const LONG_CHECKPOINT_EVERY: u64 = 50_000;
/// The soundness check's estimator: height and vertical velocity as Hopper's, two phases, and
/// thresholds far outside any height, so the band is always the first and the phase always 0.
pub const CONSTANT_ESTIMATOR: &str = "0,6,2,-10,10";
/// The learning-rate scale of fine-tuning and of its control.
pub const LR_SCALE: f64 = 0.1;

/// What one run of the study is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Arm {
    /// TD3-NP to [`LONG_STEPS`].
    Parent,
    /// A [`BRANCH_STEPS`] branch of the parent of its body and seed.
    Branch {
        /// The branch's variant (actor and critics).
        variant: Variant,
        /// Its learning rates over the parent's.
        lr_scale: f64,
    },
    /// Phase with [`CONSTANT_ESTIMATOR`], Table 3's L budget.
    ConstantPhase,
    /// Phase in the actor only, Table 3's L budget and thresholds.
    ActorOnly,
    /// Phase-TD3 to [`LONG_STEPS`] with Table 3's thresholds.
    PhaseLong,
    /// One of Table 3's TD3 columns (TD3-NP (L) or Phase-TD3 (L)), its own command line.
    Table3(locomotion_table::Column),
}

const PHASE: Variant = Variant::Functioned { control_points: 4 };

impl Arm {
    /// The branches' arms, in the study's order: (a) FT, (b) its learning-rate control, (c) np
    /// trained on.
    pub const BRANCHES: [Arm; 3] = [
        Arm::Branch {
            variant: PHASE,
            lr_scale: LR_SCALE,
        },
        Arm::Branch {
            variant: Variant::NoPhase,
            lr_scale: LR_SCALE,
        },
        Arm::Branch {
            variant: Variant::NoPhase,
            lr_scale: 1.0,
        },
    ];

    /// The run folder's name under the body's.
    pub fn folder(self) -> String {
        match self {
            Arm::Parent => "td3-np-1m".into(),
            Arm::Branch { variant, lr_scale } => {
                format!("branch-{}-lr{lr_scale}", variant.name())
            }
            Arm::ConstantPhase => "td3-phase-constant".into(),
            Arm::ActorOnly => "td3-phase-actor-only".into(),
            Arm::PhaseLong => "td3-phase-1m".into(),
            Arm::Table3(c) => c.folder(Learner::Td3),
        }
    }

    /// What the report calls it.
    pub fn label(self) -> String {
        match self {
            Arm::Parent => "TD3-NP (1M)".into(),
            Arm::Branch { variant, lr_scale } => {
                let which = match (variant, lr_scale == 1.0) {
                    (Variant::NoPhase, true) => "(c) np, full rates",
                    (Variant::NoPhase, false) => "(b) np, rates x 0.1",
                    _ => "(a) FT: phase, rates x 0.1",
                };
                format!("1M + 200k {which}")
            }
            Arm::ConstantPhase => "Phase-TD3 (L), constant phase".into(),
            Arm::ActorOnly => "Phase-TD3 (L), phase in the actor only".into(),
            Arm::PhaseLong => "Phase-TD3 (1M)".into(),
            Arm::Table3(c) => c.label(Learner::Td3),
        }
    }

    /// Environment steps the run trains for in all.
    pub fn total_steps(self) -> u64 {
        match self {
            Arm::Parent | Arm::PhaseLong => LONG_STEPS,
            Arm::Branch { .. } => LONG_STEPS + BRANCH_STEPS,
            Arm::ConstantPhase | Arm::ActorOnly => locomotion_table::SHORT_STEPS * 4,
            Arm::Table3(c) => c.total_steps(locomotion_table::SHORT_STEPS),
        }
    }

    /// Estimated seconds on one core of this project's machine (the steps it trains itself).
    fn seconds(self) -> f64 {
        let (steps, variant) = match self {
            Arm::Branch { variant, .. } => (BRANCH_STEPS, variant),
            Arm::Parent => (LONG_STEPS, Variant::NoPhase),
            Arm::PhaseLong | Arm::ConstantPhase => (self.total_steps(), PHASE),
            // The critics, most of an update's work, stay plain: about halfway.
            Arm::ActorOnly => {
                let s = self.total_steps() as f64;
                let rate = |v| locomotion_table::steps_per_second(Learner::Td3, v);
                return s / ((rate(PHASE) + rate(Variant::NoPhase)) / 2.0);
            }
            Arm::Table3(column) => {
                let sweep = td3_sweep();
                return sweep.seconds(&locomotion_table::Planned {
                    body: Body::Hopper,
                    column,
                    seed: 1,
                    folder: PathBuf::new(),
                });
            }
        };
        steps as f64 / locomotion_table::steps_per_second(Learner::Td3, variant)
    }

    /// The stage-1 arm whose run of the same body and seed this one reads: a branch its
    /// parent's last checkpoint, a phase run with Table 3's thresholds its TD3-NP (L) policy.
    pub fn reads(self) -> Option<Arm> {
        match self {
            Arm::Branch { .. } => Some(Arm::Parent),
            Arm::ActorOnly | Arm::PhaseLong | Arm::Table3(TD3_PHASE_L) => {
                Some(Arm::Table3(TD3_NP_L))
            }
            _ => None,
        }
    }

    /// The stage it runs in: 1 needs nothing, 2 reads stage 1's runs.
    pub fn stage(self) -> usize {
        match self {
            Arm::Parent | Arm::ConstantPhase | Arm::Table3(TD3_NP_L) => 1,
            _ => 2,
        }
    }
}

/// Table 3's TD3-NP (L) and Phase-TD3 (L) columns.
const TD3_NP_L: locomotion_table::Column = TD3_COLUMNS[0];
const TD3_PHASE_L: locomotion_table::Column = TD3_COLUMNS[2];
/// Table 3's Phase-TD3 (FT, L).
const TD3_FT_L: locomotion_table::Column = TD3_COLUMNS[3];

/// One run of the study.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    /// The body.
    pub body: Body,
    /// The arm.
    pub arm: Arm,
    /// The seed.
    pub seed: u64,
    /// Its folder under the study's.
    pub folder: PathBuf,
}

impl Planned {
    /// Whether this run reads `other` (see [`Arm::reads`]).
    pub fn reads(&self, other: &Planned) -> bool {
        self.arm.reads() == Some(other.arm) && (self.body, self.seed) == (other.body, other.seed)
    }
}

/// Every run, stage 1 first, each stage in the order the study needs its answers: the 1M
/// parents, then Table 3's TD3-NP (L) and the soundness check; then the branches, the
/// actor-only column, the 1M phase runs, and last Table 3's Phase-TD3 (L) and (FT, L) again
/// (for their occupancy; FT reads no stage-1 run, but is wanted last).
pub fn plan() -> Vec<Planned> {
    let mut runs = Vec::new();
    let mut add = |arm: Arm, bodies: &[Body], seeds: std::ops::RangeInclusive<u64>| {
        for seed in seeds {
            for &body in bodies {
                runs.push(Planned {
                    body,
                    arm,
                    seed,
                    folder: PathBuf::from(body.name())
                        .join(arm.folder())
                        .join(format!("seed{seed}")),
                });
            }
        }
    };
    let hopper = &[Body::Hopper];
    add(Arm::Parent, &BODIES, 1..=SEEDS);
    add(Arm::Table3(TD3_NP_L), &BODIES, 1..=SEEDS);
    add(Arm::ConstantPhase, hopper, 1..=SEEDS);
    for arm in Arm::BRANCHES {
        add(arm, &BODIES, 1..=SEEDS);
    }
    add(Arm::ActorOnly, hopper, 1..=SEEDS);
    add(Arm::PhaseLong, &BODIES, 1..=1);
    add(Arm::Table3(TD3_PHASE_L), &BODIES, 1..=SEEDS);
    add(Arm::Table3(TD3_FT_L), &BODIES, 1..=SEEDS);
    // Stable: each stage keeps the order above.
    runs.sort_by_key(|p| p.arm.stage());
    runs
}

/// The study's runs in their two stages.
pub fn stages(runs: &[Planned]) -> [Vec<&Planned>; 2] {
    let (first, rest) = runs.iter().partition(|p| p.arm.stage() == 1);
    [first, rest]
}

/// Table 3's TD3 sweep, whose command lines the study's Table 3 runs are.
fn td3_sweep() -> locomotion_table::Sweep {
    locomotion_table::Sweep {
        learner: Learner::Td3,
        ..locomotion_table::Sweep::default()
    }
}

/// The run folder of `arm`'s run of `body` and `seed` under `dir`.
fn folder_of(dir: &Path, body: Body, arm: Arm, seed: u64) -> PathBuf {
    dir.join(body.name())
        .join(arm.folder())
        .join(format!("seed{seed}"))
}

/// The shell command that performs and evaluates `p`, every path quoted: it does nothing when
/// the run's `eval.json` exists and resumes from the run's checkpoint when it has one.
pub fn command_line(exe: &str, dir: &Path, p: &Planned) -> String {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    let folder = dir.join(&p.folder);
    let body = p.body.name();
    let train = match p.arm {
        Arm::Table3(column) => {
            let sweep = td3_sweep();
            let planned = locomotion_table::Planned {
                body: p.body,
                column,
                seed: p.seed,
                folder: p.folder.clone(),
            };
            return sweep.command_line(exe, dir, &planned);
        }
        Arm::Branch { variant, lr_scale } => {
            let parent = folder_of(dir, p.body, Arm::Parent, p.seed);
            let mut t = format!(
                "train --branch-from {} --steps {BRANCH_STEPS} --variant {}",
                q(&parent),
                variant.name()
            );
            if lr_scale != 1.0 {
                let _ = write!(t, " --lr-scale {lr_scale}");
            }
            let _ = write!(t, " --checkpoint-every {LONG_CHECKPOINT_EVERY}");
            t
        }
        arm => {
            let (variant, protocol, steps, checkpoints) = match arm {
                Arm::Parent => ("np", "s", LONG_STEPS, LONG_CHECKPOINT_EVERY),
                Arm::PhaseLong => ("phase", "s", LONG_STEPS, LONG_CHECKPOINT_EVERY),
                _ => (
                    "phase",
                    "l",
                    locomotion_table::SHORT_STEPS,
                    CHECKPOINT_EVERY,
                ),
            };
            let mut t = format!(
                "train --env {body} --algo td3 --variant {variant} --protocol {protocol} --steps \
                 {steps} --seed {}",
                p.seed
            );
            // Table 3's thresholds: its TD3-NP (L) run of the same body and seed.
            let thresholds = folder_of(dir, p.body, Arm::Table3(TD3_NP_L), p.seed);
            match arm {
                Arm::ConstantPhase => {
                    let _ = write!(t, " --estimator {CONSTANT_ESTIMATOR}");
                }
                Arm::ActorOnly | Arm::PhaseLong => {
                    let _ = write!(
                        t,
                        " --estimator-from {}",
                        q(&thresholds.join("policy.phrl"))
                    );
                    if arm == Arm::ActorOnly {
                        t.push_str(" --critic-variant np");
                    }
                }
                _ => {}
            }
            let e = PERIODIC_EVAL;
            let _ = write!(
                t,
                " --eval-every {} --eval-episodes {} --eval-seed {} --checkpoint-every \
                 {checkpoints}",
                e.every, e.episodes, e.seed
            );
            t
        }
    };
    let exe = shell_quote(exe);
    format!(
        "test -f {done} || {{ {exe} {train} --out {f} --quiet --resume && {exe} eval {policy} \
         --env {body} --episodes {EVAL_EPISODES} --seed {EVAL_SEED} --json --out {done}; }}",
        done = q(&folder.join("eval.json")),
        policy = q(&folder.join("policy.phrl")),
        f = q(&folder),
    )
}

/// `--plan`'s header: what each stage holds and costs, with `workers` runs at a time, and what
/// of it is left to train (`todo`, from [`to_train`]).
pub fn plan_header(runs: &[Planned], workers: usize, todo: &[Planned]) -> String {
    let mut out = String::new();
    let total: f64 = runs.iter().map(|p| p.arm.seconds()).sum();
    let _ = writeln!(
        out,
        "# reproduce ft-study: {} runs in 2 stages, about {:.1} h with {workers} at a time at \
         the speeds of results/bench-ddpg.md's 2-core machine ({:.1} core-hours)",
        runs.len(),
        locomotion_table::wall_hours(total, workers),
        total / 3600.0
    );
    // From +0.0: an empty `sum` of floats is -0.0, which would print as "-0.0 core-hours".
    let left = todo.iter().map(|p| p.arm.seconds()).fold(0.0, |a, s| a + s);
    let _ = writeln!(
        out,
        "# left to train: {} runs, {:.1} core-hours, about {:.1} h (a run finished here or in \
         the archive is done; a finished stage-1 run that a remaining one reads is trained \
         again where its folder here is missing)",
        todo.len(),
        left / 3600.0,
        locomotion_table::wall_hours(left, workers),
    );
    let _ = writeln!(
        out,
        "# stage 1 needs nothing; stage 2 branches from stage 1's 1M runs and reads the \
         thresholds of its TD3-NP (L) runs, so stage 1 must finish first (its last lines, Table \
         3's FT, read nothing). Within a stage the lines are independent. A line whose eval.json exists does nothing; an interrupted one \
         resumes from its checkpoint."
    );
    let mut arms: Vec<(usize, String, usize, f64)> = Vec::new();
    for p in runs {
        let label = format!("{} {}", p.body.name(), p.arm.label());
        match arms.iter_mut().find(|a| a.1 == label) {
            Some(a) => {
                a.2 += 1;
                a.3 += p.arm.seconds();
            }
            None => arms.push((p.arm.stage(), label, 1, p.arm.seconds())),
        }
    }
    for stage in [1, 2] {
        let core_hours: f64 = arms.iter().filter(|a| a.0 == stage).map(|a| a.3).sum();
        let _ = writeln!(
            out,
            "# stage {stage}: {:.1} core-hours",
            core_hours / 3600.0
        );
        for (_, label, n, secs) in arms.iter().filter(|a| a.0 == stage) {
            let _ = writeln!(
                out,
                "#   {label}: {n} runs, {:.1} core-hours",
                secs / 3600.0
            );
        }
    }
    out
}

/// The runs of `runs` that [`execute_all`] trains: every one neither finished in `dir` nor in
/// `archive`, and every archived stage-1 run that one of those reads but `dir` lacks.
pub fn to_train(dir: &Path, archive: &Path, runs: &[Planned]) -> Vec<Planned> {
    let here = |p: &Planned| super::finished(dir, &p.folder);
    let remaining: Vec<&Planned> = runs
        .iter()
        .filter(|p| !here(p) && !archive::has(archive, p))
        .collect();
    let read_by_remaining = |s: &Planned| remaining.iter().any(|p| p.reads(s));
    runs.iter()
        .filter(|p| !here(p) && (!archive::has(archive, p) || read_by_remaining(p)))
        .cloned()
        .collect()
}

/// Runs [`to_train`]'s runs, `workers` at a time, each once the stage-1 run it reads has
/// finished, each stage-1 run followed by the runs that read it, each as `sh -c LINE` with its
/// output in `dir/logs/`. Each run that finishes, and first each found finished in `dir` but
/// missing from `archive`, is [archived](archive::keep), dated by `today`; `on_done` sees each
/// that was not archived before. A line that fails stops the handing out of new ones and is
/// reported.
pub fn execute_all(
    exe: &str,
    dir: &Path,
    archive: &Path,
    runs: &[Planned],
    workers: usize,
    today: impl Fn() -> String + Sync,
    on_done: impl Fn(&Planned) + Sync,
) -> Result<()> {
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(Error::io(&logs))?;
    let here = |p: &Planned| super::finished(dir, &p.folder);
    // A run finished here but not archived (its archiving was cut off, or its `--plan` line
    // ran by hand) is archived before anything else.
    for p in runs.iter().filter(|p| here(p) && !archive::has(archive, p)) {
        archive::keep(dir, archive, p, &today())?;
        on_done(p);
    }
    let todo = to_train(dir, archive, runs);
    let archiving = std::sync::Mutex::new(());
    super::in_parallel_after(
        &reading_order(&todo),
        workers,
        |p, other| p.reads(other),
        |p| {
            let name = p.folder.display().to_string().replace('/', "_");
            let log_path = logs.join(format!("{name}.txt"));
            let log = std::fs::File::create(&log_path).map_err(Error::io(&log_path))?;
            let err = log.try_clone().map_err(Error::io(&log_path))?;
            let status = std::process::Command::new("sh")
                .arg("-c")
                .arg(command_line(exe, dir, p))
                .stdout(log)
                .stderr(err)
                .status()
                .map_err(Error::io(Path::new("sh")))?;
            if !status.success() {
                return Err(Error::Usage(format!(
                    "{}: the run failed ({status}); its output is in {}",
                    p.folder.display(),
                    log_path.display()
                )));
            }
            // One at a time: runs finishing together share the archive's index.
            let _archiving = archiving.lock().unwrap_or_else(|e| e.into_inner());
            let new = !archive::has(archive, p);
            archive::keep(dir, archive, p, &today())?;
            if new {
                on_done(p);
            }
            Ok(())
        },
    )
}

/// `todo` with each stage-1 run right before the runs that read it: run in this order, waiting
/// only for what it reads, a parent's branches start as soon as it is done, so that a session
/// that ends mid-study leaves finished parents with finished branches rather than a stage of
/// parents alone (which a new machine would train again).
fn reading_order(todo: &[Planned]) -> Vec<&Planned> {
    let reads_one = |p: &Planned| todo.iter().any(|s| p.reads(s));
    let mut order = Vec::with_capacity(todo.len());
    for p in todo.iter().filter(|p| !reads_one(p)) {
        order.push(p);
        order.extend(todo.iter().filter(|r| r.reads(p)));
    }
    order
}

//! The `phaserl` command line: the parser and the dispatch. What the commands share lives
//! beside it: `args` (the flags more than one command takes), `output` (standard output that
//! ends quietly on a closed pipe, outputs checked before the work) and `config` (`--config`
//! files, both ways). Each command, its own flags and its output formats live in a module of
//! their own, as does `bench`.

use std::ffi::OsString;

use clap::{Parser, Subcommand};

use crate::{Error, Result};

/// `print!` for command output, through [`output::write_out`].
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::output::write_out(format_args!($($t)*)) };
}

/// `println!` for command output, through [`output::write_out`].
macro_rules! outln {
    () => { $crate::cli::output::write_out(format_args!("\n")) };
    ($($t:tt)*) => { $crate::cli::output::write_out(format_args!("{}\n", format_args!($($t)*))) };
}

mod act;
mod args;
mod bench;
mod config;
mod demo;
mod eval;
mod export;
mod footprint;
mod import;
mod import_onnx;
mod import_sb3;
mod init;
mod inspect;
mod output;
mod plot;
mod replay;
mod reproduce;
mod rollout;
mod train;

use act::{ActArgs, act};
use demo::{DemoArgs, demo};
use eval::{EvalArgs, eval};
use export::{ExportArgs, export};
use footprint::{FootprintArgs, footprint};
use import::{ImportArgs, import};
use import_onnx::{ImportOnnxArgs, import_onnx};
use import_sb3::{ImportSb3Args, import_sb3};
use init::{InitArgs, init};
use inspect::{InspectArgs, inspect};
use plot::{PlotArgs, plot};
use replay::{ReplayArgs, replay};
use reproduce::{ReproduceArgs, reproduce};
use rollout::{RolloutArgs, rollout};
use train::{TrainArgs, train};

#[derive(Parser, Debug)]
#[command(
    name = "phaserl",
    version,
    about = "Train, export, inspect and run phase-functioned policies",
    args_override_self = true,
    after_help = "Any command takes --config FILE.toml: each key = value becomes --key value (true adds a bare --key), placed before the command line's own flags, which therefore win."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Write a randomly initialised policy (a dry run for firmware before any training).
    Init(InitArgs),
    /// Summarise a policy file; --json prints everything, weights included.
    Inspect(InspectArgs),
    /// Run a policy through the runtime on one observation and phase.
    Act(ActArgs),
    /// Train a policy on a task and export it to OUT/policy.phrl, with a CSV log of every episode.
    Train(Box<TrainArgs>),
    /// Evaluate a policy greedily through the runtime (or a uniformly random policy).
    Eval(EvalArgs),
    /// Train and evaluate every cell of one of the paper's tables; write the table and curves.
    Reproduce(ReproduceArgs),
    /// The main job: train `phase` and `ip` DQN on Freeway briefly and compare them through the
    /// runtime.
    Demo(DemoArgs),
    /// Measure the trainer's DDPG update throughput against faer's GEMM rate on the same shapes.
    Bench(bench::BenchArgs),
    /// Re-run the runtime over an episode log (from eval or act --record) and report the first
    /// step whose outputs or action differ bit for bit; exit 0 only on a perfect match.
    Replay(ReplayArgs),
    /// What a policy costs a device: flash bytes, the RAM the runtime needs for it, and the
    /// stack depth of one action.
    Footprint(FootprintArgs),
    /// Step a MuJoCo task from a given state through the actions in a CSV file and print one
    /// JSON line per step (obs, reward, terminated), to compare against another simulator.
    Rollout(RolloutArgs),
    /// Draw the learning curves of one or more run folders (training returns, or with --eval
    /// the evaluations during training) into one PNG.
    Plot(PlotArgs),
    /// Re-export a `phase` policy as a precomputed phase table (N weight sets around the cycle,
    /// served by nearest sample or linear interpolation).
    Export(ExportArgs),
    /// Import a policy trained elsewhere, by its file: MODEL.onnx as import-onnx does, an SB3
    /// MODEL.zip or STATE.safetensors as import-sb3 does.
    Import(ImportArgs),
    /// Import a feed-forward policy from an ONNX model (Gemm or MatMul + Add layers, Relu,
    /// Tanh, Sigmoid) as a plain policy file.
    ImportOnnx(ImportOnnxArgs),
    /// Import a Stable-Baselines3 TD3, DDPG, SAC or DQN policy (its .zip or a safetensors state
    /// dict, with its VecNormalize statistics) as a plain policy file.
    ImportSb3(ImportSb3Args),
}

/// Parses `args` (program name first) and runs the command.
pub fn run<I, T>(args: I) -> Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args = config::expand_config(args.into_iter().map(Into::into).collect())?;
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) if e.use_stderr() => {
            // clap's message starts with its own "error: "; main adds one.
            let text = e.render().to_string();
            return Err(Error::Usage(
                text.trim_start_matches("error: ").trim_end().to_owned(),
            ));
        }
        Err(e) => {
            out!("{}", e.render());
            return Ok(());
        }
    };
    let done = match cli.command {
        Command::Init(a) => init(a),
        Command::Inspect(a) => inspect(a),
        Command::Act(a) => act(a),
        Command::Train(a) => train(*a),
        Command::Eval(a) => eval(a),
        Command::Reproduce(a) => reproduce(a),
        Command::Demo(a) => demo(a),
        Command::Bench(a) => bench::run(a),
        Command::Replay(a) => replay(a),
        Command::Footprint(a) => footprint(a),
        Command::Rollout(a) => rollout(a),
        Command::Export(a) => export(a),
        Command::Plot(a) => plot(a),
        Command::Import(a) => import(a),
        Command::ImportOnnx(a) => import_onnx(a),
        Command::ImportSb3(a) => import_sb3(a),
    };
    done.map_err(in_flag_words)
}

/// The library's errors speak of runs and policies; where one has a command-line remedy, the
/// command line adds it, in its flags.
fn in_flag_words(e: Error) -> Error {
    let remedy = match &e {
        Error::RunExists { .. } => "add --resume to continue it, or --force to replace it",
        Error::NoEstimator { .. } => {
            "give --estimator H,V,N,LOW,HIGH or --estimator-from NP_POLICY.phrl (a trained np \
             agent), or use --protocol ft"
        }
        _ => return e,
    };
    Error::Usage(format!("{e}: {remedy}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// clap's own consistency check of every command, flag, default and relation (conflicts,
    /// requirements, value ranges), without starting a process.
    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    /// Every command has its help.
    #[test]
    fn every_command_has_help() {
        let cli = Cli::command();
        let names: Vec<&str> = cli.get_subcommands().map(|c| c.get_name()).collect();
        assert_eq!(names.len(), 16, "{names:?}");
        for sub in cli.get_subcommands() {
            assert!(
                sub.get_about().is_some(),
                "{} has no description",
                sub.get_name()
            );
        }
    }
}

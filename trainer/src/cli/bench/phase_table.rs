//! `bench --what phase-table`: precomputed phase tables against the exact spline.

use serde::Serialize;

use phaserl_export::Variant;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use super::{BenchArgs, emit, median_rate};
use crate::{Error, Result};

#[derive(Debug, Serialize)]
struct TableRow {
    policy: String,
    weight_bytes: usize,
    file_bytes: usize,
    us_per_action: f64,
    max_action_error: f32,
}

/// The phase-table comparison of docs/runtime.md: a Hopper-sized phase actor (11-400-300-3, k = 4,
/// random weights, tanh outputs in [-1, 1]) exact and as tables.
pub(super) fn run(a: &BenchArgs) -> Result<()> {
    use crate::files::policy_file::{self, PolicyMeta};
    use crate::nn::Mlp;
    use phaserl_export::{Activation, Head, Interpolation, Provenance};
    use phaserl_runtime::{Action, Policy, Workspace};
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mlp = Mlp::<f32>::new(
        Variant::Functioned { control_points: 4 },
        &[11, 400, 300, 3],
        &[Activation::Relu, Activation::Relu, Activation::Tanh],
        &mut rng,
    )?;
    let (low, high) = ([-1.0f32; 3], [1.0f32; 3]);
    let meta = PolicyMeta {
        head: Head::Actor,
        action_bounds: Some((&low, &high)),
        estimator: None,
        provenance: Provenance {
            environment: "bench",
            algorithm: "init",
            seed: 1,
            training_steps: 0,
            trainer_version: crate::files::policy_file::TRAINER_VERSION,
        },
    };
    let exact = policy_file::encode(&mlp, &meta)?;
    let mut policies = vec![("exact spline (k = 4)".to_owned(), exact.clone())];
    for (n, interp, name) in [
        (50, Interpolation::Nearest, "nearest"),
        (200, Interpolation::Nearest, "nearest"),
        (1000, Interpolation::Nearest, "nearest"),
        (10, Interpolation::Linear, "linear"),
        (50, Interpolation::Linear, "linear"),
        (200, Interpolation::Linear, "linear"),
    ] {
        policies.push((
            format!("{n}-{name}"),
            crate::files::phase_table::tabulate(&exact, n, interp)?,
        ));
    }
    // 10,000 (observation, phase) pairs, phases uniform over several cycles.
    let inputs: Vec<(Vec<f32>, f32)> = (0..10_000)
        .map(|_| {
            let obs = (0..11).map(|_| rng.random_range(-2.0f32..2.0)).collect();
            (obs, rng.random_range(-20.0f32..20.0))
        })
        .collect();
    let mut ws = Box::new(Workspace::<512>::new());
    let actions = |bytes: &[u8], ws: &mut Workspace<512>| -> Result<Vec<[f32; 3]>> {
        let p = Policy::from_bytes(bytes)?;
        inputs
            .iter()
            .map(|(o, ph)| match p.act(ws, o, *ph)?.action {
                Action::Continuous(v) => Ok([v[0], v[1], v[2]]),
                Action::Discrete(_) => Err(Error::Usage("not an actor".into())),
            })
            .collect()
    };
    let reference = actions(&exact, &mut ws)?;
    if !a.json {
        outln!(
            "Phase tables on a Hopper-sized phase actor (11-400-300-3, k = 4, random weights), {} timing rounds of 1000 actions",
            a.rounds
        );
        outln!(
            "| policy | weight bytes | file bytes | us per action | largest action error (10,000 phases) |"
        );
        outln!("|---|---|---|---|---|");
    }
    for (name, bytes) in &policies {
        let got = actions(bytes, &mut ws)?;
        let max_err = got
            .iter()
            .zip(&reference)
            .flat_map(|(g, r)| g.iter().zip(r).map(|(x, y)| (x - y).abs()))
            .fold(0.0f32, f32::max);
        let p = Policy::from_bytes(bytes)?;
        let mut i = 0;
        let rate = median_rate(
            a.rounds,
            1000,
            || Ok(()),
            |_| {
                let (o, ph) = &inputs[i % inputs.len()];
                i += 1;
                std::hint::black_box(p.act(&mut *ws, o, *ph)?.outputs[0]);
                Ok(())
            },
        )?;
        let row = TableRow {
            policy: name.clone(),
            weight_bytes: p.file().payload().len(),
            file_bytes: bytes.len(),
            us_per_action: 1e6 / rate,
            max_action_error: max_err,
        };
        emit(a.json, &row, || {
            outln!(
                "| {} | {} | {} | {:.1} | {:.2e} |",
                row.policy,
                row.weight_bytes,
                row.file_bytes,
                row.us_per_action,
                row.max_action_error
            );
        })?;
    }
    Ok(())
}

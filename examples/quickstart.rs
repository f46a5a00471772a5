//! The whole path in one file: build a Phase-DQN-shaped network in the trainer, export it,
//! load the bytes in the runtime (as firmware would) and act at phases around the cycle,
//! checking that the runtime and the trainer agree.
//!
//! Run: `cargo run --release --example quickstart`

use phaserl::export::{Activation, Head, Provenance, Variant};
use phaserl::runtime::{Action, Policy, Workspace};
use phaserl::trainer::files::policy_file::{self, PolicyMeta, TRAINER_VERSION};
use phaserl::trainer::nn::{Mlp, MlpCache, Par};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // 30 inputs (three stacked grid-world frames), two hidden layers of 8, 5 actions; k = 4.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let variant = Variant::Functioned { control_points: 4 };
    let acts = [Activation::Relu, Activation::Relu, Activation::Linear];
    let mlp = Mlp::<f32>::new(variant, &[30, 8, 8, 5], &acts, &mut rng)?;
    let meta = PolicyMeta {
        head: Head::QValues,
        action_bounds: None,
        estimator: None,
        provenance: Provenance {
            environment: "none",
            algorithm: "init",
            seed: 7,
            training_steps: 0,
            trainer_version: TRAINER_VERSION,
        },
    };
    let bytes = policy_file::encode(&mlp, &meta)?;
    println!(
        "exported a {}-byte phase policy ({} parameters)",
        bytes.len(),
        mlp.params().len()
    );

    // The device side: borrow the bytes, own a fixed workspace, act.
    let mut ws = Workspace::<32>::new();
    let policy = Policy::load(&bytes, &ws)?;
    let obs: Vec<f32> = (0..30).map(|i| (i as f32 / 11.0) % 1.0).collect();
    let phases: Vec<f32> = (0..8)
        .map(|i| i as f32 * std::f32::consts::TAU / 8.0)
        .collect();

    // The trainer side: one batched forward pass over all eight phases.
    let batch_obs: Vec<f32> = phases.iter().flat_map(|_| obs.iter().copied()).collect();
    let mut cache = MlpCache::default();
    let trainer_q = mlp
        .forward(&batch_obs, &phases, phases.len(), &mut cache, Par::Seq)?
        .to_vec();

    println!(
        "{:>7}  {:>6}  {:>12}  q-values (runtime)",
        "phase", "action", "max |diff|"
    );
    for (s, &p) in phases.iter().enumerate() {
        let d = policy.act(&mut ws, &obs, p)?;
        let Action::Discrete(a) = d.action else {
            unreachable!("a Q policy")
        };
        let diff = d
            .outputs
            .iter()
            .zip(&trainer_q[s * 5..s * 5 + 5])
            .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
        println!("{p:>7.3}  {a:>6}  {diff:>12.2e}  {:?}", d.outputs);
    }
    Ok(())
}

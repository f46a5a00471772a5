//! Finite-difference checks of every backward pass: each layer kind (plain and phase-functioned
//! with k in {4, 5, 8}, every activation) and whole networks, at random phases and on knots.

use faer::Par;
use phaserl_export::{Activation, Variant};
use phaserl_trainer::nn::{Mlp, MlpCache};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

const TAU: f32 = std::f32::consts::TAU;

/// `L = sum r * y` for fixed random `r`, so `dL/dy = r`.
fn loss(mlp: &Mlp<f64>, obs: &[f32], phases: &[f32], r: &[f64]) -> f64 {
    let mut cache = MlpCache::default();
    let y = mlp
        .forward(obs, phases, phases.len(), &mut cache, Par::Seq)
        .unwrap();
    y.iter().zip(r).map(|(a, b)| a * b).sum()
}

fn phases_for(k: usize, batch: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<f32> {
    let mut p: Vec<f32> = (0..batch)
        .map(|_| rng.random_range(-20.0f32..20.0))
        .collect();
    // Knots, 0, a full cycle and a large phase.
    let specials = [
        0.0,
        TAU,
        TAU / k as f32,
        2.0 * TAU / k as f32,
        -TAU / k as f32,
        1234.5,
    ];
    for (dst, s) in p.iter_mut().zip(specials) {
        *dst = s;
    }
    p
}

fn check(variant: Variant, widths: &[usize], acts: &[Activation], seed: u64) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mlp32 = Mlp::<f32>::new(variant, widths, acts, &mut rng).unwrap();
    let mut mlp = mlp32.cast::<f64>();
    let batch = 7;
    let obs: Vec<f32> = (0..batch * widths[0])
        .map(|_| rng.random_range(-1.5f32..1.5))
        .collect();
    let phases = phases_for(variant.control_points().max(4), batch, &mut rng);
    let r: Vec<f64> = (0..batch * mlp.output_dim())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();

    let mut cache = MlpCache::default();
    mlp.forward(&obs, &phases, batch, &mut cache, Par::Seq)
        .unwrap();
    let mut grads = vec![0.0f64; mlp.params().len()];
    mlp.backward(&mut cache, &r, Some(&mut grads), None, Par::Seq);

    let eps = 1e-6;
    let n = mlp.params().len();
    // Every parameter of small networks, a spread of indices of large ones.
    let step = (n / 400).max(1);
    let mut checked = 0;
    for i in (0..n).step_by(step) {
        let orig = mlp.params()[i];
        mlp.params_mut()[i] = orig + eps;
        let up = loss(&mlp, &obs, &phases, &r);
        mlp.params_mut()[i] = orig - eps;
        let down = loss(&mlp, &obs, &phases, &r);
        mlp.params_mut()[i] = orig;
        let numeric = (up - down) / (2.0 * eps);
        let tol = 1e-6 * numeric.abs().max(grads[i].abs()).max(1.0);
        assert!(
            (numeric - grads[i]).abs() <= tol,
            "{variant:?} {widths:?} param {i}: analytic {} numeric {numeric}",
            grads[i]
        );
        checked += 1;
    }
    assert!(checked >= n.min(400) / 2);
}

#[test]
fn plain_layers_every_activation() {
    for (s, act) in [Activation::Linear, Activation::Relu, Activation::Tanh]
        .into_iter()
        .enumerate()
    {
        for v in [Variant::NoPhase, Variant::InputPhase, Variant::InputSinCos] {
            check(v, &[5, 6], &[act], s as u64);
        }
    }
}

#[test]
fn phase_layers_every_activation_and_k() {
    for k in [4u16, 5, 8] {
        for (s, act) in [Activation::Linear, Activation::Relu, Activation::Tanh]
            .into_iter()
            .enumerate()
        {
            check(
                Variant::Functioned { control_points: k },
                &[5, 6],
                &[act],
                10 + s as u64 + u64::from(k),
            );
        }
    }
}

#[test]
fn whole_networks() {
    let acts = [Activation::Relu, Activation::Tanh, Activation::Linear];
    for (i, v) in [
        Variant::NoPhase,
        Variant::InputPhase,
        Variant::InputSinCos,
        Variant::Functioned { control_points: 4 },
        Variant::Functioned { control_points: 5 },
        Variant::Functioned { control_points: 8 },
    ]
    .into_iter()
    .enumerate()
    {
        check(v, &[9, 12, 10, 4], &acts, 100 + i as u64);
    }
}

/// The input gradient, by finite differences through an IP-free network (so that the staged
/// input is the observation itself).
#[test]
fn input_gradient() {
    for (i, v) in [Variant::NoPhase, Variant::Functioned { control_points: 4 }]
        .into_iter()
        .enumerate()
    {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(200 + i as u64);
        let mlp = Mlp::<f32>::new(
            v,
            &[6, 8, 3],
            &[Activation::Tanh, Activation::Linear],
            &mut rng,
        )
        .unwrap()
        .cast::<f64>();
        let batch = 4;
        let obs: Vec<f32> = (0..batch * 6)
            .map(|_| rng.random_range(-1.0f32..1.0))
            .collect();
        let phases = phases_for(4, batch, &mut rng);
        let r: Vec<f64> = (0..batch * 3)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let mut cache = MlpCache::default();
        mlp.forward(&obs, &phases, batch, &mut cache, Par::Seq)
            .unwrap();
        let mut grads = vec![0.0; mlp.params().len()];
        let mut d_in = vec![0.0; batch * 6];
        mlp.backward(&mut cache, &r, Some(&mut grads), Some(&mut d_in), Par::Seq);
        // Observations are f32, so perturb by an f32-representable step.
        let eps = 1.0f32 / 1024.0;
        for j in 0..obs.len() {
            let mut o = obs.clone();
            o[j] += eps;
            let up = loss(&mlp, &o, &phases, &r);
            o[j] = obs[j] - eps;
            let down = loss(&mlp, &o, &phases, &r);
            let numeric = (up - down) / (2.0 * f64::from(eps));
            assert!(
                (numeric - d_in[j]).abs() <= 1e-4 * numeric.abs().max(1.0),
                "input {j}: {} vs {numeric}",
                d_in[j]
            );
        }
    }
}

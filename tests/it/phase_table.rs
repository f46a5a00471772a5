//! Precomputed phase tables (`phaserl export --table`): at its sample phases a table gives the
//! spline's outputs, nearest tables serve the nearest sample, linear ones read both, the
//! error shrinks as samples grow, recurrent policies tabulate too, and bad requests are refused.

use std::f32::consts::TAU;

use phaserl_export::PolicyFile;
use phaserl_export::{Activation, Head, Interpolation, Variant};
use phaserl_runtime::{Policy, RecurrentState, Workspace};
use phaserl_trainer::files::phase_table::tabulate;
use phaserl_trainer::nn::RecurrentNet;

fn outputs(bytes: &[u8], obs: &[f32], phase: f32) -> Vec<f32> {
    let p = Policy::from_bytes(bytes).unwrap();
    let mut ws = Box::new(Workspace::<512>::new());
    let mut state = RecurrentState::<64>::new();
    p.step(&mut *ws, &mut state, obs, phase)
        .unwrap()
        .outputs
        .to_vec()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn actor() -> Vec<u8> {
    crate::support::random_policy(
        Variant::Functioned { control_points: 5 },
        &[11, 40, 30, 3],
        Head::Actor,
        true,
        9,
    )
    .1
}

#[test]
fn at_its_samples_a_table_is_the_spline() {
    let exact = actor();
    let obs: Vec<f32> = (0..11).map(|i| (i as f32 * 0.3).cos()).collect();
    for interp in [Interpolation::Nearest, Interpolation::Linear] {
        let n = 24;
        let table = tabulate(&exact, n, interp).unwrap();
        let file = PolicyFile::parse(&table).unwrap();
        assert_eq!(
            file.header().variant,
            Variant::Table {
                samples: n as u16,
                interpolation: interp
            }
        );
        for s in 0..n {
            let p = TAU * (s as f32 / n as f32);
            let d = max_diff(&outputs(&table, &obs, p), &outputs(&exact, &obs, p));
            assert!(d < 2e-6, "{interp:?} sample {s}: {d}");
        }
    }
}

#[test]
fn nearest_serves_the_closest_sample_and_linear_interpolates() {
    let exact = actor();
    let n = 16;
    let nearest = tabulate(&exact, n, Interpolation::Nearest).unwrap();
    let linear = tabulate(&exact, n, Interpolation::Linear).unwrap();
    let obs = vec![0.4f32; 11];
    let step = TAU / n as f32;
    for s in [0, 3, 15] {
        let at = step * s as f32;
        // Just below the midpoint to the next sample: still sample s; just above: s + 1.
        let below = outputs(&nearest, &obs, at + 0.45 * step);
        assert_eq!(below, outputs(&nearest, &obs, at), "sample {s}");
        let above = outputs(&nearest, &obs, at + 0.55 * step);
        assert_eq!(above, outputs(&nearest, &obs, at + step), "sample {s} + 1");
        // Linear reads both samples: at the midpoint it equals neither endpoint.
        let mid = outputs(&linear, &obs, at + 0.5 * step);
        assert_ne!(mid, outputs(&linear, &obs, at));
        assert_ne!(mid, outputs(&linear, &obs, at + step));
    }
}

#[test]
fn more_samples_give_smaller_errors() {
    let exact = actor();
    let mut rng = crate::support::rng(2);
    use rand::RngExt;
    let inputs: Vec<(Vec<f32>, f32)> = (0..400)
        .map(|_| {
            (
                (0..11).map(|_| rng.random_range(-2.0f32..2.0)).collect(),
                rng.random_range(-10.0f32..10.0),
            )
        })
        .collect();
    let err = |n, interp| {
        let t = tabulate(&exact, n, interp).unwrap();
        inputs
            .iter()
            .map(|(o, p)| max_diff(&outputs(&t, o, *p), &outputs(&exact, o, *p)))
            .fold(0.0, f32::max)
    };
    let linear: Vec<f32> = [8, 32, 128]
        .into_iter()
        .map(|n| err(n, Interpolation::Linear))
        .collect();
    let nearest: Vec<f32> = [8, 32, 128]
        .into_iter()
        .map(|n| err(n, Interpolation::Nearest))
        .collect();
    assert!(linear[0] > linear[1] && linear[1] > linear[2], "{linear:?}");
    assert!(
        nearest[0] > nearest[1] && nearest[1] > nearest[2],
        "{nearest:?}"
    );
    assert!(
        linear[2] < nearest[2],
        "linear beats nearest at equal samples"
    );
    assert!(linear[0] > 0.0, "a coarse table is not exact");
}

#[test]
fn recurrent_policies_tabulate_and_bad_requests_are_refused() {
    let net = RecurrentNet::<f32>::new(
        Variant::Functioned { control_points: 4 },
        10,
        8,
        &[8, 5],
        &[Activation::Relu, Activation::Linear],
        &mut crate::support::rng(5),
    )
    .unwrap();
    let bytes = crate::support::recurrent_policy_bytes(&net);
    let table = tabulate(&bytes, 8, Interpolation::Linear).unwrap();
    let obs = vec![1.0f32; 10];
    let d = max_diff(
        &outputs(&table, &obs, TAU / 8.0),
        &outputs(&bytes, &obs, TAU / 8.0),
    );
    assert!(d < 2e-6, "{d}");
    for bad in [0, 1, 5000] {
        assert!(
            tabulate(&bytes, bad, Interpolation::Linear).is_err(),
            "{bad}"
        );
    }
    let (_, plain) =
        crate::support::random_policy(Variant::InputPhase, &[4, 8, 2], Head::QValues, false, 1);
    assert!(
        tabulate(&plain, 8, Interpolation::Nearest).is_err(),
        "needs a phase policy"
    );
    assert!(
        tabulate(&table, 8, Interpolation::Nearest).is_err(),
        "a table of a table"
    );
}

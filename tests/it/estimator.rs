//! The height-band phase estimator (runtime, `no_std`): the phase sequence over a synthetic
//! hop, its memory at zero velocity, its parameters through the policy file, and bad input.

use crate::support::provenance;
use std::f32::consts::{PI, TAU};

use phaserl_export::{EstimatorSpec, Head, PolicyFile, Variant};
use phaserl_runtime::{Error, PhaseEstimator, Policy};
use phaserl_trainer::files::policy_file::{self, PolicyMeta};

const SPEC: EstimatorSpec = EstimatorSpec {
    height_index: 0,
    velocity_index: 1,
    phases: 8,
    low: 1.0,
    high: 2.0,
};

#[test]
fn one_hop_runs_once_around_the_cycle() {
    let mut e = PhaseEstimator::new(SPEC).unwrap();
    // Up from the ground past the top, then down again: (height, vertical velocity).
    let hop = [
        (0.9, 1.0),   // on the ground, rising: 0
        (1.1, 1.0),   // band 0: 0
        (1.3, 1.0),   // band 1: 2pi/8
        (1.6, 1.0),   // band 2: 4pi/8
        (1.8, 1.0),   // band 3: 6pi/8
        (2.1, 1.0),   // at or above the top: pi
        (2.1, 0.0),   // the apex: keeps pi
        (1.8, -1.0),  // falling through band 3: 2pi - 6pi/8
        (1.3, -1.0),  // band 1: 2pi - 2pi/8
        (1.05, -1.0), // band 0: 0
        (0.8, -1.0),  // on the ground: 0
        (0.8, 0.0),   // standing: keeps 0
    ];
    let step = TAU / 8.0;
    let expected = [
        0.0,
        0.0,
        step,
        2.0 * step,
        3.0 * step,
        PI,
        PI,
        TAU - 3.0 * step,
        TAU - step,
        0.0,
        0.0,
        0.0,
    ];
    for (i, (&(h, v), &want)) in hop.iter().zip(&expected).enumerate() {
        let got = e.phase(&[h, v]).unwrap();
        assert!((got - want).abs() < 1e-6, "step {i}: {got} != {want}");
    }
    // The memory: after a reset, a zero velocity gives phase 0 again.
    e.phase(&[1.6, 1.0]).unwrap();
    assert!(e.phase(&[1.6, 0.0]).unwrap() > 0.0);
    e.reset();
    assert_eq!(e.phase(&[1.6, 0.0]).unwrap(), 0.0);
}

#[test]
fn the_parameters_travel_in_the_policy_file() {
    let (mlp, _) = crate::support::random_policy(
        Variant::Functioned { control_points: 4 },
        &[11, 16, 3],
        Head::Actor,
        false,
        2,
    );
    let spec = EstimatorSpec {
        height_index: 0,
        velocity_index: 6,
        phases: 6,
        low: 1.05,
        high: 1.42,
    };
    let (low, high) = ([-1.0f32; 3], [1.0f32; 3]);
    let bytes = policy_file::encode(
        &mlp,
        &PolicyMeta {
            head: Head::Actor,
            action_bounds: Some((&low, &high)),
            estimator: Some(spec),
            provenance: provenance("hopper-v5", "init", 0),
        },
    )
    .unwrap();
    assert_eq!(
        PolicyFile::parse(&bytes).unwrap().header().estimator,
        Some(spec)
    );
    let mut e = Policy::from_bytes(&bytes)
        .unwrap()
        .estimator()
        .unwrap()
        .unwrap();
    assert_eq!(*e.spec(), spec);
    let mut obs = [0.0f32; 11];
    obs[0] = 1.3;
    obs[6] = -0.5;
    let band = 2; // (1.3 - 1.05) / (0.37 / 3) = 2.03
    let want = TAU - TAU * band as f32 / 6.0;
    assert!((e.phase(&obs).unwrap() - want).abs() < 1e-6);
    // No estimator in an ordinary file.
    let (_, plain) =
        crate::support::random_policy(Variant::NoPhase, &[3, 2], Head::QValues, false, 1);
    assert!(
        Policy::from_bytes(&plain)
            .unwrap()
            .estimator()
            .unwrap()
            .is_none()
    );
}

#[test]
fn bad_parameters_and_inputs_are_errors() {
    for bad in [
        EstimatorSpec { phases: 3, ..SPEC },
        EstimatorSpec { phases: 0, ..SPEC },
        EstimatorSpec { low: 2.0, ..SPEC },
        EstimatorSpec {
            high: f32::NAN,
            ..SPEC
        },
    ] {
        assert_eq!(PhaseEstimator::new(bad).unwrap_err(), Error::Estimator);
    }
    let mut e = PhaseEstimator::new(SPEC).unwrap();
    assert!(matches!(
        e.phase(&[f32::NAN, 1.0]),
        Err(Error::NonFiniteObservation { index: 0 })
    ));
    assert!(matches!(
        e.phase(&[1.0]),
        Err(Error::ObservationLength { .. })
    ));
}

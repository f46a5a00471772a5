//! What the runtime's tests build crafted policies from: a Q-policy header over given layers,
//! dense layer specs, and every variant.

use phaserl_export::{
    Activation, DenseSpec, Head, Header, Interpolation, LayerSpec, Provenance, Variant,
};

/// A Q policy's header: observation width 3, no normalisation, no estimator.
pub fn header(variant: Variant, layers: &[LayerSpec]) -> Header<'static> {
    Header {
        variant,
        head: Head::QValues,
        observation_dim: 3,
        observation_norm: false,
        layers: layers.iter().copied().collect(),
        estimator: None,
        provenance: Provenance {
            environment: "test",
            algorithm: "init",
            seed: 0,
            training_steps: 0,
            trainer_version: "test",
        },
    }
}

/// A dense layer.
pub fn dense(inputs: u32, outputs: u32, activation: Activation) -> LayerSpec {
    LayerSpec::Dense(DenseSpec {
        inputs,
        outputs,
        activation,
    })
}

/// Every variant, both kinds of phase table included.
pub const VARIANTS: [Variant; 6] = [
    Variant::NoPhase,
    Variant::InputPhase,
    Variant::InputSinCos,
    Variant::Functioned { control_points: 4 },
    Variant::Table {
        samples: 8,
        interpolation: Interpolation::Nearest,
    },
    Variant::Table {
        samples: 8,
        interpolation: Interpolation::Linear,
    },
];

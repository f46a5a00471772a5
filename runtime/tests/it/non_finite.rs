//! A NaN or an infinity anywhere in a forward pass is an error, in every variant and layer
//! kind, even where an activation would hide it (`relu(NaN)` is 0, `tanh(inf)` and
//! `sigmoid(inf)` are 1): crafted policies whose weights (about 3e38) overflow f32.

use crate::support::{VARIANTS, dense, header};
use phaserl_export::layout::Layout;
use phaserl_export::{Activation, GruSpec, LayerSpec, Variant, encode_to_vec};
use phaserl_runtime::{Error, Policy, RecurrentState, Workspace};

/// A Q policy of `variant` with these layers, every weight and bias `value`.
fn policy(variant: Variant, layers: &[LayerSpec], value: f32) -> Vec<u8> {
    let header = header(variant, layers);
    let layout = Layout::of(&header).unwrap();
    // Alternate signs, so that sums of huge terms overflow to both infinities and meet as NaN.
    let payload: Vec<f32> = (0..layout.len)
        .map(|i| if i % 3 == 0 { -value } else { value })
        .collect();
    encode_to_vec(&header, &payload).unwrap()
}

fn act(bytes: &[u8]) -> Result<Vec<f32>, Error> {
    let mut ws = Box::new(Workspace::<64>::new());
    let mut state = RecurrentState::<16>::new();
    let p = Policy::load(bytes, &*ws)?;
    let obs = [1.0f32, 0.5, -0.25];
    Ok(p.step(&mut *ws, &mut state, &obs, 1.3)?.outputs.to_vec())
}

#[test]
fn overflow_is_an_error_in_every_variant_and_layer_kind() {
    for variant in VARIANTS {
        let extra = variant.extra_inputs() as u32;
        for (kind, activation) in [
            ("relu", Activation::Relu),
            ("tanh", Activation::Tanh),
            ("linear", Activation::Linear),
        ] {
            let layers = [
                dense(3 + extra, 8, Activation::Relu),
                dense(8, 3, activation),
            ];
            let sane = policy(variant, &layers, 0.01);
            assert!(act(&sane).is_ok(), "{variant:?} {kind}: a sane policy acts");
            let huge = policy(variant, &layers, 3e38);
            assert_eq!(
                act(&huge),
                Err(Error::NonFiniteOutput),
                "{variant:?} {kind}: an overflow hidden by the activations"
            );
        }
        let gru = [
            LayerSpec::Gru(GruSpec {
                inputs: 3 + extra,
                hidden: 4,
            }),
            dense(4, 3, Activation::Relu),
        ];
        assert!(act(&policy(variant, &gru, 0.01)).is_ok(), "{variant:?} GRU");
        assert_eq!(
            act(&policy(variant, &gru, 3e38)),
            Err(Error::NonFiniteOutput),
            "{variant:?}: an overflow inside the GRU's gates"
        );
    }
}

//! 16- and 8-bit weights in the kernels. An f16 policy computes exactly what the f32 policy
//! holding its decoded weights computes, bit for bit, in every variant and layer kind (the
//! weights widen exactly and the sums keep their order); an i8 row is its integer sum times the
//! row's scale plus the bias, in that order.

use crate::support::{VARIANTS, dense, header};
use phaserl_export::layout::Layout;
use phaserl_export::{
    Activation, GruSpec, Header, LayerSpec, PolicyFile, Variant, WeightEncoding, encode_to_vec,
    encode_to_vec_with,
};
use phaserl_runtime::{Policy, RecurrentState, Workspace};

fn payload(h: &Header<'_>) -> Vec<f32> {
    let n = Layout::of(h).unwrap().len;
    (0..n).map(|i| ((i as f32) * 0.731).sin() * 0.6).collect()
}

/// The outputs of three steps of `bytes` at a few phases (the state carries over).
fn run(bytes: &[u8]) -> Vec<u32> {
    let mut ws = Box::new(Workspace::<128>::new());
    let mut state = RecurrentState::<32>::new();
    let p = Policy::load(bytes, &*ws).unwrap();
    let mut out = Vec::new();
    for (t, phase) in [0.3f32, 2.9, 5.7].into_iter().enumerate() {
        let obs = [1.0f32 - t as f32, 0.5, -0.25 * t as f32];
        let step = p.step(&mut *ws, &mut state, &obs, phase).unwrap();
        out.extend(step.outputs.iter().map(|v| v.to_bits()));
    }
    out
}

/// Widths that leave a tail after the eight-lane blocks and after the row groups.
fn networks(extra: u32) -> [Vec<LayerSpec>; 2] {
    [
        vec![
            dense(3 + extra, 21, Activation::Relu),
            dense(21, 13, Activation::Tanh),
            dense(13, 3, Activation::Linear),
        ],
        vec![
            LayerSpec::Gru(GruSpec {
                inputs: 3 + extra,
                hidden: 11,
            }),
            dense(11, 3, Activation::Linear),
        ],
    ]
}

/// For every variant and network: the policy in `encoding`, and the f32 policy holding its
/// decoded weights.
fn with_decoded_twins(encoding: WeightEncoding) -> Vec<(String, Vec<u8>, Vec<u8>)> {
    let mut twins = Vec::new();
    for variant in VARIANTS {
        for layers in networks(variant.extra_inputs() as u32) {
            let h = header(variant, &layers);
            let quantized = encode_to_vec_with(&h, &payload(&h), encoding).unwrap();
            let decoded: Vec<f32> = PolicyFile::parse(&quantized).unwrap().values().collect();
            let f32 = encode_to_vec(&h, &decoded).unwrap();
            twins.push((format!("{variant:?} {layers:?}"), quantized, f32));
        }
    }
    twins
}

#[test]
fn f16_acts_exactly_as_its_decoded_f32_weights() {
    for (case, f16, f32) in with_decoded_twins(WeightEncoding::F16) {
        assert_eq!(run(&f16), run(&f32), "{case}");
    }
}

#[test]
fn i8_is_close_to_its_decoded_f32_weights() {
    for (case, i8, f32) in with_decoded_twins(WeightEncoding::I8) {
        for (a, b) in run(&i8).into_iter().zip(run(&f32)) {
            let (a, b) = (f32::from_bits(a), f32::from_bits(b));
            // Only the rounding differs: `scale * sum(q x)` against `sum((q scale) x)`.
            assert!(
                (a - b).abs() <= 1e-5 * (1.0 + b.abs()),
                "{case}: {a} vs {b}"
            );
        }
    }
}

/// One linear layer of three inputs: `scale * (((0 + q0 x0) + q1 x1) + q2 x2) + b` per row,
/// bit for bit.
#[test]
fn i8_row_is_scale_times_integer_sum_plus_bias() {
    let h = header(Variant::NoPhase, &[dense(3, 5, Activation::Linear)]);
    let bytes = encode_to_vec_with(&h, &payload(&h), WeightEncoding::I8).unwrap();
    let file = PolicyFile::parse(&bytes).unwrap();
    let gate = file.layout().layers[0].gates().next().unwrap().clone();
    let (w, bias) = (file.weights(&gate), file.array(&gate.bias));
    let obs = [0.7f32, -1.3, 2.1];
    let mut ws = Workspace::<8>::new();
    let p = Policy::load(&bytes, &ws).unwrap();
    let got = p.act(&mut ws, &obs, 0.0).unwrap().outputs.to_vec();
    for (o, &g) in got.iter().enumerate() {
        let mut s = 0.0f32;
        for (i, x) in obs.iter().enumerate() {
            s += f32::from(w.as_bytes()[o * 3 + i] as i8) * x;
        }
        let expected = w.scales().get(o).unwrap() * s + bias.get(o).unwrap();
        assert_eq!(g.to_bits(), expected.to_bits(), "row {o}");
    }
}

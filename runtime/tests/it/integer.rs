//! Integer layers (format version 5) against a reference written from `FORMAT.md`: every
//! accumulator a plain sum of `i64` products over the file's arrays, every rounding step the one
//! `math::integer` names. The runtime's staged layout, its two-row kernels, the blend of one, two
//! or four weight sets and the requantization chain must give the same bits in every variant;
//! the f32 policy stays close; and a file whose integer arrays are out of range is refused.

use crate::support::{VARIANTS, dense, header};
use phaserl_export::integer::i32_at;
use phaserl_export::layout::Layout;
use phaserl_export::{
    Activation, Error as FormatError, GruSpec, Header, IntegerMode, LayerSpec, PolicyFile,
    Quantizer, Variant, encode_integer_to_vec, encode_to_vec,
};
use phaserl_runtime::math::integer::{blend, coefficient, quantize, quantize_wide, requantize};
use phaserl_runtime::math::{ControlPoints, PhaseFunction, PhaseTable, activate, phase_inputs};
use phaserl_runtime::probe::LayerInput;
use phaserl_runtime::{Error, Observation, Policy, RecurrentState, Workspace};

fn payload(h: &Header<'_>) -> Vec<f32> {
    let n = Layout::of(h).unwrap().len;
    (0..n).map(|i| ((i as f32) * 0.731).sin() * 0.6).collect()
}

/// Dense networks whose widths leave tails after the blocks of four and an odd output, with
/// every activation an integer layer handles.
fn networks(inputs: u32) -> Vec<Vec<LayerSpec>> {
    vec![
        vec![
            dense(inputs, 21, Activation::Relu),
            dense(21, 13, Activation::Relu),
            dense(13, 3, Activation::Linear),
        ],
        vec![
            dense(inputs, 8, Activation::Tanh),
            dense(8, 9, Activation::Linear),
            dense(9, 5, Activation::Sigmoid),
            dense(5, 2, Activation::Tanh),
        ],
        vec![dense(inputs, 4, Activation::Linear)],
    ]
}

/// Quantizers for every layer's input: ranges a little wider than the payload's activations
/// can reach, and a zero point that moves with the range.
fn mode(layers: &[LayerSpec]) -> IntegerMode {
    let mut inputs = heapless::Vec::new();
    for (l, layer) in layers.iter().enumerate() {
        let q = match layer {
            LayerSpec::Dense(_) if l == 0 => Some(Quantizer {
                scale: 4.0 / 255.0,
                zero_point: 0,
            }),
            LayerSpec::Dense(_) => Some(Quantizer {
                scale: 3.0 / 255.0,
                zero_point: -40,
            }),
            LayerSpec::Gru(_) => None,
        };
        inputs.push(q).unwrap();
    }
    IntegerMode {
        inputs,
        input_bits: 8,
    }
}

/// [`mode`] with the network's input quantized to 16 bits (symmetric: zero point 0).
fn wide(layers: &[LayerSpec]) -> IntegerMode {
    let mut m = mode(layers);
    m.input_bits = 16;
    if let Some(Some(q)) = m.inputs.first_mut() {
        *q = Quantizer {
            scale: 2.0 / 32767.0,
            zero_point: 0,
        };
    }
    m
}

/// The weight sets and coefficients a phase selects, as `FORMAT.md` says.
fn control_points(variant: Variant, phase: f32) -> Option<ControlPoints> {
    match variant {
        Variant::Functioned { control_points } => Some(
            PhaseFunction::new(control_points.into())
                .unwrap()
                .eval(phase)
                .unwrap(),
        ),
        Variant::Table {
            samples,
            interpolation,
        } => Some(
            PhaseTable::new(samples.into(), interpolation)
                .unwrap()
                .eval(phase)
                .unwrap(),
        ),
        _ => None,
    }
}

/// The network's outputs computed from `FORMAT.md` over the file's integer arrays.
fn reference(file: &PolicyFile<'_>, obs: &[f32], phase: f32) -> Vec<f32> {
    let h = file.header();
    let mut x: Vec<f32> = obs.to_vec();
    let (extra, n) = phase_inputs(h.variant, phase).unwrap();
    x.extend_from_slice(&extra[..n]);
    let (sets, coefficients): (Vec<usize>, Vec<i32>) = match control_points(h.variant, phase) {
        Some(c) => (0..usize::from(c.used))
            .map(|k| (usize::from(c.indices[k]), coefficient(c.weights[k])))
            .unzip(),
        None => (vec![0], vec![32768]),
    };
    // The current layer's input: as f32 values, or as int8 `q` with its zero point.
    let mut q: Vec<i32> = Vec::new();
    let mut values = Some(x);
    for (l, spec) in h.layers.iter().enumerate() {
        let LayerSpec::Dense(d) = spec else {
            panic!("dense layers only")
        };
        let arrays = file.integer_dense(l).unwrap();
        let (inputs, outputs) = (d.inputs as usize, d.outputs as usize);
        if let Some(v) = values.take() {
            q = v
                .iter()
                .map(|&v| match arrays.input_bits {
                    16 => quantize_wide(v, arrays.input.scale),
                    _ => quantize(v, arrays.input.scale, arrays.input.zero_point),
                })
                .collect();
        }
        let z_in = i64::from(arrays.input.zero_point);
        let mut out_q = Vec::new();
        let mut out_f = Vec::new();
        for o in 0..outputs {
            let acc: Vec<i32> = sets
                .iter()
                .map(|&s| {
                    let row = (s * outputs + o) * inputs;
                    let sum: i64 = (0..inputs)
                        .map(|i| {
                            let w = i64::from(arrays.weights[row + i] as i8);
                            w * (i64::from(q[i]) - z_in)
                        })
                        .sum();
                    (sum + i64::from(i32_at(arrays.bias, s * outputs + o))) as i32
                })
                .collect();
            let t = match acc.len() {
                1 => acc[0],
                2 => blend([coefficients[0], coefficients[1]], [acc[0], acc[1]]),
                _ => blend(
                    [
                        coefficients[0],
                        coefficients[1],
                        coefficients[2],
                        coefficients[3],
                    ],
                    [acc[0], acc[1], acc[2], acc[3]],
                ),
            };
            let unit = arrays.input.scale * arrays.scales.get(o).unwrap();
            match arrays.output {
                Some(out) => {
                    let z = i32::from(out.zero_point);
                    out_q.push(match d.activation {
                        Activation::Relu | Activation::Linear => {
                            let lowest = if d.activation == Activation::Relu {
                                z
                            } else {
                                -128
                            };
                            let m = i32_at(arrays.multipliers, o);
                            let s = i32_at(arrays.shifts, o);
                            (requantize(t, m, s) + z).clamp(lowest, 127)
                        }
                        a => quantize(activate(a, t as f32 * unit), out.scale, out.zero_point),
                    });
                }
                None => out_f.push(activate(d.activation, t as f32 * unit)),
            }
        }
        if arrays.output.is_some() {
            q = out_q;
        } else {
            values = Some(out_f);
        }
    }
    values.unwrap()
}

fn observations() -> Vec<[f32; 3]> {
    (0..12)
        .map(|t| {
            let t = t as f32;
            [(0.9 * t).sin() * 1.4, (0.37 * t).cos(), -0.2 * t + 1.0]
        })
        .collect()
}

const PHASES: [f32; 8] = [0.0, 0.3, 1.1, 2.9, std::f32::consts::PI, 4.4, 5.7, -2.0];

/// Every variant and network, with an 8- and a 16-bit input: the runtime's integer outputs are
/// the reference's bits.
#[test]
fn integer_layers_match_the_reference() {
    let mut checked = 0;
    for (variant, wide_input) in VARIANTS.iter().flat_map(|&v| [(v, false), (v, true)]) {
        for layers in networks(3 + variant.extra_inputs() as u32) {
            let h = header(variant, &layers);
            let m = if wide_input {
                wide(&layers)
            } else {
                mode(&layers)
            };
            let bytes = encode_integer_to_vec(&h, &payload(&h), &m).unwrap();
            let file = PolicyFile::parse(&bytes).unwrap();
            assert_eq!(file.version(), 5);
            let mut ws = Workspace::<64>::new();
            let p = Policy::load(&bytes, &ws).unwrap();
            for obs in observations() {
                for phase in PHASES {
                    let want = reference(&file, &obs, phase);
                    let got = p.act(&mut ws, &obs, phase).unwrap();
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(
                        bits(got.outputs),
                        bits(&want),
                        "{} {layers:?} obs {obs:?} phase {phase}",
                        variant.name()
                    );
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, 2 * VARIANTS.len() * 3 * 12 * PHASES.len());
}

/// The probe shows the int8 activations between integer layers, in range and with the
/// layer's zero point at the real 0 after a ReLU.
#[test]
fn probe_sees_int8_activations() {
    let layers = networks(3).remove(0);
    let h = header(Variant::NoPhase, &layers);
    let bytes = encode_integer_to_vec(&h, &payload(&h), &mode(&layers)).unwrap();
    let mut ws = Workspace::<64>::new();
    let p = Policy::load(&bytes, &ws).unwrap();
    let mut seen = Vec::new();
    p.decide_probed(
        &mut ws,
        &mut [],
        Observation::Values(&[0.5, -1.0, 2.0]),
        0.0,
        |l, input| match input {
            LayerInput::Values(v) => seen.push((l, v.len(), None)),
            LayerInput::Quantized(q) => {
                let values: Vec<i32> = (0..q.len()).map(|j| q.get(j).unwrap()).collect();
                assert!(q.get(q.len()).is_none());
                seen.push((l, q.len(), Some(values)));
            }
        },
    )
    .unwrap();
    assert_eq!(seen.len(), 3);
    assert_eq!((seen[0].0, seen[0].1, &seen[0].2), (0, 3, &None));
    for (l, len, values) in &seen[1..] {
        let values = values.as_ref().unwrap();
        assert_eq!(*len, [21, 13][l - 1]);
        // After a ReLU nothing is below the zero point (-40) and something is above it.
        assert!(
            values.iter().all(|&q| (-40..=127).contains(&q)),
            "{values:?}"
        );
        assert!(values.iter().any(|&q| q > -40), "{values:?}");
    }
}

/// Quantizers calibrated as `phaserl export` does: each layer's input range over the test
/// inputs, widened to hold 0, over 255 steps.
fn calibrated(float: &[u8], layers: usize) -> IntegerMode {
    let mut ws = Workspace::<64>::new();
    let p = Policy::load(float, &ws).unwrap();
    let mut ranges = vec![(0.0f32, 0.0f32); layers];
    for obs in observations() {
        for phase in PHASES {
            p.decide_probed(
                &mut ws,
                &mut [],
                Observation::Values(&obs),
                phase,
                |l, v| {
                    if let LayerInput::Values(v) = v {
                        for &x in v {
                            ranges[l] = (ranges[l].0.min(x), ranges[l].1.max(x));
                        }
                    }
                },
            )
            .unwrap();
        }
    }
    let mut inputs = heapless::Vec::new();
    for (lo, hi) in ranges {
        let scale = (hi - lo) / 255.0;
        let zero_point = (-128.0 - lo / scale).round() as i8;
        inputs.push(Some(Quantizer { scale, zero_point })).unwrap();
    }
    IntegerMode {
        inputs,
        input_bits: 8,
    }
}

/// Integer outputs stay near the f32 policy's when the ranges are calibrated: the largest
/// error is a few quantization steps.
#[test]
fn integer_outputs_track_f32() {
    for variant in VARIANTS {
        let layers = networks(3 + variant.extra_inputs() as u32).remove(0);
        let h = header(variant, &layers);
        let values = payload(&h);
        let float = encode_to_vec(&h, &values).unwrap();
        let integer =
            encode_integer_to_vec(&h, &values, &calibrated(&float, layers.len())).unwrap();
        let mut ws = Workspace::<64>::new();
        let (pi, pf) = (
            Policy::load(&integer, &ws).unwrap(),
            Policy::load(&float, &ws).unwrap(),
        );
        let mut worst = 0.0f32;
        for obs in observations() {
            for phase in PHASES {
                let a = pi.act(&mut ws, &obs, phase).unwrap().outputs.to_vec();
                let b = pf.act(&mut ws, &obs, phase).unwrap().outputs.to_vec();
                for (a, b) in a.iter().zip(&b) {
                    worst = worst.max((a - b).abs());
                }
            }
        }
        assert!(worst < 0.1, "{}: largest error {worst}", variant.name());
        assert!(
            worst > 0.0,
            "{}: no quantization error at all",
            variant.name()
        );
    }
}

/// A GRU layer keeps f32 activations and the dense layer after it runs in integers.
#[test]
fn gru_layers_keep_f32_activations() {
    let layers = vec![
        LayerSpec::Gru(GruSpec {
            inputs: 3,
            hidden: 11,
        }),
        dense(11, 3, Activation::Linear),
    ];
    let h = header(Variant::Functioned { control_points: 4 }, &layers);
    let values = payload(&h);
    let mut wrong = mode(&layers);
    wrong.inputs[0] = Some(Quantizer {
        scale: 0.1,
        zero_point: 0,
    });
    assert!(matches!(
        encode_integer_to_vec(&h, &values, &wrong),
        Err(FormatError::Shape(_))
    ));
    let bytes = encode_integer_to_vec(&h, &values, &mode(&layers)).unwrap();
    let float = encode_to_vec(&h, &values).unwrap();
    let file = PolicyFile::parse(&bytes).unwrap();
    assert!(file.integer_dense(0).is_none() && file.integer_dense(1).is_some());
    let mut ws = Workspace::<64>::new();
    let (pi, pf) = (
        Policy::load(&bytes, &ws).unwrap(),
        Policy::load(&float, &ws).unwrap(),
    );
    let (mut si, mut sf) = (RecurrentState::<16>::new(), RecurrentState::<16>::new());
    for (obs, phase) in observations().iter().zip(PHASES.iter().cycle()) {
        let a = pi
            .step(&mut ws, &mut si, obs, *phase)
            .unwrap()
            .outputs
            .to_vec();
        let b = pf
            .step(&mut ws, &mut sf, obs, *phase)
            .unwrap()
            .outputs
            .to_vec();
        for (a, b) in a.iter().zip(&b) {
            assert!((a - b).abs() < 0.1, "{a} {b}");
        }
    }
}

/// A 16-bit input needs zero point 0 and at most 512 inputs; bits other than 8 and 16 are refused.
#[test]
fn wide_inputs_are_checked() {
    let layers = networks(3).remove(0);
    let h = header(Variant::NoPhase, &layers);
    let mut m = wide(&layers);
    m.inputs[0] = Some(Quantizer {
        scale: 0.01,
        zero_point: 3,
    });
    assert!(matches!(
        encode_integer_to_vec(&h, &payload(&h), &m),
        Err(FormatError::Value(_))
    ));
    let mut m = mode(&layers);
    m.input_bits = 12;
    assert!(matches!(
        encode_integer_to_vec(&h, &payload(&h), &m),
        Err(FormatError::Value(_))
    ));
    let big = [dense(600, 4, Activation::Linear)];
    let hb = header(Variant::NoPhase, &big);
    let mut hb = hb;
    hb.observation_dim = 600;
    assert!(matches!(
        encode_integer_to_vec(&hb, &payload(&hb), &wide(&big)),
        Err(FormatError::Shape(_))
    ));
}

/// Rewrites the CRC-32 after a deliberate change, so that the value checks are what refuses.
fn with_crc(mut bytes: Vec<u8>) -> Vec<u8> {
    let n = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

/// Out-of-range multipliers and shifts are refused by name, a flipped byte by the checksum,
/// and a later version by number.
#[test]
fn bad_integer_arrays_are_refused() {
    let layers = networks(3).remove(0);
    let h = header(Variant::NoPhase, &layers);
    let bytes = encode_integer_to_vec(&h, &payload(&h), &mode(&layers)).unwrap();
    let file = PolicyFile::parse(&bytes).unwrap();
    let payload_at = bytes.len() - 4 - file.payload().len();
    let [_, _, _, m, sh] = file.layout().stored_integer(0).unwrap();
    let mut small = bytes.clone();
    small[payload_at + m.start..payload_at + m.start + 4].copy_from_slice(&5i32.to_le_bytes());
    let e = PolicyFile::parse(&with_crc(small)).unwrap_err();
    assert!(e.to_string().contains("multiplier"), "{e}");
    let mut shift = bytes.clone();
    shift[payload_at + sh.start..payload_at + sh.start + 4].copy_from_slice(&3i32.to_le_bytes());
    let e = PolicyFile::parse(&with_crc(shift)).unwrap_err();
    assert!(e.to_string().contains("shift"), "{e}");
    for at in [20, payload_at + 7, bytes.len() - 9] {
        let mut flipped = bytes.clone();
        flipped[at] ^= 0x10;
        assert!(matches!(
            Policy::from_bytes(&flipped),
            Err(Error::File(FormatError::ChecksumMismatch { .. }))
        ));
    }
    let mut future = bytes.clone();
    future[4..6].copy_from_slice(&6u16.to_le_bytes());
    assert!(matches!(
        PolicyFile::parse(&with_crc(future)),
        Err(FormatError::UnsupportedVersion { found: 6, .. })
    ));
}

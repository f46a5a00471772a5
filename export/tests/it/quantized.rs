//! 16- and 8-bit weights (format version 4): round trips, what is stored exactly, and every
//! stored number a reader must refuse.

use phaserl_export::{
    Activation, DenseSpec, Error, GruSpec, Head, Header, LayerSpec, PolicyFile, Variant,
    WeightEncoding, encode_to_vec, encode_to_vec_with,
};

use crate::support::provenance;
use phaserl_export::layout::Layout;

/// An actor with normalisation, a GRU and two dense layers: every kind of array.
fn header(variant: Variant) -> Header<'static> {
    let layers = [
        LayerSpec::Gru(GruSpec {
            inputs: 3,
            hidden: 5,
        }),
        LayerSpec::Dense(DenseSpec {
            inputs: 5,
            outputs: 9,
            activation: Activation::Relu,
        }),
        LayerSpec::Dense(DenseSpec {
            inputs: 9,
            outputs: 2,
            activation: Activation::Tanh,
        }),
    ];
    Header {
        variant,
        head: Head::Actor,
        observation_dim: 3,
        observation_norm: true,
        layers: layers.into_iter().collect(),
        estimator: None,
        provenance: provenance(),
    }
}

fn payload(h: &Header<'_>) -> Vec<f32> {
    let layout = Layout::of(h).unwrap();
    let mut p: Vec<f32> = (0..layout.len)
        .map(|i| (i as f32 * 0.37).sin() * 3.0)
        .collect();
    for r in [&layout.observation_std, &layout.action_high] {
        p[r.clone().unwrap()]
            .iter_mut()
            .for_each(|v| *v = v.abs() + 0.1);
    }
    p[layout.action_low.clone().unwrap()]
        .iter_mut()
        .for_each(|v| *v = -v.abs() - 0.1);
    p
}

const PHASE: Variant = Variant::Functioned { control_points: 4 };

fn with_crc(mut bytes: Vec<u8>) -> Vec<u8> {
    let n = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

/// f32 files are the version 3 bytes they always were; f16 and i8 files are version 4, a half
/// and about a quarter of the size, with everything but the weights stored exactly and each
/// weight within its encoding's rounding.
#[test]
fn round_trip_each_encoding() {
    for variant in [Variant::NoPhase, PHASE] {
        let h = header(variant);
        let p = payload(&h);
        let f32_bytes = encode_to_vec(&h, &p).unwrap();
        assert_eq!(
            encode_to_vec_with(&h, &p, WeightEncoding::F32).unwrap(),
            f32_bytes
        );
        assert_eq!(PolicyFile::parse(&f32_bytes).unwrap().version(), 3);
        for encoding in [WeightEncoding::F32, WeightEncoding::F16, WeightEncoding::I8] {
            let bytes = encode_to_vec_with(&h, &p, encoding).unwrap();
            let f = PolicyFile::parse(&bytes).unwrap();
            assert_eq!(f.encoding(), encoding);
            assert_eq!(f.header(), &h);
            let expected_version = if encoding == WeightEncoding::F32 {
                3
            } else {
                4
            };
            assert_eq!(f.version(), expected_version);
            let layout = f.layout();
            let weights = f.payload().len();
            let layers = layout.layers.iter();
            let gates: Vec<_> = layers.flat_map(|l| l.gates()).collect();
            let n_weights: usize = gates.iter().map(|g| g.weights.len()).sum();
            let n_rows: usize = gates.iter().map(|g| g.bias.len()).sum();
            let expected = match encoding {
                WeightEncoding::F32 => 4 * layout.len,
                WeightEncoding::F16 => 4 * layout.len - 2 * n_weights,
                WeightEncoding::I8 => 4 * layout.len - 3 * n_weights + 4 * n_rows,
            };
            assert_eq!(weights, expected, "{encoding:?}");
            let values: Vec<f32> = f.values().collect();
            assert_eq!(values.len(), p.len());
            let mut is_weight = vec![false; p.len()];
            for g in &gates {
                is_weight[g.weights.clone()]
                    .iter_mut()
                    .for_each(|w| *w = true);
                // The gate's weights through its own view are the decoded values.
                let w: Vec<f32> = f.weights(g).iter().collect();
                assert_eq!(w, values[g.weights.clone()]);
            }
            for (i, (&v, &orig)) in values.iter().zip(&p).enumerate() {
                if !is_weight[i] || encoding == WeightEncoding::F32 {
                    assert_eq!(v.to_bits(), orig.to_bits(), "{encoding:?} value {i}");
                }
            }
            for g in &gates {
                let row = g.weights.len() / g.bias.len();
                for (r, chunk) in p[g.weights.clone()].chunks(row).enumerate() {
                    let max = chunk.iter().fold(0.0f32, |m, w| m.max(w.abs()));
                    for (j, &w) in chunk.iter().enumerate() {
                        let got = values[g.weights.start + r * row + j];
                        let err = (got - w).abs();
                        let bound = match encoding {
                            WeightEncoding::F32 => 0.0,
                            // Half an ulp of binary16 (11 significant bits).
                            WeightEncoding::F16 => w.abs() * 2f32.powi(-11) + 1e-7,
                            // Half a step of the row's scale, plus the scale's own rounding.
                            WeightEncoding::I8 => max / 127.0 * 0.5001,
                        };
                        assert!(err <= bound, "{encoding:?} {w} -> {got}");
                    }
                }
            }
        }
    }
}

/// A row of zeros has scale 0 and decodes to zeros; the largest magnitude of a row is exact
/// up to the scale's rounding, and its sign is kept.
#[test]
fn i8_rows_scale_by_their_largest_magnitude() {
    let h = header(Variant::NoPhase);
    let mut p = payload(&h);
    let layout = Layout::of(&h).unwrap();
    let dense = layout.layers[1].gates().next().unwrap().clone();
    let row = dense.weights.len() / dense.bias.len();
    p[dense.weights.start..dense.weights.start + row].fill(0.0);
    p[dense.weights.start + row] = -8.0;
    let bytes = encode_to_vec_with(&h, &p, WeightEncoding::I8).unwrap();
    let f = PolicyFile::parse(&bytes).unwrap();
    let w = f.weights(&dense);
    assert_eq!(w.scales().get(0), Some(0.0));
    assert!((0..row).all(|i| w.get(i) == Some(0.0)));
    assert_eq!(w.as_bytes()[row] as i8, -127);
    assert_eq!(w.get(row), Some(-127.0 * (8.0f32 / 127.0)));
}

/// Where in a version 4 file the first gate's weights start (bytes from the file's start).
fn first_weights_at(bytes: &[u8]) -> usize {
    let f = PolicyFile::parse(bytes).unwrap();
    let payload_at = bytes.len() - 4 - f.payload().len();
    // The normalisation (2 x 3) and bounds (2 x 2) come first, as f32.
    payload_at + 4 * (6 + 4)
}

#[test]
fn bad_stored_numbers_are_refused() {
    let h = header(PHASE);
    let p = payload(&h);
    // An f16 infinity or NaN among the weights.
    let f16 = encode_to_vec_with(&h, &p, WeightEncoding::F16).unwrap();
    for bits in [0x7c00u16, 0xfc00, 0x7e00] {
        let mut bad = f16.clone();
        let at = first_weights_at(&bad) + 2 * 3;
        bad[at..at + 2].copy_from_slice(&bits.to_le_bytes());
        let err = PolicyFile::parse(&with_crc(bad)).unwrap_err();
        assert!(matches!(err, Error::NonFinite { .. }), "{err:?}");
    }
    // A negative, NaN or infinite i8 row scale.
    let i8 = encode_to_vec_with(&h, &p, WeightEncoding::I8).unwrap();
    let layout = Layout::of(&h).unwrap();
    let z = layout.layers[0].gates().next().unwrap().clone();
    for scale in [-1.0f32, f32::NAN, f32::INFINITY] {
        let mut bad = i8.clone();
        let at = first_weights_at(&bad) + z.weights.len() + 4;
        bad[at..at + 4].copy_from_slice(&scale.to_le_bytes());
        let err = PolicyFile::parse(&with_crc(bad)).unwrap_err();
        assert!(matches!(err, Error::Value(_)), "{scale}: {err:?}");
    }
    // An unknown encoding index in the header, and one whose byte is missing.
    let header_len = u32::from_le_bytes(i8[8..12].try_into().unwrap()) as usize;
    let mut bad = i8.clone();
    bad[16 + header_len - 1] = 7;
    assert_eq!(
        PolicyFile::parse(&with_crc(bad)).unwrap_err(),
        Error::HeaderDecode
    );
    // A version 4 payload length in f32s (as version 3 counts it) does not add up.
    let mut bad = i8.clone();
    let n = PolicyFile::parse(&i8).unwrap().payload().len() as u32;
    bad[12..16].copy_from_slice(&(n / 4).to_le_bytes());
    assert!(PolicyFile::parse(&with_crc(bad)).is_err());
    // Every truncation of a quantized file is an error, never a panic.
    for cut in 0..i8.len() {
        assert!(PolicyFile::parse(&i8[..cut]).is_err(), "{cut}");
    }
}

/// A weight beyond binary16's range is refused when writing rather than stored as infinity.
#[test]
fn f16_overflow_is_refused_when_writing() {
    let h = header(Variant::NoPhase);
    let mut p = payload(&h);
    let layout = Layout::of(&h).unwrap();
    let z = layout.layers[0].gates().next().unwrap().clone();
    p[z.weights.start] = 70000.0;
    assert!(matches!(
        encode_to_vec_with(&h, &p, WeightEncoding::F16),
        Err(Error::Value(_))
    ));
    // i8 takes any finite weight: its row scale grows.
    encode_to_vec_with(&h, &p, WeightEncoding::I8).unwrap();
}

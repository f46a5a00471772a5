//! The policy file format: round trips and every kind of rejection.

use phaserl_export::{
    Activation, DenseSpec, Error, F32s, GruSpec, Head, Header, LayerSpec, PolicyFile, Variant,
    encode, encode_to_vec, encoded_len,
};

use crate::support::provenance;
use phaserl_export::layout::{LayerLayout, Layout};

fn header(variant: Variant, head: Head, norm: bool) -> Header<'static> {
    let extra = variant.extra_inputs() as u32;
    let mut layers = heapless::Vec::new();
    layers
        .push(LayerSpec::Dense(DenseSpec {
            inputs: 3 + extra,
            outputs: 4,
            activation: Activation::Relu,
        }))
        .unwrap();
    layers
        .push(LayerSpec::Dense(DenseSpec {
            inputs: 4,
            outputs: 2,
            activation: Activation::Tanh,
        }))
        .unwrap();
    Header {
        variant,
        head,
        observation_dim: 3,
        observation_norm: norm,
        layers,
        estimator: None,
        provenance: provenance(),
    }
}

fn payload(h: &Header<'_>) -> Vec<f32> {
    let layout = Layout::of(h).unwrap();
    let mut p: Vec<f32> = (0..layout.len).map(|i| (i as f32 * 0.37).sin()).collect();
    if let Some(std) = &layout.observation_std {
        p[std.clone()].iter_mut().for_each(|v| *v = v.abs() + 0.1);
    }
    if let (Some(low), Some(high)) = (&layout.action_low, &layout.action_high) {
        p[low.clone()].iter_mut().for_each(|v| *v = -1.0);
        p[high.clone()].iter_mut().for_each(|v| *v = 2.0);
    }
    p
}

fn valid() -> Vec<u8> {
    let h = header(Variant::Functioned { control_points: 5 }, Head::Actor, true);
    encode_to_vec(&h, &payload(&h)).unwrap()
}

fn with_crc(mut bytes: Vec<u8>) -> Vec<u8> {
    let n = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

#[test]
fn round_trip_every_variant_and_head() {
    for variant in [
        Variant::NoPhase,
        Variant::InputPhase,
        Variant::InputSinCos,
        Variant::Functioned { control_points: 4 },
        Variant::Functioned { control_points: 8 },
    ] {
        for head in [Head::QValues, Head::Actor] {
            for norm in [false, true] {
                let h = header(variant, head, norm);
                let p = payload(&h);
                let bytes = encode_to_vec(&h, &p).unwrap();
                assert_eq!(bytes.len(), encoded_len(&h, p.len()).unwrap());
                let f = PolicyFile::parse(&bytes).unwrap();
                assert_eq!(f.header(), &h);
                assert_eq!(F32s::new(f.payload()).iter().collect::<Vec<_>>(), p);
                let LayerLayout::Dense(l0) = &f.layout().layers[0] else {
                    panic!("dense")
                };
                let w = &l0.weights;
                assert_eq!(
                    w.len(),
                    variant.control_points() * 4 * (3 + variant.extra_inputs())
                );
            }
        }
    }
}

#[test]
fn payload_starts_aligned() {
    let bytes = valid();
    let header_len = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let payload_at = 16 + header_len + (4 - (16 + header_len) % 4) % 4;
    assert_eq!(payload_at % 4, 0);
    let first = f32::from_le_bytes(bytes[payload_at..payload_at + 4].try_into().unwrap());
    assert_eq!(
        first,
        F32s::new(PolicyFile::parse(&bytes).unwrap().payload())
            .get(0)
            .unwrap()
    );
}

#[test]
fn encode_into_a_small_buffer_is_an_error() {
    let h = header(Variant::NoPhase, Head::QValues, false);
    let p = payload(&h);
    let mut buf = [0u8; 32];
    assert!(matches!(
        encode(&h, &p, &mut buf),
        Err(Error::BufferTooSmall { .. })
    ));
}

#[test]
fn rejections() {
    let good = valid();
    let mut b = good.clone();
    b[0] = b'X';
    assert_eq!(PolicyFile::parse(&b).unwrap_err(), Error::BadMagic);
    let mut b = good.clone();
    b[4] = 9;
    assert_eq!(
        PolicyFile::parse(&b).unwrap_err(),
        Error::UnsupportedVersion {
            found: 9,
            oldest: 2,
            supported: 5
        }
    );
    assert_eq!(
        PolicyFile::parse(&b).unwrap_err().to_string(),
        "unsupported policy format version 9 (this reader reads versions 2 to 5)"
    );
    // Version 1 (before GRU layers) is refused too; version 2 files still load.
    let mut b = good.clone();
    b[4] = 1;
    assert!(matches!(
        PolicyFile::parse(&b).unwrap_err(),
        Error::UnsupportedVersion { found: 1, .. }
    ));
    for n in [0, 3, 15, 16, 40, good.len() - 1] {
        assert!(
            matches!(
                PolicyFile::parse(&good[..n]).unwrap_err(),
                Error::Truncated { .. }
            ),
            "{n}"
        );
    }
    let mut b = good.clone();
    b.push(0);
    assert!(matches!(
        PolicyFile::parse(&b).unwrap_err(),
        Error::Length(_)
    ));
    let mut b = good.clone();
    let last = b.len() - 10;
    b[last] ^= 1;
    assert!(matches!(
        PolicyFile::parse(&b).unwrap_err(),
        Error::ChecksumMismatch { .. }
    ));
    // A NaN weight with a valid checksum.
    let mut b = good.clone();
    let n = b.len();
    b[n - 8..n - 4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(matches!(
        PolicyFile::parse(&with_crc(b)).unwrap_err(),
        Error::NonFinite { .. }
    ));
    // Header bytes that do not decode, with a valid checksum.
    let mut b = good.clone();
    b[16..24].fill(0xff);
    assert!(matches!(
        PolicyFile::parse(&with_crc(b)).unwrap_err(),
        Error::HeaderDecode | Error::Shape(_) | Error::Length(_)
    ));
}

#[test]
fn inconsistent_headers_are_refused_when_writing() {
    let mut h = header(Variant::NoPhase, Head::QValues, false);
    h.layers[1] = LayerSpec::Dense(DenseSpec {
        inputs: 5,
        outputs: 2,
        activation: Activation::Tanh,
    });
    assert!(matches!(
        encode_to_vec(&h, &[0.0; 64]),
        Err(Error::Shape(_))
    ));
    let h = header(
        Variant::Functioned { control_points: 3 },
        Head::QValues,
        false,
    );
    assert_eq!(encode_to_vec(&h, &[]), Err(Error::ControlPoints(3)));
    let h = header(Variant::NoPhase, Head::QValues, false);
    let mut p = payload(&h);
    p.pop();
    assert!(matches!(encode_to_vec(&h, &p), Err(Error::Length(_))));
    let h = header(Variant::NoPhase, Head::Actor, false);
    let mut p = payload(&h);
    let low = Layout::of(&h).unwrap().action_low.unwrap();
    p[low.start] = 5.0;
    assert!(matches!(encode_to_vec(&h, &p), Err(Error::Value(_))));
}

#[test]
fn gru_layers_round_trip_with_their_gate_layout() {
    let mut layers = heapless::Vec::new();
    layers
        .push(LayerSpec::Gru(GruSpec {
            inputs: 4,
            hidden: 3,
        }))
        .unwrap();
    layers
        .push(LayerSpec::Dense(DenseSpec {
            inputs: 3,
            outputs: 2,
            activation: Activation::Linear,
        }))
        .unwrap();
    let h = Header {
        layers,
        observation_dim: 3,
        ..header(Variant::InputPhase, Head::QValues, false)
    };
    let layout = Layout::of(&h).unwrap();
    let LayerLayout::Gru { z, r, h: c } = &layout.layers[0] else {
        panic!("gru layout")
    };
    // Each gate: 3 x (3 + 4) weights then 3 biases, in the order z, r, h.
    assert_eq!((z.weights.clone(), z.bias.clone()), (0..21, 21..24));
    assert_eq!(
        (
            r.weights.clone(),
            r.bias.clone(),
            c.weights.clone(),
            c.bias.clone()
        ),
        (24..45, 45..48, 48..69, 69..72)
    );
    assert_eq!(h.state_len(), 3);
    assert_eq!(h.max_width(), 3 * 3 + 4);
    let bytes = encode_to_vec(&h, &payload(&h)).unwrap();
    assert_eq!(PolicyFile::parse(&bytes).unwrap().header(), &h);
    // A GRU whose input does not match the observation is refused.
    let mut bad = h.clone();
    bad.layers[0] = LayerSpec::Gru(GruSpec {
        inputs: 3,
        hidden: 3,
    });
    assert!(matches!(encode_to_vec(&bad, &[]), Err(Error::Shape(_))));
}

/// Thresholds whose difference overflows f32 (each finite) are refused by the one validation
/// every reader and writer uses: otherwise every height would band into phase 0.
#[test]
fn estimator_thresholds_need_a_finite_difference() {
    let mut h = header(Variant::NoPhase, Head::QValues, false);
    let p = payload(&h);
    for (low, high, ok) in [
        (-3e38f32, 3e38f32, false),
        (-1e38, 1e38, true),
        (1.0, 1.0, false),
    ] {
        h.estimator = Some(phaserl_export::EstimatorSpec {
            height_index: 0,
            velocity_index: 1,
            phases: 8,
            low,
            high,
        });
        assert_eq!(encode_to_vec(&h, &p).is_ok(), ok, "{low} .. {high}");
    }
}

/// A variant's name parses back to it, `k` is checked in one place (4 to 64, only for
/// `phase`), and anything else is refused with its own error.
#[test]
fn variants_parse_by_name_and_check_their_control_points() {
    for v in [Variant::NoPhase, Variant::InputPhase, Variant::InputSinCos] {
        assert_eq!(v.name().parse::<Variant>(), Ok(v));
        assert_eq!(v.with_control_points(None), Ok(v));
        assert_eq!(
            v.with_control_points(Some(8)),
            Err(Error::ControlPointsNotPhase)
        );
    }
    let phase: Variant = "phase".parse().unwrap();
    assert_eq!(phase, Variant::Functioned { control_points: 4 });
    for k in [4, 5, 64] {
        assert_eq!(
            phase.with_control_points(Some(k)),
            Ok(Variant::Functioned {
                control_points: k as u16
            })
        );
    }
    // 65,539 would wrap to 3 as a u16: it is refused as itself.
    for k in [0, 3, 65, 65_539] {
        assert_eq!(
            phase.with_control_points(Some(k)),
            Err(Error::ControlPoints(k))
        );
        assert_eq!(Variant::functioned(k), Err(Error::ControlPoints(k)));
    }
    for bad in ["", "Phase", "phase-table-nearest", "pf"] {
        assert_eq!(
            bad.parse::<Variant>(),
            Err(Error::UnknownVariant),
            "{bad:?}"
        );
    }
}

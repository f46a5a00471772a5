#![doc = include_str!("../README.md")]
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![cfg_attr(docsrs, feature(doc_cfg))]

mod error;
mod file;
mod header;
pub mod integer;
pub mod layout;
pub mod log;
mod view;

pub use error::{Error, Result};
pub use file::{
    PolicyFile, encode, encode_integer, encode_with, encoded_len, encoded_len_integer,
    encoded_len_with, output_scale,
};
#[cfg(feature = "std")]
#[cfg_attr(docsrs, doc(cfg(feature = "std")))]
pub use file::{encode_integer_to_vec, encode_to_vec, encode_to_vec_with};
pub use header::{
    Activation, DenseSpec, EstimatorSpec, GruSpec, Head, Header, Interpolation, LayerSpec,
    MAX_TABLE_SAMPLES, Provenance, Variant, WeightEncoding,
};
pub use integer::{IntegerMode, Quantizer};
pub use view::{F32s, Weights, f16_to_f32};

/// The four bytes every policy file starts with.
pub const MAGIC: [u8; 4] = *b"PHRL";
/// The newest format version this crate writes: version 5 runs dense layers in integers
/// ([`IntegerMode`]). Files with f32 weights are still written as version 3 and files with 16-
/// or 8-bit weights and f32 activations as version 4, so older readers keep reading them.
pub const FORMAT_VERSION: u16 = 5;
/// The oldest version it reads: version 3 only added the phase-table variant, so a version 2
/// file decodes unchanged.
pub const OLDEST_READABLE_VERSION: u16 = 2;
/// Bytes before the header: magic, version, flags, header length, payload length.
pub const PREAMBLE_LEN: usize = 16;
/// Bytes of the trailing CRC-32.
pub const CHECKSUM_LEN: usize = 4;
/// Most layers a file may describe (the header is decoded without an allocator).
pub const MAX_LAYERS: usize = 16;
/// Most control points a phase-functioned network may have.
pub const MAX_CONTROL_POINTS: u16 = 64;
/// Fewest control points a phase-functioned network may have: the spline blends four.
pub const MIN_CONTROL_POINTS: u16 = 4;
/// Most bytes a header may take (the strings in the provenance are the only unbounded part).
pub const MAX_HEADER_LEN: u32 = 4096;

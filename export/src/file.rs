//! Reading and writing whole policy files. The byte layout is documented in `FORMAT.md`.

use crate::integer::{IntegerDense, MIN_MULTIPLIER, i32_at, quantize_multiplier, round_away};
use crate::layout::Array;
use crate::layout::{GateLayout, LayerLayout, Layout};
use crate::{
    CHECKSUM_LEN, Error, F32s, FORMAT_VERSION, Header, IntegerMode, LayerSpec, MAGIC,
    MAX_HEADER_LEN, OLDEST_READABLE_VERSION, PREAMBLE_LEN, Result, WeightEncoding, Weights,
};

/// CRC-32 (IEEE, as zlib's), one byte per table lookup.
const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The version that stores weights as f32, the one written for f32 files so that every reader
/// since it takes them.
const F32_VERSION: u16 = 3;

/// The version that stores 16- and 8-bit weights, written for quantized files that keep f32
/// activations.
const QUANTIZED_VERSION: u16 = 4;

/// A parsed, checked policy file that borrows its bytes.
///
/// Parsing verifies the magic, the version, every length, the CRC-32, the header's shapes and
/// every number (finite; positive standard deviations; ordered action bounds), so code that holds
/// a `PolicyFile` can index its arrays without further checks.
#[derive(Debug, Clone)]
pub struct PolicyFile<'a> {
    version: u16,
    header: Header<'a>,
    encoding: WeightEncoding,
    integer: Option<IntegerMode>,
    layout: Layout,
    payload: &'a [u8],
    checksum: u32,
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Zero bytes between the header and the payload, so that the payload starts 4-aligned.
fn padding(header_len: usize) -> usize {
    (4 - (PREAMBLE_LEN + header_len) % 4) % 4
}

/// Every stored number is usable: f32 and f16 values finite, `i8` scales finite and not
/// negative, standard deviations positive, action bounds ordered. `payload` is exactly
/// `layout.stored_len(encoding)` bytes.
fn check_values(layout: &Layout, encoding: WeightEncoding, payload: &[u8]) -> Result<()> {
    let mut at = 0;
    for (values, array) in layout.arrays() {
        let n = array.stored_len(values.len(), encoding);
        let bytes = payload
            .get(at..at + n)
            .ok_or(Error::Length("payload too short"))?;
        at += n;
        let non_finite = |k: usize| Error::NonFinite {
            index: values.start + k,
        };
        let f32s = |bytes: &[u8]| F32s::new(bytes).iter().position(|v| !v.is_finite());
        match (array, encoding) {
            (Array::Plain, _) | (Array::Weights { .. }, WeightEncoding::F32) => {
                if let Some(k) = f32s(bytes) {
                    return Err(non_finite(k));
                }
            }
            (Array::Weights { .. }, WeightEncoding::F16) => {
                let bad = bytes
                    .chunks_exact(2)
                    .position(|b| u16::from_le_bytes([b[0], b[1]]) & 0x7c00 == 0x7c00);
                if let Some(k) = bad {
                    return Err(non_finite(k));
                }
            }
            (Array::Weights { .. }, WeightEncoding::I8) | (Array::IntegerWeights { .. }, _) => {
                let scales = F32s::new(&bytes[values.len()..]);
                if scales.iter().any(|s| !(s.is_finite() && s >= 0.0)) {
                    return Err(Error::Value(
                        "i8 row scales must be finite and not negative",
                    ));
                }
            }
            (Array::IntegerBias { requantized, .. }, _) => {
                let rest = &bytes[4 * values.len()..];
                let (multipliers, shifts) = rest.split_at(4 * requantized);
                for k in 0..requantized {
                    let m = i32_at(multipliers, k);
                    if !(m == 0 || m >= MIN_MULTIPLIER) {
                        return Err(Error::Value(
                            "a requantization multiplier must be 0 or at least 2^30",
                        ));
                    }
                    if !(-31..=0).contains(&i32_at(shifts, k)) {
                        return Err(Error::Value("a requantization shift must be in -31..=0"));
                    }
                }
            }
        }
    }
    let array = |r: &core::ops::Range<usize>| {
        let b = layout.stored(encoding, r).and_then(|b| payload.get(b));
        F32s::new(b.unwrap_or(&[]))
    };
    if let Some(std) = &layout.observation_std
        && array(std).iter().any(|s| s <= 0.0)
    {
        return Err(Error::Value(
            "observation standard deviation must be positive",
        ));
    }
    if let (Some(low), Some(high)) = (&layout.action_low, &layout.action_high)
        && array(low)
            .iter()
            .zip(array(high).iter())
            .any(|(l, h)| l > h)
    {
        return Err(Error::Value("action bounds must satisfy low <= high"));
    }
    Ok(())
}

impl<'a> PolicyFile<'a> {
    /// Parses and checks `bytes`. Never panics, whatever the input.
    pub fn parse(bytes: &'a [u8]) -> Result<Self> {
        let truncated = |needed: usize| Error::Truncated {
            needed,
            got: bytes.len(),
        };
        if bytes.len() < PREAMBLE_LEN {
            return Err(truncated(PREAMBLE_LEN));
        }
        if bytes.starts_with(&crate::log::LOG_MAGIC) {
            return Err(Error::EpisodeLog);
        }
        if bytes[..4] != MAGIC {
            return Err(Error::BadMagic);
        }
        let version = u16_at(bytes, 4);
        if !(OLDEST_READABLE_VERSION..=FORMAT_VERSION).contains(&version) {
            return Err(Error::UnsupportedVersion {
                found: version,
                oldest: OLDEST_READABLE_VERSION,
                supported: FORMAT_VERSION,
            });
        }
        if u16_at(bytes, 6) != 0 {
            return Err(Error::Value("reserved flags are set"));
        }
        let header_len = u32_at(bytes, 8);
        if header_len > MAX_HEADER_LEN {
            return Err(Error::Length("header longer than 4096 bytes"));
        }
        let header_len = header_len as usize;
        // Versions 2 and 3 count the payload in f32s; version 4 in bytes.
        let payload_words = u32_at(bytes, 12) as usize;
        let payload_len = if version >= 4 {
            Some(payload_words)
        } else {
            payload_words.checked_mul(4)
        };
        let payload_at = PREAMBLE_LEN + header_len + padding(header_len);
        let total = payload_len
            .and_then(|p| p.checked_add(payload_at + CHECKSUM_LEN))
            .ok_or(Error::Length("payload length overflows"))?;
        if bytes.len() < total {
            return Err(truncated(total));
        }
        if bytes.len() > total {
            return Err(Error::Length("bytes after the checksum"));
        }
        let body = &bytes[..total - CHECKSUM_LEN];
        let stored = u32_at(bytes, total - CHECKSUM_LEN);
        let computed = CRC32.checksum(body);
        if stored != computed {
            return Err(Error::ChecksumMismatch { stored, computed });
        }
        let header_bytes = &bytes[PREAMBLE_LEN..PREAMBLE_LEN + header_len];
        let (header, rest): (Header<'a>, _) =
            postcard::take_from_bytes(header_bytes).map_err(|_| Error::HeaderDecode)?;
        let (encoding, rest) = if version >= 4 {
            postcard::take_from_bytes(rest).map_err(|_| Error::HeaderDecode)?
        } else {
            (WeightEncoding::F32, rest)
        };
        let (integer, rest) = if version >= 5 {
            let (mode, rest): (IntegerMode, _) =
                postcard::take_from_bytes(rest).map_err(|_| Error::HeaderDecode)?;
            (Some(mode), rest)
        } else {
            (None, rest)
        };
        if !rest.is_empty() {
            return Err(Error::Length(
                "header length field exceeds the encoded header",
            ));
        }
        if body[PREAMBLE_LEN + header_len..payload_at]
            .iter()
            .any(|&b| b != 0)
        {
            return Err(Error::Value("padding bytes are not zero"));
        }
        header.validate()?;
        if let Some(mode) = &integer {
            check_integer(&header, encoding, mode)?;
        }
        let layout = Layout::with_integer(&header, integer.as_ref())?;
        let implied = if version >= 4 {
            layout.stored_len(encoding)
        } else {
            layout.len
        };
        if implied != payload_words {
            return Err(Error::Length(
                "payload length differs from what the header implies",
            ));
        }
        let payload = &body[payload_at..];
        check_values(&layout, encoding, payload)?;
        Ok(PolicyFile {
            version,
            header,
            encoding,
            integer,
            layout,
            payload,
            checksum: computed,
        })
    }

    /// The format version the file was written in.
    pub fn version(&self) -> u16 {
        self.version
    }

    /// The header.
    pub fn header(&self) -> &Header<'a> {
        &self.header
    }

    /// How the layers' weights are stored.
    pub fn encoding(&self) -> WeightEncoding {
        self.encoding
    }

    /// How the layers run in integers (version 5), or `None` for f32 activations.
    pub fn integer(&self) -> Option<&IntegerMode> {
        self.integer.as_ref()
    }

    /// Integer layer `layer`'s arrays, or `None` for a layer that keeps f32 activations.
    pub fn integer_dense(&self, layer: usize) -> Option<IntegerDense<'a>> {
        let mode = self.integer.as_ref()?;
        let input = mode.input(layer)?;
        let [w, s, b, m, sh] = self.layout.stored_integer(layer)?;
        let get = |r: core::ops::Range<usize>| self.payload.get(r).unwrap_or(&[]);
        Some(IntegerDense {
            weights: get(w),
            scales: F32s::new(get(s)),
            bias: get(b),
            multipliers: get(m),
            shifts: get(sh),
            input,
            input_bits: mode.input_bits,
            output: mode.output(layer),
        })
    }

    /// Where each array sits in the payload, in values.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The whole payload's bytes.
    pub fn payload(&self) -> &'a [u8] {
        self.payload
    }

    /// The file's CRC-32, which also serves as its identity in replay logs.
    pub fn checksum(&self) -> u32 {
        self.checksum
    }

    /// The f32 array at `range` (normalisation, bounds or biases: a range taken from
    /// [`layout`](Self::layout)); for f32 weights, a weight array too.
    pub fn array(&self, range: &core::ops::Range<usize>) -> F32s<'a> {
        // Ranges come from the layout, which parsing checked against the payload's length.
        let bytes = self.layout.stored(self.encoding, range);
        F32s::new(bytes.and_then(|b| self.payload.get(b)).unwrap_or(&[]))
    }

    /// Every value of the payload in [`Layout`] order, weights decoded to f32: what
    /// [`encode_with`] takes to write the same policy again (in any encoding).
    pub fn values(&self) -> impl Iterator<Item = f32> + '_ {
        let mut at = 0;
        self.layout.arrays().flat_map(move |(values, array)| {
            let n = array.stored_len(values.len(), self.encoding);
            let bytes = self.payload.get(at..at + n).unwrap_or(&[]);
            at += n;
            let len = values.len();
            (0..len).map(move |i| self.stored_value(array, len, bytes, i).unwrap_or(f32::NAN))
        })
    }

    /// Value `i` of an array of `len` values stored as `bytes`, as f32: integer weights and
    /// biases dequantized (`q * scale`, `b * input scale * scale`).
    fn stored_value(&self, array: Array, len: usize, bytes: &'a [u8], i: usize) -> Option<f32> {
        match array {
            Array::Plain => F32s::new(bytes).get(i),
            Array::Weights { rows } => {
                let stored = len * self.encoding.bytes();
                let (w, scales) = bytes.split_at(stored.min(bytes.len()));
                let row_len = len.checked_div(rows).unwrap_or(0);
                Weights::new(self.encoding, w, F32s::new(scales), row_len).get(i)
            }
            Array::IntegerWeights { outputs, .. } => {
                let (q, scales) = bytes.split_at(len.min(bytes.len()));
                let row_len = len.checked_div(outputs.checked_mul(self.layout.sets())?)?;
                let row = i.checked_div(row_len)?.checked_rem(outputs)?;
                Some(f32::from(*q.get(i)? as i8) * F32s::new(scales).get(row)?)
            }
            Array::IntegerBias { layer, .. } => {
                let d = self.integer_dense(layer)?;
                let unit = d.input.scale * d.scales.get(i.checked_rem(d.scales.len())?)?;
                Some(i32_at(d.bias, i) as f32 * unit)
            }
        }
    }

    /// A gate's weights in the file's encoding.
    pub fn weights(&self, gate: &GateLayout) -> Weights<'a> {
        let at = self.layout.stored_weights(self.encoding, gate);
        let get = |r: core::ops::Range<usize>| self.payload.get(r).unwrap_or(&[]);
        let row_len = gate.weights.len().checked_div(gate.bias.len()).unwrap_or(0);
        Weights::new(
            self.encoding,
            get(at.weights),
            F32s::new(get(at.scales)),
            row_len,
        )
    }
}

/// Bytes postcard writes for `value`.
fn postcard_len<T: serde::Serialize>(value: &T) -> Result<usize> {
    postcard::serialize_with_flavor(value, postcard::ser_flavors::Size::default())
        .map_err(|_| Error::Encode("header"))
}

/// Header bytes: the header, then for version 4 the weight encoding, then for version 5 the
/// integer mode.
fn header_len(
    header: &Header<'_>,
    encoding: WeightEncoding,
    integer: Option<&IntegerMode>,
) -> Result<usize> {
    let h = postcard_len(header)?;
    Ok(match integer {
        Some(mode) => h + postcard_len(&encoding)? + postcard_len(mode)?,
        None if encoding == WeightEncoding::F32 => h,
        None => h + postcard_len(&encoding)?,
    })
}

/// An integer mode's agreement with the header and the encoding (integer layers need `i8`
/// weights).
fn check_integer(header: &Header<'_>, encoding: WeightEncoding, mode: &IntegerMode) -> Result<()> {
    if encoding != WeightEncoding::I8 {
        return Err(Error::Value("integer layers need i8 weights"));
    }
    mode.validate(header)
}

/// Bytes that [`encode`] writes for `header` and a payload of `payload_floats` values.
pub fn encoded_len(header: &Header<'_>, payload_floats: usize) -> Result<usize> {
    let h = header_len(header, WeightEncoding::F32, None)?;
    Ok(PREAMBLE_LEN + h + padding(h) + payload_floats * 4 + CHECKSUM_LEN)
}

/// Bytes that [`encode_with`] writes for `header` in `encoding`.
pub fn encoded_len_with(header: &Header<'_>, encoding: WeightEncoding) -> Result<usize> {
    stored_len(header, encoding, None)
}

/// Bytes that [`encode_integer`] writes for `header` and `mode`.
pub fn encoded_len_integer(header: &Header<'_>, mode: &IntegerMode) -> Result<usize> {
    stored_len(header, WeightEncoding::I8, Some(mode))
}

fn stored_len(
    header: &Header<'_>,
    encoding: WeightEncoding,
    integer: Option<&IntegerMode>,
) -> Result<usize> {
    header.validate()?;
    if let Some(mode) = integer {
        check_integer(header, encoding, mode)?;
    }
    let layout = Layout::with_integer(header, integer)?;
    let h = header_len(header, encoding, integer)?;
    PREAMBLE_LEN
        .checked_add(h + padding(h))
        .and_then(|n| n.checked_add(layout.stored_len(encoding)))
        .and_then(|n| n.checked_add(CHECKSUM_LEN))
        .ok_or(Error::Length("payload too large"))
}

/// Writes a policy file with f32 weights into `out` and returns the number of bytes written:
/// [`encode_with`] and [`WeightEncoding::F32`].
pub fn encode(header: &Header<'_>, payload: &[f32], out: &mut [u8]) -> Result<usize> {
    encode_with(header, payload, WeightEncoding::F32, out)
}

/// `f32 -> f16`, correctly rounded; `None` where the weight is too large for binary16.
fn to_f16(w: f32) -> Option<u16> {
    let h = half::f16::from_f32(w);
    h.is_finite().then(|| h.to_bits())
}

/// `round(w / scale)` to the nearest integer, halves away from zero, in `-127..=127`.
fn to_i8(w: f32, scale: f32) -> u8 {
    if scale == 0.0 {
        return 0;
    }
    let v = w / scale;
    let r = if v >= 0.0 { v + 0.5 } else { v - 0.5 };
    // `as` truncates toward zero and saturates.
    (r as i32).clamp(-127, 127) as i8 as u8
}

/// The symmetric `i8` scale of a row: its largest magnitude maps to 127.
fn row_scale(row: &[f32]) -> f32 {
    row.iter().fold(0.0f32, |m, w| m.max(w.abs())) / 127.0
}

/// Writes `values` of one array into `out` as stored in `encoding`.
fn write_array(
    array: Array,
    encoding: WeightEncoding,
    values: &[f32],
    out: &mut [u8],
) -> Result<()> {
    match (array, encoding) {
        (Array::Plain, _) | (Array::Weights { .. }, WeightEncoding::F32) => {
            for (dst, v) in out.chunks_exact_mut(4).zip(values) {
                dst.copy_from_slice(&v.to_le_bytes());
            }
        }
        (Array::Weights { .. }, WeightEncoding::F16) => {
            for (dst, &v) in out.chunks_exact_mut(2).zip(values) {
                let h = to_f16(v).ok_or(Error::Value(
                    "a weight is too large for f16 (largest magnitude 65504)",
                ))?;
                dst.copy_from_slice(&h.to_le_bytes());
            }
        }
        (Array::Weights { rows }, WeightEncoding::I8) => {
            let (q, scales) = out.split_at_mut(values.len());
            let row_len = values.len().checked_div(rows).unwrap_or(0);
            for ((row, qs), s) in values
                .chunks_exact(row_len.max(1))
                .zip(q.chunks_exact_mut(row_len.max(1)))
                .zip(scales.chunks_exact_mut(4))
            {
                let scale = row_scale(row);
                for (d, &w) in qs.iter_mut().zip(row) {
                    *d = to_i8(w, scale);
                }
                s.copy_from_slice(&scale.to_le_bytes());
            }
        }
        // Written by `encode_stored`, which knows the layer they belong to.
        (Array::IntegerWeights { .. } | Array::IntegerBias { .. }, _) => {
            return Err(Error::Encode("integer arrays outside an integer file"));
        }
    }
    Ok(())
}

/// Writes a policy file into `out` and returns the number of bytes written.
///
/// `payload` holds every array as f32 in the order [`Layout::of`] gives for `header`; the
/// weights are stored in `encoding` (rounded to nearest for `f16`; for `i8`, each row scaled by
/// its largest magnitude over 127 and rounded to nearest). f32 files are written as version 3,
/// quantized ones as version 4. The same checks as [`PolicyFile::parse`] apply, so whatever
/// this writes, the reader accepts.
pub fn encode_with(
    header: &Header<'_>,
    payload: &[f32],
    encoding: WeightEncoding,
    out: &mut [u8],
) -> Result<usize> {
    encode_stored(header, payload, encoding, None, out)
}

/// Writes a policy file whose dense layers run in integers as `mode` says (format version 5)
/// and returns the number of bytes written. `payload` is the f32 policy, as for
/// [`encode_with`]; each integer layer's weights are quantized with one scale per output
/// shared by every weight set (`max |w| / 127` over the output's rows in all sets; rows of zeros
/// take the layer's largest), its biases to i32 in units of `input scale * weight scale` and, where it requantizes,
/// `input scale * weight scale / output scale` to a multiplier and shift
/// ([`quantize_multiplier`](crate::integer::quantize_multiplier)); a ratio of 1 or more is
/// refused. Other layers get the `i8` weights of version 4.
pub fn encode_integer(
    header: &Header<'_>,
    payload: &[f32],
    mode: &IntegerMode,
    out: &mut [u8],
) -> Result<usize> {
    encode_stored(header, payload, WeightEncoding::I8, Some(mode), out)
}

fn encode_stored(
    header: &Header<'_>,
    payload: &[f32],
    encoding: WeightEncoding,
    integer: Option<&IntegerMode>,
    out: &mut [u8],
) -> Result<usize> {
    let needed = stored_len(header, encoding, integer)?;
    let layout = Layout::with_integer(header, integer)?;
    if layout.len != payload.len() {
        return Err(Error::Length(
            "payload length differs from what the header implies",
        ));
    }
    if let Some(index) = payload.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite { index });
    }
    if out.len() < needed {
        return Err(Error::BufferTooSmall {
            needed,
            got: out.len(),
        });
    }
    let h = header_len(header, encoding, integer)?;
    if h > MAX_HEADER_LEN as usize {
        return Err(Error::Length("header longer than 4096 bytes"));
    }
    let (version, words) = match (integer, encoding) {
        (Some(_), _) => (FORMAT_VERSION, layout.stored_len(encoding)),
        (None, WeightEncoding::F32) => (F32_VERSION, payload.len()),
        (None, _) => (QUANTIZED_VERSION, layout.stored_len(encoding)),
    };
    let words = u32::try_from(words).map_err(|_| Error::Length("payload longer than u32::MAX"))?;
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&version.to_le_bytes());
    out[6..8].copy_from_slice(&0u16.to_le_bytes());
    out[8..12].copy_from_slice(&(h as u32).to_le_bytes());
    out[12..16].copy_from_slice(&words.to_le_bytes());
    let header_out = &mut out[PREAMBLE_LEN..PREAMBLE_LEN + h];
    let mut used = postcard::to_slice(header, header_out)
        .map_err(|_| Error::Encode("header"))?
        .len();
    if encoding != WeightEncoding::F32 || integer.is_some() {
        used += postcard::to_slice(&encoding, &mut header_out[used..])
            .map_err(|_| Error::Encode("weight encoding"))?
            .len();
    }
    if let Some(mode) = integer {
        postcard::to_slice(mode, &mut header_out[used..])
            .map_err(|_| Error::Encode("integer mode"))?;
    }
    let payload_at = PREAMBLE_LEN + h + padding(h);
    out[PREAMBLE_LEN + h..payload_at].fill(0);
    let crc_at = needed - CHECKSUM_LEN;
    let mut at = payload_at;
    for (values, array) in layout.arrays() {
        let n = array.stored_len(values.len(), encoding);
        let dst = &mut out[at..at + n];
        match (array, integer) {
            (Array::IntegerWeights { outputs, .. }, _) => {
                write_integer_weights(&payload[values], layout.sets(), outputs, dst);
            }
            (Array::IntegerBias { layer, .. }, Some(mode)) => {
                let weights = match layout.layers.get(layer) {
                    Some(LayerLayout::Dense(g)) => &payload[g.weights.clone()],
                    _ => return Err(Error::Shape("an integer layer is not dense")),
                };
                let outputs = header.layers.get(layer).map_or(0, LayerSpec::outputs);
                write_integer_bias(&payload[values], weights, layer, outputs, mode, dst)?;
            }
            _ => write_array(array, encoding, &payload[values], dst)?,
        }
        at += n;
    }
    check_values(&layout, encoding, &out[payload_at..crc_at])?;
    let crc = CRC32.checksum(&out[..crc_at]);
    out[crc_at..needed].copy_from_slice(&crc.to_le_bytes());
    Ok(needed)
}

/// The shared scale of output `o` of an integer layer over every weight set: `max |w| / 127`
/// over the rows of `o` in all `sets` sets (`weights` holds every set's rows, one set after
/// another, `outputs` rows a set). Rows of zeros take the layer's largest scale (1 for a layer
/// of zeros), so that their biases stay representable. What [`encode_integer`] stores; public
/// so that an exporter that picks the int8 values itself picks them on the same steps.
pub fn output_scale(weights: &[f32], sets: usize, outputs: usize, o: usize) -> f32 {
    let row_len = weights.len() / (sets * outputs).max(1);
    let largest = (0..sets)
        .filter_map(|s| weights.get((s * outputs + o) * row_len..(s * outputs + o + 1) * row_len))
        .map(row_scale)
        .fold(0.0f32, f32::max);
    if largest > 0.0 {
        return largest;
    }
    let layer = row_scale(weights);
    if layer > 0.0 { layer } else { 1.0 }
}

/// An integer layer's weights: `q = round(w / scale)` with the output's shared scale, then
/// the scales.
fn write_integer_weights(values: &[f32], sets: usize, outputs: usize, out: &mut [u8]) {
    let (q, scales) = out.split_at_mut(values.len());
    let row_len = values.len() / (sets * outputs).max(1);
    for (o, dst) in scales.chunks_exact_mut(4).enumerate() {
        let scale = output_scale(values, sets, outputs, o);
        dst.copy_from_slice(&scale.to_le_bytes());
        for s in 0..sets {
            let r = (s * outputs + o) * row_len..(s * outputs + o + 1) * row_len;
            for (d, &w) in q[r.clone()].iter_mut().zip(&values[r]) {
                *d = to_i8(w, scale);
            }
        }
    }
}

/// An integer layer's biases, `round(b / (input scale * weight scale))` (f64, halves away from
/// zero, saturated to i32), then its multipliers and shifts if it requantizes.
fn write_integer_bias(
    bias: &[f32],
    weights: &[f32],
    layer: usize,
    outputs: usize,
    mode: &IntegerMode,
    out: &mut [u8],
) -> Result<()> {
    let input = mode
        .input(layer)
        .ok_or(Error::Shape("not an integer layer"))?;
    let sets = bias.len().checked_div(outputs).unwrap_or(0);
    let scale = |o: usize| output_scale(weights, sets, outputs, o);
    let (b, rest) = out.split_at_mut(4 * bias.len());
    for (i, (dst, &v)) in b.chunks_exact_mut(4).zip(bias).enumerate() {
        let unit = f64::from(input.scale) * f64::from(scale(i % outputs));
        let q = round_away(f64::from(v) / unit);
        // `as` saturates to the i32 range.
        dst.copy_from_slice(&(q as i32).to_le_bytes());
    }
    if let Some(output) = mode.output(layer) {
        let (m, sh) = rest.split_at_mut(4 * outputs);
        for (o, (dm, ds)) in m
            .chunks_exact_mut(4)
            .zip(sh.chunks_exact_mut(4))
            .enumerate()
        {
            let ratio = f64::from(input.scale) * f64::from(scale(o)) / f64::from(output.scale);
            let (multiplier, shift) = quantize_multiplier(ratio).ok_or(Error::Value(
                "an output scale is at or below input scale times weight scale",
            ))?;
            dm.copy_from_slice(&multiplier.to_le_bytes());
            ds.copy_from_slice(&shift.to_le_bytes());
        }
    }
    Ok(())
}

/// [`encode`] into a new vector.
#[cfg(feature = "std")]
#[cfg_attr(docsrs, doc(cfg(feature = "std")))]
pub fn encode_to_vec(header: &Header<'_>, payload: &[f32]) -> Result<std::vec::Vec<u8>> {
    encode_to_vec_with(header, payload, WeightEncoding::F32)
}

/// [`encode_integer`] into a new vector.
#[cfg(feature = "std")]
#[cfg_attr(docsrs, doc(cfg(feature = "std")))]
pub fn encode_integer_to_vec(
    header: &Header<'_>,
    payload: &[f32],
    mode: &IntegerMode,
) -> Result<std::vec::Vec<u8>> {
    let mut out = std::vec![0u8; encoded_len_integer(header, mode)?];
    let n = encode_integer(header, payload, mode, &mut out)?;
    out.truncate(n);
    Ok(out)
}

/// [`encode_with`] into a new vector.
#[cfg(feature = "std")]
#[cfg_attr(docsrs, doc(cfg(feature = "std")))]
pub fn encode_to_vec_with(
    header: &Header<'_>,
    payload: &[f32],
    encoding: WeightEncoding,
) -> Result<std::vec::Vec<u8>> {
    let mut out = std::vec![0u8; encoded_len_with(header, encoding)?];
    let n = encode_with(header, payload, encoding, &mut out)?;
    out.truncate(n);
    Ok(out)
}

//! Reading and writing whole policy files. The byte layout is documented in `FORMAT.md`.

use crate::{
    CHECKSUM_LEN, Error, F32s, FORMAT_VERSION, Header, Layout, MAGIC, MAX_HEADER_LEN,
    OLDEST_READABLE_VERSION, PREAMBLE_LEN, Result,
};

/// A parsed, checked policy file that borrows its bytes.
///
/// Parsing verifies the magic, the version, every length, the CRC-32, the header's shapes and
/// every number (finite; positive standard deviations; ordered action bounds), so code that holds
/// a `PolicyFile` can index its arrays without further checks.
#[derive(Debug, Clone)]
pub struct PolicyFile<'a> {
    version: u16,
    header: Header<'a>,
    layout: Layout,
    payload: F32s<'a>,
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

fn check_values(header: &Header<'_>, layout: &Layout, get: impl Fn(usize) -> f32) -> Result<()> {
    for index in 0..layout.len {
        if !get(index).is_finite() {
            return Err(Error::NonFinite { index });
        }
    }
    if let Some(std) = &layout.observation_std
        && std.clone().any(|i| get(i) <= 0.0)
    {
        return Err(Error::Value(
            "observation standard deviation must be positive",
        ));
    }
    if let (Some(low), Some(high)) = (&layout.action_low, &layout.action_high)
        && low.clone().zip(high.clone()).any(|(l, h)| get(l) > get(h))
    {
        return Err(Error::Value("action bounds must satisfy low <= high"));
    }
    debug_assert!(header.validate().is_ok());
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
        if bytes[..4] != MAGIC {
            return Err(Error::BadMagic);
        }
        let version = u16_at(bytes, 4);
        if !(OLDEST_READABLE_VERSION..=FORMAT_VERSION).contains(&version) {
            return Err(Error::UnsupportedVersion {
                found: version,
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
        let payload_floats = u32_at(bytes, 12) as usize;
        let payload_at = PREAMBLE_LEN + header_len + padding(header_len);
        let total = payload_floats
            .checked_mul(4)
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
        let computed = crc32fast::hash(body);
        if stored != computed {
            return Err(Error::ChecksumMismatch { stored, computed });
        }
        let header_bytes = &bytes[PREAMBLE_LEN..PREAMBLE_LEN + header_len];
        let (header, rest): (Header<'a>, _) =
            postcard::take_from_bytes(header_bytes).map_err(|_| Error::HeaderDecode)?;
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
        let layout = Layout::of(&header)?;
        if layout.len != payload_floats {
            return Err(Error::Length(
                "payload length differs from what the header implies",
            ));
        }
        let payload = F32s::new(&body[payload_at..]);
        check_values(&header, &layout, |i| payload.get(i).unwrap_or(f32::NAN))?;
        Ok(PolicyFile {
            version,
            header,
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

    /// Where each array sits in the payload.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The whole payload.
    pub fn payload(&self) -> F32s<'a> {
        self.payload
    }

    /// The file's CRC-32, which also serves as its identity in replay logs.
    pub fn checksum(&self) -> u32 {
        self.checksum
    }

    /// The payload array at `range` (a range taken from [`layout`](Self::layout)).
    pub fn array(&self, range: &core::ops::Range<usize>) -> F32s<'a> {
        // Ranges come from the layout, which parsing checked against the payload's length.
        self.payload.slice(range.clone()).unwrap_or(F32s::new(&[]))
    }
}

fn header_len(header: &Header<'_>) -> Result<usize> {
    postcard::serialize_with_flavor(header, postcard::ser_flavors::Size::default())
        .map_err(|_| Error::HeaderDecode)
}

/// Bytes that [`encode`] writes for `header` and a payload of `payload_floats` values.
pub fn encoded_len(header: &Header<'_>, payload_floats: usize) -> Result<usize> {
    let h = header_len(header)?;
    Ok(PREAMBLE_LEN + h + padding(h) + payload_floats * 4 + CHECKSUM_LEN)
}

/// Writes a policy file into `out` and returns the number of bytes written.
///
/// `payload` holds every array in the order [`Layout::of`] gives for `header`. The same checks
/// as [`PolicyFile::parse`] apply, so whatever this writes, the reader accepts.
pub fn encode(header: &Header<'_>, payload: &[f32], out: &mut [u8]) -> Result<usize> {
    header.validate()?;
    let layout = Layout::of(header)?;
    if layout.len != payload.len() {
        return Err(Error::Length(
            "payload length differs from what the header implies",
        ));
    }
    check_values(header, &layout, |i| payload[i])?;
    let needed = encoded_len(header, payload.len())?;
    if out.len() < needed {
        return Err(Error::BufferTooSmall {
            needed,
            got: out.len(),
        });
    }
    let h = header_len(header)?;
    if h > MAX_HEADER_LEN as usize {
        return Err(Error::Length("header longer than 4096 bytes"));
    }
    let payload_floats =
        u32::try_from(payload.len()).map_err(|_| Error::Length("payload longer than u32::MAX"))?;
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    out[6..8].copy_from_slice(&0u16.to_le_bytes());
    out[8..12].copy_from_slice(&(h as u32).to_le_bytes());
    out[12..16].copy_from_slice(&payload_floats.to_le_bytes());
    postcard::to_slice(header, &mut out[PREAMBLE_LEN..PREAMBLE_LEN + h])
        .map_err(|_| Error::HeaderDecode)?;
    let payload_at = PREAMBLE_LEN + h + padding(h);
    out[PREAMBLE_LEN + h..payload_at].fill(0);
    for (dst, v) in out[payload_at..].chunks_exact_mut(4).zip(payload) {
        dst.copy_from_slice(&v.to_le_bytes());
    }
    let crc_at = needed - CHECKSUM_LEN;
    let crc = crc32fast::hash(&out[..crc_at]);
    out[crc_at..needed].copy_from_slice(&crc.to_le_bytes());
    Ok(needed)
}

/// [`encode`] into a new vector.
#[cfg(feature = "std")]
pub fn encode_to_vec(header: &Header<'_>, payload: &[f32]) -> Result<std::vec::Vec<u8>> {
    let mut out = std::vec![0u8; encoded_len(header, payload.len())?];
    let n = encode(header, payload, &mut out)?;
    out.truncate(n);
    Ok(out)
}

//! Borrowed little-endian f32 arrays: the weights stay where the bytes are (flash, a mapped
//! file) and are decoded one value at a time, whatever the alignment.

/// A borrowed array of little-endian f32s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct F32s<'a> {
    bytes: &'a [u8],
}

impl<'a> F32s<'a> {
    /// Views `bytes` as f32s; a trailing partial value is ignored.
    pub fn new(bytes: &'a [u8]) -> Self {
        let whole = bytes.len() / 4 * 4;
        F32s {
            bytes: &bytes[..whole],
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.bytes.len() / 4
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// The value at `i`, or `None` past the end.
    pub fn get(&self, i: usize) -> Option<f32> {
        let start = i.checked_mul(4)?;
        let b = self.bytes.get(start..start.checked_add(4)?)?;
        Some(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// The values `range` (in f32 units), or `None` if it reaches past the end.
    pub fn slice(&self, range: core::ops::Range<usize>) -> Option<F32s<'a>> {
        let bytes = self
            .bytes
            .get(range.start.checked_mul(4)?..range.end.checked_mul(4)?)?;
        Some(F32s { bytes })
    }

    /// The raw little-endian bytes.
    pub fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// The values in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = f32> + 'a {
        self.bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Out-of-range indices, however large, are `None`, never an overflow.
    #[test]
    fn get_never_overflows() {
        let bytes = 1.5f32.to_le_bytes();
        let v = F32s::new(&bytes);
        assert_eq!(v.get(0), Some(1.5));
        for i in [
            1,
            usize::MAX / 4,
            usize::MAX / 4 + 1,
            usize::MAX - 3,
            usize::MAX,
        ] {
            assert_eq!(v.get(i), None, "{i}");
        }
    }
}

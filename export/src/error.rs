/// Everything that can be wrong with a policy file, or with a buffer to write one into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The bytes end before the structure they announce does.
    #[error("file is truncated: {needed} bytes needed, {got} present")]
    Truncated {
        /// Bytes the structure needs.
        needed: usize,
        /// Bytes that are there.
        got: usize,
    },
    /// The first four bytes are not `PHRL`.
    #[error("not a phaserl policy file (bad magic bytes)")]
    BadMagic,
    /// The file was written by a format version this reader does not know.
    #[error(
        "unsupported policy format version {found} (this reader reads versions {oldest} to \
         {supported})"
    )]
    UnsupportedVersion {
        /// The version in the file.
        found: u16,
        /// The oldest version this crate reads.
        oldest: u16,
        /// The newest version this crate reads.
        supported: u16,
    },
    /// An episode log was given where a policy file belongs.
    #[error("this is an episode log, not a policy file (phaserl replay LOG --policy P reads it)")]
    EpisodeLog,
    /// A policy file was given where an episode log belongs.
    #[error("this is a policy file, not an episode log")]
    PolicyNotLog,
    /// The log was written by a log version this reader does not know.
    #[error("unsupported episode log version {found} (this reader reads version {supported})")]
    UnsupportedLogVersion {
        /// The version in the log.
        found: u16,
        /// The version this crate reads.
        supported: u16,
    },
    /// The stored CRC-32 does not match the bytes: the file is corrupted.
    #[error("checksum mismatch: stored {stored:#010x}, computed {computed:#010x}")]
    ChecksumMismatch {
        /// The CRC-32 in the file.
        stored: u32,
        /// The CRC-32 of the bytes before it.
        computed: u32,
    },
    /// The header's length field, or the bytes after the header, do not add up to the file.
    #[error("inconsistent lengths: {0}")]
    Length(&'static str),
    /// The header bytes are not a valid postcard-encoded header.
    #[error("header cannot be decoded")]
    HeaderDecode,
    /// A header, a weight encoding or a log step could not be encoded (a writer's error: a
    /// value that postcard refuses, or a buffer that ran out while writing).
    #[error("cannot be encoded: {0}")]
    Encode(&'static str),
    /// The header describes a network whose shapes do not fit together.
    #[error("inconsistent shapes: {0}")]
    Shape(&'static str),
    /// A weight, bias, normalisation or bound is NaN or infinite.
    #[error("non-finite number at payload index {index}")]
    NonFinite {
        /// Index of the f32 in the payload.
        index: usize,
    },
    /// Observation standard deviations must be positive; action bounds must satisfy low <= high.
    #[error("invalid value: {0}")]
    Value(&'static str),
    /// The buffer given to [`encode`](crate::encode) is too small.
    #[error("output buffer too small: {needed} bytes needed, {got} given")]
    BufferTooSmall {
        /// Bytes the encoded file takes.
        needed: usize,
        /// Bytes the buffer has.
        got: usize,
    },
    /// A phase function's number of control points `k` is outside 4 to 64.
    #[error("a phase function needs between 4 and 64 control points, not {0}")]
    ControlPoints(usize),
    /// A number of control points was given for a variant that has none (only `phase` does).
    #[error("k (control points) is for the phase variant")]
    ControlPointsNotPhase,
    /// A variant name that is none of `np`, `ip`, `ip-sincos` and `phase`.
    #[error("unknown variant: np, ip, ip-sincos or phase")]
    UnknownVariant,
}

/// This crate's result type.
pub type Result<T> = core::result::Result<T, Error>;

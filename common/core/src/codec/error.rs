//! Why bytes are not a message: [`CodecError`], and the checks every decoder shares.

use super::Kind;
#[cfg(doc)]
use super::MAX_MESSAGE_BYTES;

/// Why bytes are not a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CodecError {
    /// Shorter than the header.
    #[error("message of {got} bytes is shorter than the {required}-byte header")]
    TooShort {
        /// Bytes received.
        got: usize,
        /// Header size.
        required: usize,
    },
    /// Another version of the protocol.
    #[error("wire version {got}, expected {expected}")]
    Version {
        /// Our version.
        expected: u16,
        /// What the message says.
        got: u16,
    },
    /// A kind this version does not know.
    #[error("unknown message kind {got}")]
    UnknownKind {
        /// What the message says.
        got: u16,
    },
    /// Wrong length for the kind.
    #[error("{kind:?} message of {got} bytes, expected {expected}")]
    Size {
        /// Kind from the header.
        kind: Kind,
        /// Required length.
        expected: usize,
        /// Received length.
        got: usize,
    },
    /// Larger than [`MAX_MESSAGE_BYTES`] (decoding) or [`super::SEND_MESSAGE_BYTES`]
    /// (encoding).
    #[error("message of {got} bytes exceeds the {limit}-byte limit")]
    TooLarge {
        /// Its size.
        got: usize,
        /// The limit.
        limit: usize,
    },
    /// A NaN or infinity.
    #[error("non-finite value in field `{field}`")]
    NonFinite {
        /// The first offending field.
        field: &'static str,
    },
    /// An enumerated field out of range.
    #[error("field `{field}` has invalid value {got}")]
    BadValue {
        /// Field.
        field: &'static str,
        /// Value.
        got: u64,
    },
    /// bincode refused the bytes (should not happen once the size checks passed).
    #[error("malformed message: {0}")]
    Malformed(String),
}

impl CodecError {
    /// Whether the message was well formed but carried NaN or infinity (counted apart
    /// from other decode failures, as `non_finite`).
    pub fn is_non_finite(&self) -> bool {
        matches!(self, Self::NonFinite { .. })
    }
}

/// A length error for `kind` (the expected length as far as it can be told).
pub(super) fn size_error(kind: Kind, expected: u128, got: usize) -> CodecError {
    CodecError::Size {
        kind,
        expected: usize::try_from(expected).unwrap_or(usize::MAX),
        got,
    }
}

pub(super) fn finite(field: &'static str, v: f64) -> Result<(), CodecError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(CodecError::NonFinite { field })
    }
}

pub(super) fn exact(kind: Kind, expected: usize, got: usize) -> Result<(), CodecError> {
    if expected == got {
        Ok(())
    } else {
        Err(CodecError::Size {
            kind,
            expected,
            got,
        })
    }
}

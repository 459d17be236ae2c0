//! A side's log rows for observers: [`Rows`].

use super::error::{finite, CodecError};
use super::wire::{header, ser};
use super::{Header, Kind, MAX_MESSAGE_BYTES, MAX_ROWS, ROWS_BASE_BYTES};
use serde::{Deserialize, Serialize};

/// Side → observers, on `teleop/<run>/log/<role>`: consecutive rows of the side's log,
/// exactly as written to `<role>.csv` (the [`crate::log::COLUMNS`], in order; values may be
/// NaN, as in the log). Sent only while someone subscribes, never blocking the side: an
/// observer tells a lost message by a gap in `first`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rows {
    /// Index of the first row among the rows this side has logged (header `seq`).
    pub first: u64,
    /// The first row's `t`, s (header `t_s`); finite.
    pub t_s: f64,
    /// The rows, row-major, [`crate::log::COLUMNS`]`.len()` values each.
    pub values: Vec<f64>,
}

impl Rows {
    /// Rows held.
    pub fn rows(&self) -> usize {
        self.values.len() / crate::log::COLUMNS.len()
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        let w = crate::log::COLUMNS.len();
        &self.values[i * w..(i + 1) * w]
    }
}

#[derive(Serialize, Deserialize)]
pub(super) struct WireRows {
    pub(super) header: Header,
    pub(super) columns: u64,
    pub(super) values: Vec<f64>,
}

/// Encodes log rows (36 + 8·values bytes). Fails with more than [`MAX_ROWS`] rows, a
/// partial row, or a non-finite `t_s`.
pub fn encode_rows(m: &Rows) -> Result<Vec<u8>, CodecError> {
    let w = crate::log::COLUMNS.len();
    if m.values.len() > MAX_ROWS * w {
        return Err(CodecError::TooLarge {
            got: ROWS_BASE_BYTES + 8 * m.values.len(),
            limit: MAX_MESSAGE_BYTES,
        });
    }
    if !m.values.len().is_multiple_of(w) {
        return Err(CodecError::BadValue {
            field: "values",
            got: m.values.len() as u64,
        });
    }
    finite("t_s", m.t_s)?;
    ser(&WireRows {
        header: header(Kind::Rows, m.first, m.t_s),
        columns: w as u64,
        values: m.values.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{decode, Message, HEADER_BYTES};

    #[test]
    fn rows_must_be_whole_and_of_the_log_width() {
        let w = crate::log::COLUMNS.len();
        let m = Rows {
            first: 7,
            t_s: 0.007,
            values: vec![f64::NAN; 2 * w],
        };
        let b = encode_rows(&m).expect("two rows");
        assert_eq!(b.len(), ROWS_BASE_BYTES + 16 * w);
        let Ok(Message::Rows(back)) = decode(&b) else {
            panic!("decodes")
        };
        assert_eq!((back.first, back.rows()), (7, 2));
        assert!(back.row(1).iter().all(|v| v.is_nan()));
        let partial = Rows {
            values: vec![0.0; w + 1],
            ..m.clone()
        };
        assert!(encode_rows(&partial).is_err());
        // A row of another width, crafted: the column count is checked.
        let mut other = b.clone();
        other[HEADER_BYTES..HEADER_BYTES + 8].copy_from_slice(&(w as u64 + 1).to_le_bytes());
        assert_eq!(
            decode(&other),
            Err(CodecError::BadValue {
                field: "columns",
                got: w as u64 + 1
            })
        );
        let too_many = Rows {
            values: vec![0.0; (MAX_ROWS + 1) * w],
            ..m.clone()
        };
        assert!(matches!(
            encode_rows(&too_many),
            Err(CodecError::TooLarge { .. })
        ));
        let most = Rows {
            values: vec![0.0; MAX_ROWS * w],
            ..m
        };
        assert!(encode_rows(&most).expect("the largest fits").len() <= MAX_MESSAGE_BYTES);
    }
}

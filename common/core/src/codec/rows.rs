//! A side's log rows for observers: [`Rows`].

use super::error::{finite, CodecError};
use super::wire::{header, ser};
use super::{max_rows, Header, Kind, MAX_COLUMNS, ROWS_BASE_BYTES, SEND_MESSAGE_BYTES};
use serde::{Deserialize, Serialize};

/// Side → observers, on `teleop/<run>/log/<role>`: consecutive rows of the side's log,
/// exactly as written to `<role>.csv` (its columns, in order; values may be
/// NaN, as in the log). Sent only while someone subscribes, never blocking the side: an
/// observer tells a lost message by a gap in `first`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rows {
    /// Index of the first row among the rows this side has logged (header `seq`).
    pub first: u64,
    /// The first row's `t`, s (header `t_s`); finite.
    pub t_s: f64,
    /// Values per row: the log's column count ([`crate::log::arm_columns`]; the paper's
    /// arm: [`crate::log::COLUMNS`], 24).
    pub columns: usize,
    /// The rows, row-major, `columns` values each.
    pub values: Vec<f64>,
}

impl Rows {
    /// Rows held.
    pub fn rows(&self) -> usize {
        self.values.len() / self.columns.max(1)
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        let w = self.columns;
        &self.values[i * w..(i + 1) * w]
    }
}

#[derive(Serialize, Deserialize)]
pub(super) struct WireRows {
    pub(super) header: Header,
    pub(super) columns: u64,
    pub(super) values: Vec<f64>,
}

/// Encodes log rows (36 + 8·values bytes). Fails with more than [`max_rows`] rows, a
/// partial row, no columns or more than [`MAX_COLUMNS`], or a non-finite `t_s`.
pub fn encode_rows(m: &Rows) -> Result<Vec<u8>, CodecError> {
    let w = m.columns;
    if w == 0 || w > MAX_COLUMNS {
        return Err(CodecError::BadValue {
            field: "columns",
            got: w as u64,
        });
    }
    if m.values.len() > max_rows(w) * w {
        return Err(CodecError::TooLarge {
            got: ROWS_BASE_BYTES + 8 * m.values.len(),
            limit: SEND_MESSAGE_BYTES,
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
            columns: w,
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
        // A width that does not divide the values, crafted: the column count is checked.
        let mut other = b.clone();
        other[HEADER_BYTES..HEADER_BYTES + 8].copy_from_slice(&(w as u64 + 1).to_le_bytes());
        assert_eq!(
            decode(&other),
            Err(CodecError::BadValue {
                field: "values",
                got: 2 * w as u64
            })
        );
        for bad in [0u64, MAX_COLUMNS as u64 + 1] {
            other[HEADER_BYTES..HEADER_BYTES + 8].copy_from_slice(&bad.to_le_bytes());
            assert_eq!(
                decode(&other),
                Err(CodecError::BadValue {
                    field: "columns",
                    got: bad
                })
            );
        }
        let too_many = Rows {
            values: vec![0.0; (max_rows(w) + 1) * w],
            ..m.clone()
        };
        assert!(matches!(
            encode_rows(&too_many),
            Err(CodecError::TooLarge { .. })
        ));
        let most = Rows {
            values: vec![0.0; max_rows(w) * w],
            ..m
        };
        assert!(encode_rows(&most).expect("the largest fits").len() <= SEND_MESSAGE_BYTES);
    }
}

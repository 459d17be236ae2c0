//! [`Gain`]: one number for every joint (or parameter), or one each — what every
//! controller's settings are made of (`[controller]`, `[controller.wave]`,
//! `[controller.tdpa]`, `[controller.mmt]`), in a room of its own so the controllers'
//! settings can use it without importing the controllers' configuration.

use nalgebra::{allocator::Allocator, DefaultAllocator, Dim, OVector, U1};
use serde::{Deserialize, Serialize};

/// A gain that is a diagonal matrix in the law: one number for every joint (or parameter),
/// or one number each.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Gain {
    /// The same value everywhere.
    One(f64),
    /// One value per joint (or per parameter).
    Each(Vec<f64>),
}

impl Gain {
    /// The value at `i` (NaN past the end of a list: [`Gain::check`] rules that out).
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Self::One(v) => *v,
            Self::Each(v) => v.get(i).copied().unwrap_or(f64::NAN),
        }
    }

    /// Every value given.
    pub fn values(&self) -> &[f64] {
        match self {
            Self::One(v) => std::slice::from_ref(v),
            Self::Each(v) => v,
        }
    }

    /// The diagonal as a vector of `d` entries.
    pub fn vector<D: Dim>(&self, d: D) -> OVector<f64, D>
    where
        DefaultAllocator: Allocator<D>,
    {
        OVector::from_fn_generic(d, U1, |i, _| self.get(i))
    }

    /// Checks it has one value or `n` (the `what` they are per: "joints", "parameters"),
    /// each passing `ok`.
    pub fn check(
        &self,
        key: &'static str,
        n: usize,
        what: &str,
        ok: impl Fn(f64) -> bool,
        expected: &str,
    ) -> Result<(), (&'static str, String)> {
        if let Self::Each(v) = self {
            if v.len() != n {
                return Err((
                    key,
                    format!(
                        "expected one number or {n} (one per {what}), got {}",
                        v.len()
                    ),
                ));
            }
        }
        if let Some(v) = self.values().iter().find(|v| !ok(**v)) {
            return Err((key, format!("expected {expected}, got {v}")));
        }
        Ok(())
    }
}

impl From<f64> for Gain {
    fn from(v: f64) -> Self {
        Self::One(v)
    }
}

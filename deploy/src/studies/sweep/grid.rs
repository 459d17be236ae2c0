//! The grid algebra of a sweep: axes, their product, each point's `--set` list.

use anyhow::{bail, Result};
use teleop_common::scenario::expand_set;

/// One swept key and its values, as given.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted scenario key (or a `channel.` convenience key).
    pub key: String,
    /// Values, each parsed like a `--set` value.
    pub values: Vec<String>,
}

/// Parses `KEY=V1,V2,...`.
pub fn parse_axis(arg: &str) -> Result<Axis> {
    let Some((key, vals)) = arg.split_once('=') else {
        bail!("--grid {arg:?}: expected KEY=V1,V2,...");
    };
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
        bail!("--grid {arg:?}: empty key");
    }
    let values: Vec<String> = vals.split(',').map(|v| v.trim().to_string()).collect();
    if values.iter().any(String::is_empty) {
        bail!("--grid {arg:?}: empty value (values are separated by commas)");
    }
    for (i, v) in values.iter().enumerate() {
        if values[..i].contains(v) {
            bail!("--grid {arg:?}: value {v:?} is given twice");
        }
    }
    Ok(Axis {
        key: key.to_string(),
        values,
    })
}

/// [`expand_set`] for a raw `--set KEY=VALUE`.
pub(super) fn expand_raw(arg: &str) -> Vec<String> {
    teleop_common::scenario::expand_set_arg(arg)
}

/// One point of the product.
#[derive(Debug, Clone)]
pub(super) struct Point {
    /// Position in the product (first axis slowest).
    pub(super) index: usize,
    /// Value index per axis.
    pub(super) coords: Vec<usize>,
    /// Every `--set` for this point, conveniences expanded.
    pub(super) sets: Vec<String>,
}

/// Every combination of the axes, first axis slowest.
pub(super) fn product(axes: &[Axis], base: &[String]) -> Vec<Point> {
    let total: usize = axes.iter().map(|a| a.values.len()).product();
    (0..total)
        .map(|index| {
            let mut rest = index;
            let mut coords = vec![0; axes.len()];
            for (k, a) in axes.iter().enumerate().rev() {
                coords[k] = rest % a.values.len();
                rest /= a.values.len();
            }
            let mut sets: Vec<String> = base.iter().flat_map(|s| expand_raw(s)).collect();
            for (a, &c) in axes.iter().zip(&coords) {
                sets.extend(expand_set(&a.key, &a.values[c]));
            }
            Point {
                index,
                coords,
                sets,
            }
        })
        .collect()
}

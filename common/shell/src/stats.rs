//! The histograms of loop timing and delays live in [`teleop_common::stats`] (the
//! channel model records its achieved delays in the same type).

pub use teleop_common::stats::{Hist, Quantiles};

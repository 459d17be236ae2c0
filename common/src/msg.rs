//! Messages exchanged between the processes. Encoding lives in [`crate::codec`].

use serde::{Deserialize, Serialize};

/// One side's state at one control step: what the peer's controller uses as q_r, q̇_r.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateSample {
    /// Sender's step index (sequence number).
    pub seq: u64,
    /// Sample time since the run's common start, s.
    pub t_s: f64,
    /// Joint positions, rad.
    pub q: [f64; 2],
    /// Joint velocities, rad/s.
    pub dq: [f64; 2],
}

impl StateSample {
    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        self.t_s.is_finite() && self.q.iter().chain(self.dq.iter()).all(|v| v.is_finite())
    }
}

//! Messages exchanged between the processes. Encoding lives in [`crate::codec`].

use serde::{Deserialize, Serialize};

/// A wave, its integral and its energy, per joint: what a wave-variable side sends
/// besides its state ([`crate::passivity`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Wave {
    /// The wave u (master → slave) or v (slave → master), per joint, √W (√(N·m·rad/s)).
    pub w: [f64; 2],
    /// Its integral U or V since the sender's start.
    pub int: [f64; 2],
    /// The energy it carried since the start, ½∫w² dt, J.
    pub energy: [f64; 2],
}

/// What a TDPA side sends besides its state: the slave's force (to the master) and the
/// energy that entered the channel at the sender's port so far, per joint.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Power {
    /// The slave's controller torque (slave → master), N·m; 0 master → slave.
    pub f: [f64; 2],
    /// Energy into the channel at the sender's port since the start, J (≥ 0).
    pub e_in: [f64; 2],
}

/// What a sample carries besides q and q̇: nothing for the position–position controllers
/// (ACGT, AC, CAC, P+d), a wave for `wave`, velocity-side force and energy for `tdpa`.
/// One run has one layout: the wire kind of a sample ([`crate::codec`]) follows it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum Port {
    /// State only.
    #[default]
    None,
    /// Wave variables.
    Wave(Wave),
    /// Force and energy (TDPA).
    Power(Power),
}

/// The layout of a [`Port`], without its values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    /// [`Port::None`] (wire value 0).
    State,
    /// [`Port::Wave`] (wire value 1).
    Wave,
    /// [`Port::Power`] (wire value 2).
    Power,
}

impl Layout {
    /// Its wire value.
    pub fn to_u16(self) -> u16 {
        match self {
            Self::State => 0,
            Self::Wave => 1,
            Self::Power => 2,
        }
    }

    /// The layout of a wire value.
    pub fn from_u16(v: u16) -> Option<Self> {
        match v {
            0 => Some(Self::State),
            1 => Some(Self::Wave),
            2 => Some(Self::Power),
            _ => None,
        }
    }

    /// The zero port of this layout (what a side sends before it has computed one).
    pub fn zero(self) -> Port {
        match self {
            Self::State => Port::None,
            Self::Wave => Port::Wave(Wave::default()),
            Self::Power => Port::Power(Power::default()),
        }
    }
}

impl Port {
    /// Its layout.
    pub fn layout(&self) -> Layout {
        match self {
            Self::None => Layout::State,
            Self::Wave(_) => Layout::Wave,
            Self::Power(_) => Layout::Power,
        }
    }

    /// Its values in wire order (wave: w, int, energy; power: f, e_in), with their names;
    /// no allocation (it runs for every sample received).
    pub fn fields(&self) -> impl Iterator<Item = (&'static str, f64)> {
        const WAVE: [&str; 6] = ["w1", "w2", "int1", "int2", "energy1", "energy2"];
        const POWER: [&str; 6] = ["f1", "f2", "e_in1", "e_in2", "", ""];
        let (names, values, n) = match self {
            Self::None => (&WAVE, [0.0; 6], 0),
            Self::Wave(w) => (
                &WAVE,
                [w.w[0], w.w[1], w.int[0], w.int[1], w.energy[0], w.energy[1]],
                6,
            ),
            Self::Power(p) => (&POWER, [p.f[0], p.f[1], p.e_in[0], p.e_in[1], 0.0, 0.0], 4),
        };
        names.iter().copied().zip(values).take(n)
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.fields().all(|(_, v)| v.is_finite())
    }
}

/// One side's state at one control step: what the peer's controller uses as q_r, q̇_r.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StateSample {
    /// Sender's step index (sequence number).
    pub seq: u64,
    /// Sample time since the run's common start, s.
    pub t_s: f64,
    /// Joint positions, rad.
    pub q: [f64; 2],
    /// Joint velocities, rad/s.
    pub dq: [f64; 2],
    /// What the controller exchanges besides the state.
    #[serde(default)]
    pub port: Port,
}

impl StateSample {
    /// A sample with no port values.
    pub fn state(seq: u64, t_s: f64, q: [f64; 2], dq: [f64; 2]) -> Self {
        Self {
            seq,
            t_s,
            q,
            dq,
            port: Port::None,
        }
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        self.t_s.is_finite()
            && self.q.iter().chain(self.dq.iter()).all(|v| v.is_finite())
            && self.port.is_finite()
    }
}

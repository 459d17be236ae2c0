//! Messages exchanged between the processes. Encoding lives in [`crate::codec`].

use serde::{Deserialize, Serialize};

/// Most joints an arm may have: what one sample's per-joint arrays hold.
pub const MAX_JOINTS: usize = 8;

/// One value per joint for at most [`MAX_JOINTS`] joints, on the stack (a sample is copied
/// into channel queues and slots: no allocation). Indexing past [`Joints::len`] panics.
#[derive(Clone, Copy)]
pub struct Joints {
    n: u8,
    v: [f64; MAX_JOINTS],
}

impl Joints {
    /// `n` zeros (`n` is clamped to [`MAX_JOINTS`]).
    pub fn zeros(n: usize) -> Self {
        Self {
            n: n.min(MAX_JOINTS) as u8,
            v: [0.0; MAX_JOINTS],
        }
    }

    /// The values of `v`, or `None` when it has more than [`MAX_JOINTS`].
    pub fn from_slice(v: &[f64]) -> Option<Self> {
        (v.len() <= MAX_JOINTS).then(|| {
            let mut j = Self::zeros(v.len());
            j.v[..v.len()].copy_from_slice(v);
            j
        })
    }

    /// `n` values of `f(i)`.
    pub fn from_fn(n: usize, f: impl FnMut(usize) -> f64) -> Self {
        let mut j = Self::zeros(n);
        j.as_mut_slice().iter_mut().enumerate().for_each({
            let mut f = f;
            move |(i, x)| *x = f(i)
        });
        j
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        usize::from(self.n)
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The values.
    pub fn as_slice(&self) -> &[f64] {
        &self.v[..self.len()]
    }

    /// The values, to change.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        let n = self.len();
        &mut self.v[..n]
    }

    /// The values in order.
    pub fn iter(&self) -> std::slice::Iter<'_, f64> {
        self.as_slice().iter()
    }
}

impl std::ops::Index<usize> for Joints {
    type Output = f64;
    fn index(&self, i: usize) -> &f64 {
        &self.as_slice()[i]
    }
}

impl std::ops::IndexMut<usize> for Joints {
    fn index_mut(&mut self, i: usize) -> &mut f64 {
        &mut self.as_mut_slice()[i]
    }
}

impl PartialEq for Joints {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl std::fmt::Debug for Joints {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.as_slice().fmt(f)
    }
}

impl<const K: usize> From<[f64; K]> for Joints {
    /// `K` values (at most [`MAX_JOINTS`]: more are cut).
    fn from(v: [f64; K]) -> Self {
        Self::from_fn(K.min(MAX_JOINTS), |i| v[i])
    }
}

impl Serialize for Joints {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.as_slice().serialize(s)
    }
}

impl<'de> Deserialize<'de> for Joints {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        Joints::from_slice(&v).ok_or_else(|| {
            serde::de::Error::custom(format!("{} joints, at most {MAX_JOINTS}", v.len()))
        })
    }
}

/// A wave, its integral and its energy, per joint: what a wave-variable side sends
/// besides its state ([`crate::passivity`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wave {
    /// The wave u (master → slave) or v (slave → master), per joint, √W (√(N·m·rad/s)).
    pub w: Joints,
    /// Its integral U or V since the sender's start.
    pub int: Joints,
    /// The energy it carried since the start, ½∫w² dt, J.
    pub energy: Joints,
}

impl Wave {
    /// Zero waves of `n` joints.
    pub fn zeros(n: usize) -> Self {
        let z = Joints::zeros(n);
        Self {
            w: z,
            int: z,
            energy: z,
        }
    }
}

/// What a TDPA side sends besides its state: the slave's force (to the master) and the
/// energy that entered the channel at the sender's port so far, per joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Power {
    /// The slave's controller torque (slave → master), N·m; 0 master → slave.
    pub f: Joints,
    /// Energy into the channel at the sender's port since the start, J (≥ 0).
    pub e_in: Joints,
}

impl Power {
    /// Zeros of `n` joints.
    pub fn zeros(n: usize) -> Self {
        let z = Joints::zeros(n);
        Self { f: z, e_in: z }
    }
}

/// What a model-mediated side sends besides its state ([`crate::mmt`]): the slave's
/// estimate of the plane it touches, which the master renders. The master's samples carry
/// [`Model::NONE`]. Not per joint: six values whatever the arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// The plane's unit normal toward free space, base frame.
    pub normal: [f64; 3],
    /// Its offset along the normal: the points p of the plane have normal·p = `d_m`, m.
    pub d_m: f64,
    /// Its stiffness, N/m; 0: no model (nothing touched yet, or not enough to estimate).
    pub k_n_per_m: f64,
    /// Its damping, N·s/m (≥ 0).
    pub b_ns_per_m: f64,
}

impl Model {
    /// No model: what the master sends, and the slave before it has an estimate.
    pub const NONE: Model = Model {
        normal: [0.0; 3],
        d_m: 0.0,
        k_n_per_m: 0.0,
        b_ns_per_m: 0.0,
    };

    /// Whether it describes a plane to render (a positive stiffness and a unit normal).
    pub fn is_some(&self) -> bool {
        let n2: f64 = self.normal.iter().map(|v| v * v).sum();
        self.k_n_per_m > 0.0 && (n2 - 1.0).abs() < 1e-6
    }

    /// Its six values in wire order: normal (x, y, z), d, k, b.
    pub fn values(&self) -> [f64; 6] {
        let [x, y, z] = self.normal;
        [x, y, z, self.d_m, self.k_n_per_m, self.b_ns_per_m]
    }
}

/// What a sample carries besides q and q̇: nothing for the position–position controllers
/// (ACGT, AC, CAC, P+d), a wave for `wave`, velocity-side force and energy for `tdpa`, the
/// environment model for `mmt`.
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
    /// The environment model (model-mediated teleoperation).
    Model(Model),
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
    /// [`Port::Model`] (wire value 3).
    Model,
}

impl Layout {
    /// Its wire value.
    pub fn to_u16(self) -> u16 {
        match self {
            Self::State => 0,
            Self::Wave => 1,
            Self::Power => 2,
            Self::Model => 3,
        }
    }

    /// The layout of a wire value.
    pub fn from_u16(v: u16) -> Option<Self> {
        match v {
            0 => Some(Self::State),
            1 => Some(Self::Wave),
            2 => Some(Self::Power),
            3 => Some(Self::Model),
            _ => None,
        }
    }

    /// The zero port of this layout for `n` joints (what a side sends before it has
    /// computed one).
    pub fn zero(self, n: usize) -> Port {
        match self {
            Self::State => Port::None,
            Self::Wave => Port::Wave(Wave::zeros(n)),
            Self::Power => Port::Power(Power::zeros(n)),
            Self::Model => Port::Model(Model::NONE),
        }
    }

    /// Values per joint its port carries (wave: w, int, energy; power: f, e_in).
    pub const fn per_joint(self) -> usize {
        match self {
            Self::State | Self::Model => 0,
            Self::Wave => 3,
            Self::Power => 2,
        }
    }

    /// Values its port carries whatever the joint count (model: normal, d, k, b).
    pub const fn fixed(self) -> usize {
        match self {
            Self::Model => 6,
            _ => 0,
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
            Self::Model(_) => Layout::Model,
        }
    }

    /// Its per-joint arrays in wire order (wave: w, int, energy; power: f, e_in), with
    /// their names; no allocation (it runs for every sample received).
    pub fn arrays(&self) -> impl Iterator<Item = (&'static str, &Joints)> {
        let (a, b, c) = match self {
            Self::None | Self::Model(_) => (None, None, None),
            Self::Wave(w) => (
                Some(("w", &w.w)),
                Some(("int", &w.int)),
                Some(("energy", &w.energy)),
            ),
            Self::Power(p) => (Some(("f", &p.f)), Some(("e_in", &p.e_in)), None),
        };
        a.into_iter().chain(b).chain(c)
    }

    /// Its joint count (`None` without port values).
    pub fn joints(&self) -> Option<usize> {
        self.arrays().next().map(|(_, a)| a.len())
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            Self::Model(m) => m.values().iter().all(|v| v.is_finite()),
            _ => self.arrays().all(|(_, a)| a.iter().all(|v| v.is_finite())),
        }
    }
}

/// One side's state at one control step: what the peer's controller uses as q_r, q̇_r.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateSample {
    /// Sender's step index (sequence number).
    pub seq: u64,
    /// Sample time since the run's common start, s.
    pub t_s: f64,
    /// Joint positions, rad.
    pub q: Joints,
    /// Joint velocities, rad/s (as many as `q`).
    pub dq: Joints,
    /// What the controller exchanges besides the state (as many joints as `q`).
    #[serde(default)]
    pub port: Port,
}

impl StateSample {
    /// A sample with no port values.
    pub fn state(seq: u64, t_s: f64, q: impl Into<Joints>, dq: impl Into<Joints>) -> Self {
        Self {
            seq,
            t_s,
            q: q.into(),
            dq: dq.into(),
            port: Port::None,
        }
    }

    /// Its joint count.
    pub fn joints(&self) -> usize {
        self.q.len()
    }

    /// Whether `dq` and the port have as many joints as `q`.
    pub fn is_consistent(&self) -> bool {
        self.dq.len() == self.q.len() && self.port.joints().is_none_or(|n| n == self.q.len())
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        self.t_s.is_finite()
            && self.q.iter().chain(self.dq.iter()).all(|v| v.is_finite())
            && self.port.is_finite()
    }
}

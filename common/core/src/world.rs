//! What each arm touches: the human operator holding the master, the wall at the slave.
//!
//! Both act in task space on the end effector and enter the joints as τ = Jᵀ(q) F.
//! They are physics, so the plant evaluates them at every integration stage; what a
//! controller sees is the value measured at the start of the control step (the slave's
//! force sensor; the master's handle force sensor).

use crate::model::RobotModel;
use nalgebra::{SVector, Vector2};
use serde::{Deserialize, Serialize};

/// The wall of section 4: the line y = `y_m` for x in [`x_min_m`, `x_max_m`]; free space is
/// y < `y_m`. Spring-damper normal force that only pushes (never pulls), optional viscous
/// friction along the wall (eq. 48).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Wall {
    /// Whether the wall exists at all.
    pub enabled: bool,
    /// Height of the wall line, m.
    pub y_m: f64,
    /// Extent of the wall along x, m.
    pub x_min_m: f64,
    /// Extent of the wall along x, m.
    pub x_max_m: f64,
    /// Normal stiffness, N/m.
    pub stiffness_n_per_m: f64,
    /// Normal damping, N·s/m.
    pub damping_ns_per_m: f64,
    /// Viscous friction along the wall (eq. 48's α_f), N·s/m.
    pub friction_ns_per_m: f64,
}

impl Default for Wall {
    fn default() -> Self {
        Self {
            enabled: false,
            y_m: 2.232,
            x_min_m: -2.0,
            x_max_m: 2.0,
            stiffness_n_per_m: 1e4,
            damping_ns_per_m: 1e2,
            friction_ns_per_m: 0.0,
        }
    }
}

impl Wall {
    /// Contact force on the end effector at position `p` moving at `v`, N.
    pub fn force(&self, p: &Vector2<f64>, v: &Vector2<f64>) -> Vector2<f64> {
        if !self.enabled || p.x < self.x_min_m || p.x > self.x_max_m {
            return Vector2::zeros();
        }
        let depth = p.y - self.y_m;
        if depth <= 0.0 {
            return Vector2::zeros();
        }
        let normal = self.stiffness_n_per_m * depth + self.damping_ns_per_m * v.y;
        if normal <= 0.0 {
            // The damper would pull the arm into the wall: a wall cannot pull.
            return Vector2::zeros();
        }
        Vector2::new(-self.friction_ns_per_m * v.x, -normal)
    }
}

/// One waypoint of the operator's intended end-effector path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time at which the hand intends to be at (`x_m`, `y_m`), s.
    pub t_s: f64,
    /// Intended x, m.
    pub x_m: f64,
    /// Intended y, m.
    pub y_m: f64,
}

/// The human operator: a task-space spring-damper pulling the master's end effector
/// toward an intended path (minimum-jerk segments between waypoints, held before the
/// first and after the last). The operator feels the controller's reflected torque through
/// the master's own dynamics: a stiff hand follows its intention, a soft one yields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Operator {
    /// Whether a hand holds the master at all (free motion: no).
    pub enabled: bool,
    /// Hand stiffness, N/m.
    pub stiffness_n_per_m: f64,
    /// Hand damping, N·s/m.
    pub damping_ns_per_m: f64,
    /// The intended path; must be sorted by time.
    pub path: Vec<Waypoint>,
}

impl Default for Operator {
    fn default() -> Self {
        Self {
            enabled: false,
            stiffness_n_per_m: 200.0,
            damping_ns_per_m: 40.0,
            path: Vec::new(),
        }
    }
}

impl Operator {
    /// Checks the hand's path: what [`crate::scenario::Scenario::validate`] asks of `[master.operator]`. The error names the scenario key at fault and why.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let path = &self.path;
        if path
            .iter()
            .any(|w| !(w.t_s.is_finite() && w.x_m.is_finite() && w.y_m.is_finite()))
            || path.windows(2).any(|w| w[1].t_s <= w[0].t_s)
        {
            return Err((
                "master.operator.path",
                "expected finite waypoints with increasing t_s".into(),
            ));
        }
        Ok(())
    }

    /// Intended position and velocity at time `t`.
    pub fn intention(&self, t: f64) -> (Vector2<f64>, Vector2<f64>) {
        let p = &self.path;
        let Some(first) = p.first() else {
            return (Vector2::zeros(), Vector2::zeros());
        };
        if t <= first.t_s {
            return (Vector2::new(first.x_m, first.y_m), Vector2::zeros());
        }
        for w in p.windows(2) {
            let (a, b) = (w[0], w[1]);
            if t < b.t_s {
                let span = b.t_s - a.t_s;
                let s = (t - a.t_s) / span;
                // Minimum-jerk blend: 10s³ − 15s⁴ + 6s⁵ and its derivative.
                let g = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
                let dg = 30.0 * s * s * (1.0 - s) * (1.0 - s) / span;
                let (pa, pb) = (Vector2::new(a.x_m, a.y_m), Vector2::new(b.x_m, b.y_m));
                return (pa + (pb - pa) * g, (pb - pa) * dg);
            }
        }
        let last = p[p.len() - 1];
        (Vector2::new(last.x_m, last.y_m), Vector2::zeros())
    }

    /// Force of the hand on the end effector at `p` moving at `v`, time `t`, N.
    pub fn force(&self, t: f64, p: &Vector2<f64>, v: &Vector2<f64>) -> Vector2<f64> {
        if !self.enabled {
            return Vector2::zeros();
        }
        let (pd, vd) = self.intention(t);
        (pd - p) * self.stiffness_n_per_m + (vd - v) * self.damping_ns_per_m
    }
}

/// Whatever acts on one arm from outside.
#[derive(Debug, Clone, PartialEq)]
pub enum Surroundings {
    /// Nothing (free motion).
    Free,
    /// A human hand (master side).
    Hand(Operator),
    /// A wall (slave side).
    Wall(Wall),
}

impl Surroundings {
    /// Task-space force on the end effector, N.
    pub fn force<const N: usize, const P: usize, M: RobotModel<N, P>>(
        &self,
        model: &M,
        t: f64,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
    ) -> Vector2<f64> {
        self.force_torque(model, t, q, dq).0
    }

    /// Joint torque τ_ext = Jᵀ(q) F, N·m.
    pub fn torque<const N: usize, const P: usize, M: RobotModel<N, P>>(
        &self,
        model: &M,
        t: f64,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.force_torque(model, t, q, dq).1
    }

    /// The task-space force F on the end effector (N) and the joint torque Jᵀ(q) F (N·m),
    /// from one evaluation of the kinematics.
    pub fn force_torque<const N: usize, const P: usize, M: RobotModel<N, P>>(
        &self,
        model: &M,
        t: f64,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
    ) -> (Vector2<f64>, SVector<f64, N>) {
        let enabled = match self {
            Self::Free => false,
            Self::Hand(h) => h.enabled,
            Self::Wall(w) => w.enabled,
        };
        if !enabled {
            return (Vector2::zeros(), SVector::zeros());
        }
        let (p, j) = model.kinematics(q);
        let v = j * dq;
        let f = match self {
            Self::Hand(h) => h.force(t, &p, &v),
            Self::Wall(w) => w.force(&p, &v),
            Self::Free => Vector2::zeros(),
        };
        (f, j.transpose() * f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_pushes_only_and_only_where_it_is() {
        let w = Wall {
            enabled: true,
            ..Wall::default()
        };
        let still = Vector2::zeros();
        assert_eq!(w.force(&Vector2::new(0.0, 2.0), &still), Vector2::zeros());
        let f = w.force(&Vector2::new(0.0, 2.242), &still);
        assert!((f.y + 100.0).abs() < 1e-9, "{f:?}");
        // Outside [−2, 2] in x there is no wall.
        assert_eq!(w.force(&Vector2::new(2.5, 2.3), &still), Vector2::zeros());
        // Leaving fast: the damper term would pull, the wall does not.
        let f = w.force(&Vector2::new(0.0, 2.233), &Vector2::new(0.0, -1.0));
        assert_eq!(f, Vector2::zeros());
    }

    #[test]
    fn operator_path_is_smooth_and_held_at_the_ends() {
        let h = Operator {
            enabled: true,
            path: vec![
                Waypoint {
                    t_s: 1.0,
                    x_m: 0.0,
                    y_m: 0.0,
                },
                Waypoint {
                    t_s: 3.0,
                    x_m: 2.0,
                    y_m: 1.0,
                },
            ],
            ..Operator::default()
        };
        assert_eq!(h.intention(0.0).0, Vector2::new(0.0, 0.0));
        assert_eq!(h.intention(5.0).0, Vector2::new(2.0, 1.0));
        let (mid, vmid) = h.intention(2.0);
        assert!((mid - Vector2::new(1.0, 0.5)).norm() < 1e-12);
        // Peak min-jerk speed is 1.875 × mean speed.
        assert!((vmid.x - 1.875).abs() < 1e-12);
        let (_, v_end) = h.intention(3.0 - 1e-9);
        assert!(v_end.norm() < 1e-6);
    }
}

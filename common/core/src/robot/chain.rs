//! The model: a serial chain of `N` moving joints, each carrying one rigid body.

use nalgebra::{DVector, Vector3, Vector6};

use super::base::BaseParameters;
use super::spatial::{join, Inertial, Transform};

/// Standard gravity in the base frame, m/s²: `[0, 0, −9.81]` (URDF has no gravity; base z up).
pub const STANDARD_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// What a moving joint does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// URDF `revolute`: rotation about the axis, with position limits.
    Revolute,
    /// URDF `continuous`: rotation about the axis, no position limits.
    Continuous,
    /// URDF `prismatic`: translation along the axis.
    Prismatic,
}

/// Limits read from URDF `<limit>` (read, not enforced). A continuous joint has
/// `lower = −∞`, `upper = +∞`; a URDF 1.0 `<limit>` left out reads as zeros, as urdfdom does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m).
    pub lower: f64,
    /// Upper position limit (rad or m).
    pub upper: f64,
    /// Effort limit (N·m or N).
    pub effort: f64,
    /// Velocity limit (rad/s or m/s).
    pub velocity: f64,
}

/// One moving joint of the chain and the rigid body it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// URDF name of the link it moves (the body's frame is this link's frame).
    pub link: String,
    /// Revolute, continuous or prismatic.
    pub kind: JointKind,
    /// Unit axis in the joint (= body) frame.
    pub axis: Vector3<f64>,
    /// The joint frame at `q = 0` in the previous body's frame (the base frame for the
    /// first joint), fixed joints in between included.
    pub origin: Transform,
    /// The body's ten inertial parameters about its frame origin, every link rigidly
    /// attached to it merged in (fixed joints, and moving side branches locked at 0).
    pub inertial: Inertial,
    /// Viscous friction coefficient from URDF `<dynamics damping>` (0 if absent).
    pub damping: f64,
    /// Position, velocity and effort limits.
    pub limits: JointLimits,
}

impl Joint {
    /// The body frame in the previous body's frame at joint position `q`.
    pub fn placement(&self, q: f64) -> Transform {
        match self.kind {
            JointKind::Revolute | JointKind::Continuous => {
                let r = nalgebra::Rotation3::from_axis_angle(
                    &nalgebra::Unit::new_unchecked(self.axis),
                    q,
                );
                Transform {
                    rotation: self.origin.rotation * r.into_inner(),
                    translation: self.origin.translation,
                }
            }
            JointKind::Prismatic => Transform {
                rotation: self.origin.rotation,
                translation: self.origin.translation + self.origin.rotation * self.axis * q,
            },
        }
    }

    /// The joint's motion subspace `S` in its body frame (motion per unit `q̇`).
    pub fn subspace(&self) -> Vector6<f64> {
        match self.kind {
            JointKind::Revolute | JointKind::Continuous => join(&self.axis, &Vector3::zeros()),
            JointKind::Prismatic => join(&Vector3::zeros(), &self.axis),
        }
    }
}

/// A serial chain loaded from URDF (see [`crate::robot`] for the conventions).
#[derive(Debug, Clone)]
pub struct Chain {
    pub(crate) joints: Vec<Joint>,
    pub(crate) base_link: String,
    pub(crate) tip_link: String,
    /// The tip link's frame in the last body's frame.
    pub(crate) tip: Transform,
    pub(crate) gravity: Vector3<f64>,
    pub(crate) locked: Vec<String>,
    pub(crate) base_params: BaseParameters,
}

impl Chain {
    /// The number of moving joints `N`.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The moving joints, base to tip.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The joint names, base to tip (the order of `q`).
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// The base link's name.
    pub fn base_link(&self) -> &str {
        &self.base_link
    }

    /// The tip link's name.
    pub fn tip_link(&self) -> &str {
        &self.tip_link
    }

    /// Moving joints off the base–tip path whose subtree was merged into a body, locked at
    /// their position 0 (e.g. a gripper's fingers).
    pub fn locked_joints(&self) -> &[String] {
        &self.locked
    }

    /// Gravity in the base frame, m/s² (default [`STANDARD_GRAVITY`]).
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Viscous friction `D = diag(d)` per joint (from URDF `damping`), N·m·s/rad or N·s/m.
    pub fn damping(&self) -> DVector<f64> {
        DVector::from_iterator(self.dof(), self.joints.iter().map(|j| j.damping))
    }

    /// The full parameter vector θ (10 per moving body, bodies base to tip), each block
    /// `[m, m·c_x, m·c_y, m·c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz]` about the body frame's
    /// origin in the body frame's axes (the URDF child link frame of the joint).
    pub fn theta(&self) -> DVector<f64> {
        DVector::from_iterator(
            10 * self.dof(),
            self.joints.iter().flat_map(|j| j.inertial.to_theta()),
        )
    }

    /// The base-parameter reduction computed at load.
    pub fn base_parameters(&self) -> &BaseParameters {
        &self.base_params
    }

    pub(crate) fn check_len(&self, what: &str, x: &DVector<f64>) {
        assert_eq!(
            x.len(),
            self.dof(),
            "{what} has {} entries, the chain has {} joints",
            x.len(),
            self.dof()
        );
    }
}

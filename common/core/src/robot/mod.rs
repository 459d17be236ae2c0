//! Rigid-body dynamics of a serial chain loaded from URDF.
//!
//! A [`Chain`] is the path of `N` moving joints (revolute, continuous, prismatic) from a
//! base link to a tip link of a URDF, each joint moving one rigid body that carries every
//! link rigidly attached to it ([`urdf`] says what is read and checked). Its size is known
//! at run time: `q`, `q̇`, `τ` are [`nalgebra::DVector`]s of length [`Chain::dof`], matrices
//! are [`nalgebra::DMatrix`]. A vector of the wrong length panics (a programming error).
//!
//! Frames and conventions:
//!
//! - The **base frame** is the base link's URDF frame; every result (`M`, `C`, `g`, `τ`,
//!   the tip pose and Jacobian, gravity) is in, or with respect to, it. Gravity is a base
//!   frame vector, [`STANDARD_GRAVITY`] `= [0, 0, −9.81]` m/s² unless
//!   [`Chain::with_gravity`] says otherwise.
//! - **Body `i`'s frame** is the URDF frame of the link joint `i` moves (the URDF joint
//!   frame, after the joint's motion). At `q_i` it is placed in body `i−1`'s frame (or the
//!   base frame) by `origin_i · Rot(axis_i, q_i)` (revolute) or
//!   `origin_i · Trans(axis_i q_i)` (prismatic), `origin_i` the URDF `<origin>` with the
//!   fixed joints before it composed in ([`Joint::placement`]).
//! - Spatial vectors ([`spatial`]) are Featherstone's, angular part first: motion
//!   `[ω; v]`, force `[n; f]`. The dynamics are computed with base-frame spatial quantities.
//! - Joint torques are those the actuators apply: `τ = M q̈ + C q̇ + g` without friction.
//!   The URDF damping is the known viscous friction `D = diag(d)` ([`Chain::damping`]),
//!   applied only by [`Chain::forward_dynamics`]: `M q̈ = τ − C q̇ − g − D q̇`.
//! - `C(q, q̇)` is the Christoffel-consistent matrix ([`dynamics`]): `Ṁ − 2C` is skew.
//! - The 10 inertial parameters per body and the regressors are in [`regressor`].
//!
//! The planar two-link arm of [`crate::model`] is `deploy/robots/two-link/two_link.urdf`;
//! the Franka Panda of `deploy/robots/panda/` is checked against Pinocchio by
//! `deploy/robots/check_pinocchio.py` on the data of [`check`] (see
//! `deploy/robots/README.md`; the test command runs it: `tests/tests/dynamics.rs`).

pub mod base;
pub mod chain;
pub mod check;
pub mod config;
pub mod dynamics;
pub mod planar;
pub mod regressor;
pub mod spatial;
pub mod urdf;

pub use base::BaseParameters;
pub use chain::{Chain, Joint, JointKind, JointLimits, STANDARD_GRAVITY};
pub use config::RobotConfig;
pub use spatial::{Inertial, Transform};
pub use urdf::UrdfError;

#[cfg(test)]
mod tests;

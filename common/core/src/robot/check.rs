//! Data for checking a [`Chain`] against another implementation: seeded random states
//! ([`random_state`]) and, for each, every result the chain computes as JSON
//! ([`state_json`], [`case_json`]). `deploy/robots/check_pinocchio.py` recomputes them
//! with Pinocchio; the test command runs it on the Panda and on a made-up mixed chain
//! (`tests/tests/dynamics.rs`).

use nalgebra::{DMatrix, DVector};
use serde_json::{json, Value};

use super::Chain;
use crate::rng::Rng;

/// One random state: positions inside the joint limits (a joint without finite limits
/// anywhere in ±π), velocities in ±2, accelerations in ±5, a second velocity `v` and
/// acceleration `a` for the regressor `Y(q, q̇, v, a)`, and a torque in ±20 for the
/// forward dynamics.
#[derive(Debug, Clone)]
pub struct RandomState {
    /// Joint positions.
    pub q: DVector<f64>,
    /// Joint velocities.
    pub dq: DVector<f64>,
    /// Joint accelerations.
    pub ddq: DVector<f64>,
    /// The regressor's `v`.
    pub v: DVector<f64>,
    /// The regressor's `a`.
    pub a: DVector<f64>,
    /// A joint torque for the forward dynamics.
    pub tau_in: DVector<f64>,
}

/// The next random state of `chain` from `rng`.
pub fn random_state(chain: &Chain, rng: &mut Rng) -> RandomState {
    let n = chain.dof();
    let mut u = |s: f64| DVector::from_fn(n, |_, _| s * (2.0 * rng.uniform() - 1.0));
    let (mut q, dq, ddq, v, a, tau_in) = (u(1.0), u(2.0), u(5.0), u(2.0), u(5.0), u(20.0));
    for (qi, j) in q.iter_mut().zip(chain.joints()) {
        let (lo, hi) = (j.limits.lower, j.limits.upper);
        *qi = if lo.is_finite() && hi.is_finite() && hi > lo {
            lo + (hi - lo) * 0.5 * (*qi + 1.0)
        } else {
            std::f64::consts::PI * *qi
        };
    }
    RandomState {
        q,
        dq,
        ddq,
        v,
        a,
        tau_in,
    }
}

fn mat(m: &DMatrix<f64>) -> Value {
    json!((0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect::<Vec<_>>())
        .collect::<Vec<_>>())
}

fn vecj(v: &DVector<f64>) -> Value {
    json!(v.as_slice())
}

/// Every result of `chain` at `s`, by the names `check_pinocchio.py` reads; `None` when
/// the forward dynamics fail (M not positive definite).
pub fn state_json(chain: &Chain, s: &RandomState) -> Option<Value> {
    let (th, thb) = (chain.theta(), chain.theta_base());
    let (q, dq, ddq) = (&s.q, &s.dq, &s.ddq);
    let y = chain.regressor(q, dq, dq, ddq);
    let pose = chain.tip_pose(q);
    Some(json!({
        "q": vecj(q), "dq": vecj(dq), "ddq": vecj(ddq), "v": vecj(&s.v),
        "a": vecj(&s.a), "tau_in": vecj(&s.tau_in),
        "tau": vecj(&chain.inverse_dynamics(q, dq, ddq)),
        "m": mat(&chain.mass_matrix(q)), "c": mat(&chain.coriolis(q, dq)),
        "g": vecj(&chain.gravity_torque(q)),
        "cdq": vecj(&chain.bias(q, dq)),
        "y": mat(&y), "y_theta": vecj(&(&y * &th)),
        "ysl_theta": vecj(&(chain.regressor(q, dq, &s.v, &s.a) * &th)),
        "yp_theta": vecj(&(chain.momentum_regressor(q, &s.v) * &th)),
        "yc_theta": vecj(&(chain.coriolis_t_regressor(q, dq, &s.v) * &th)),
        "yg_theta": vecj(&(chain.gravity_regressor(q) * &th)),
        "yb_thetab": vecj(&(chain.base_regressor(q, dq, dq, ddq) * &thb)),
        "fd": vecj(&chain.forward_dynamics(q, dq, &s.tau_in)?),
        "tip_pos": pose.translation.as_slice(),
        "tip_rot": (0..3)
            .map(|r| pose.rotation.row(r).iter().copied().collect::<Vec<_>>())
            .collect::<Vec<_>>(),
        "jac": mat(&chain.tip_jacobian(q)),
    }))
}

/// One case of the check: `chain` loaded from `urdf` (a path the checker can read) between
/// `base` and `tip`, with `states` from [`state_json`].
pub fn case_json(
    name: &str,
    urdf: &str,
    base: &str,
    tip: &str,
    chain: &Chain,
    states: Vec<Value>,
) -> Value {
    json!({
        "name": name, "urdf": urdf, "base": base, "tip": tip,
        "joints": chain.joint_names(), "locked": chain.locked_joints(),
        "gravity": chain.gravity().as_slice(), "damping": vecj(&chain.damping()),
        "theta": vecj(&chain.theta()), "base_rank": chain.base_parameters().rank(),
        "states": states,
    })
}

//! Fixed-step plant integration.
//!
//! The control torque is held over each control step (zero-order hold, as a real drive
//! applies it); the external torque (human hand, wall) is physics, so it is re-evaluated at
//! every RK4 stage. A control step may be split into substeps for stiff contact.

use crate::model::{ArmDims, JVec, RobotModel};
use nalgebra::{DefaultAllocator, Dim};

/// Joint positions (rad) and velocities (rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmState<N: Dim>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    /// Joint positions q, rad.
    pub q: JVec<N>,
    /// Joint velocities q̇, rad/s.
    pub dq: JVec<N>,
}

impl<N: Dim> Copy for ArmState<N>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>,
    JVec<N>: Copy,
{
}

/// q̈ at `t`, `q`, `q̇` under the held control torque `tau` and the external torque
/// `ext(t, q, q̇)`: the derivative every RK4 stage evaluates.
fn acceleration<M, F>(
    model: &M,
    tau: &JVec<M::N>,
    ext: &F,
    t: f64,
    q: &JVec<M::N>,
    dq: &JVec<M::N>,
) -> JVec<M::N>
where
    M: RobotModel,
    DefaultAllocator: ArmDims<M::N, M::P>,
    F: Fn(f64, &JVec<M::N>, &JVec<M::N>) -> JVec<M::N>,
{
    model.forward_dynamics(q, dq, &(tau + ext(t, q, dq)))
}

/// One classical RK4 step of length `dt` from `x` at time `t`, with the control torque
/// `tau` held and the external torque `ext(t, q, q̇)` evaluated at each stage.
pub fn rk4_step<M, F>(
    model: &M,
    x: &ArmState<M::N>,
    t: f64,
    dt: f64,
    tau: &JVec<M::N>,
    ext: &F,
) -> ArmState<M::N>
where
    M: RobotModel,
    DefaultAllocator: ArmDims<M::N, M::P>,
    F: Fn(f64, &JVec<M::N>, &JVec<M::N>) -> JVec<M::N>,
{
    let a1 = acceleration(model, tau, ext, t, &x.q, &x.dq);
    rk4_step_from(model, x, t, dt, tau, ext, &a1)
}

/// [`rk4_step`] with its first stage's derivative `a1` already known (the `acceleration`
/// at `x`, `t`).
fn rk4_step_from<M, F>(
    model: &M,
    x: &ArmState<M::N>,
    t: f64,
    dt: f64,
    tau: &JVec<M::N>,
    ext: &F,
    a1: &JVec<M::N>,
) -> ArmState<M::N>
where
    M: RobotModel,
    DefaultAllocator: ArmDims<M::N, M::P>,
    F: Fn(f64, &JVec<M::N>, &JVec<M::N>) -> JVec<M::N>,
{
    let f = |t: f64, q: &JVec<M::N>, dq: &JVec<M::N>| acceleration(model, tau, ext, t, q, dq);
    let h2 = 0.5 * dt;
    let (q0, v0) = (&x.q, &x.dq);
    let (q2, v2) = (q0 + v0 * h2, v0 + a1 * h2);
    let a2 = f(t + h2, &q2, &v2);
    let (q3, v3) = (q0 + &v2 * h2, v0 + &a2 * h2);
    let a3 = f(t + h2, &q3, &v3);
    let (q4, v4) = (q0 + &v3 * dt, v0 + &a3 * dt);
    let a4 = f(t + dt, &q4, &v4);
    let s = dt / 6.0;
    ArmState {
        q: q0 + (v0 + v2 * 2.0 + v3 * 2.0 + v4) * s,
        dq: v0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * s,
    }
}

/// Advances `x` over one control step `dt` in `substeps` equal RK4 steps.
pub fn integrate<M, F>(
    model: &M,
    x: &ArmState<M::N>,
    t: f64,
    dt: f64,
    substeps: u32,
    tau: &JVec<M::N>,
    ext: &F,
) -> ArmState<M::N>
where
    M: RobotModel,
    DefaultAllocator: ArmDims<M::N, M::P>,
    F: Fn(f64, &JVec<M::N>, &JVec<M::N>) -> JVec<M::N>,
{
    let a0 = acceleration(model, tau, ext, t, &x.q, &x.dq);
    integrate_from(model, x, t, dt, substeps, tau, ext, &a0)
}

/// [`integrate`] with q̈ at the start (`x`, `t`) already known as `a0`, exactly as
/// [`RobotModel::forward_dynamics`] gives it under `tau + ext(t, q, q̇)`: the first RK4
/// stage takes it instead of computing it again. The result is bit for bit
/// [`integrate`]'s.
#[allow(clippy::too_many_arguments)]
pub fn integrate_from<M, F>(
    model: &M,
    x: &ArmState<M::N>,
    t: f64,
    dt: f64,
    substeps: u32,
    tau: &JVec<M::N>,
    ext: &F,
    a0: &JVec<M::N>,
) -> ArmState<M::N>
where
    M: RobotModel,
    DefaultAllocator: ArmDims<M::N, M::P>,
    F: Fn(f64, &JVec<M::N>, &JVec<M::N>) -> JVec<M::N>,
{
    let n = substeps.max(1);
    let h = dt / f64::from(n);
    let mut y = rk4_step_from(model, x, t, h, tau, ext, a0);
    for i in 1..n {
        y = rk4_step(model, &y, t + f64::from(i) * h, h, tau, ext);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::TwoLink;
    use nalgebra::Vector2;

    fn energy(arm: &TwoLink, x: &ArmState<nalgebra::U2>) -> f64 {
        0.5 * (x.dq.transpose() * arm.inertia(&x.q) * x.dq)[0]
    }

    #[test]
    fn free_arm_conserves_kinetic_energy() {
        // No gravity, no friction, no torque: ½ q̇ᵀ M q̇ is a constant of motion (needs P2).
        let arm = TwoLink::paper();
        let mut x = ArmState {
            q: Vector2::new(0.2, 1.0),
            dq: Vector2::new(1.5, -2.0),
        };
        let e0 = energy(&arm, &x);
        let zero = |_: f64, _: &Vector2<f64>, _: &Vector2<f64>| Vector2::zeros();
        for k in 0..10_000 {
            x = integrate(&arm, &x, k as f64 * 1e-3, 1e-3, 1, &Vector2::zeros(), &zero);
        }
        assert!(
            (energy(&arm, &x) - e0).abs() < 1e-8 * e0,
            "{} vs {e0}",
            energy(&arm, &x)
        );
    }

    #[test]
    fn rk4_is_fourth_order() {
        let arm = TwoLink::paper();
        let x0 = ArmState {
            q: Vector2::new(0.2, 1.0),
            dq: Vector2::new(1.5, -2.0),
        };
        let tau = Vector2::new(3.0, -1.0);
        let ext = |t: f64, q: &Vector2<f64>, _: &Vector2<f64>| Vector2::new(t.sin(), -q[0]);
        let run = |n: u32| integrate(&arm, &x0, 0.0, 0.5, n, &tau, &ext);
        let exact = run(4096);
        let e1 = (run(64).q - exact.q).norm();
        let e2 = (run(128).q - exact.q).norm();
        let order = (e1 / e2).log2();
        // Pre-asymptotic at coarse steps (4.5 at 16 vs 32 steps); at 64 vs 128 it is 4.3.
        assert!(order > 3.6 && order < 4.4, "observed order {order}");
    }

    #[test]
    fn integrating_from_a_known_first_stage_is_integrating() {
        // What Side::step hands over: q̈ from the model at the start, under τ + ext(t, q, q̇).
        let arm = TwoLink::paper();
        let x = ArmState {
            q: Vector2::new(0.3, -1.1),
            dq: Vector2::new(-0.7, 2.4),
        };
        let tau = Vector2::new(1.5, -0.25);
        let ext = |t: f64, q: &Vector2<f64>, dq: &Vector2<f64>| {
            Vector2::new((3.0 * t).sin() - q[1], 0.2 * dq[0] * q[0])
        };
        for (t, substeps) in [(0.0, 1), (0.731, 1), (2.5, 4)] {
            let a0 = arm.forward_dynamics(&x.q, &x.dq, &(tau + ext(t, &x.q, &x.dq)));
            let from = integrate_from(&arm, &x, t, 1e-3, substeps, &tau, &ext, &a0);
            let whole = integrate(&arm, &x, t, 1e-3, substeps, &tau, &ext);
            for (a, b) in from
                .q
                .iter()
                .chain(&from.dq)
                .zip(whole.q.iter().chain(&whole.dq))
            {
                assert_eq!(a.to_bits(), b.to_bits(), "t {t}, {substeps} substeps");
            }
        }
        // A wrong first stage shows.
        let wrong = integrate_from(&arm, &x, 0.0, 1e-3, 1, &tau, &ext, &Vector2::zeros());
        assert_ne!(wrong, integrate(&arm, &x, 0.0, 1e-3, 1, &tau, &ext));
    }

    #[test]
    fn friction_dissipates() {
        let arm = TwoLink::new(crate::model::TwoLinkParams {
            friction_nms_per_rad: [0.5, 0.5],
            ..Default::default()
        });
        let mut x = ArmState {
            q: Vector2::new(0.2, 1.0),
            dq: Vector2::new(1.5, -2.0),
        };
        let zero = |_: f64, _: &Vector2<f64>, _: &Vector2<f64>| Vector2::zeros();
        let mut e_prev = energy(&arm, &x);
        for k in 0..2000 {
            x = integrate(&arm, &x, k as f64 * 1e-3, 1e-3, 1, &Vector2::zeros(), &zero);
            let e = energy(&arm, &x);
            assert!(e <= e_prev + 1e-12);
            e_prev = e;
        }
    }
}

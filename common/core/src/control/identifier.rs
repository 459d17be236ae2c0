//! The identification pipeline shared by ACGT and CAC: the regressor (ideal or filtered),
//! its exact first-order-hold filters, and eq. (14)'s low-pass filters P and R.

use super::{Input, RegressorKind};
use crate::model::{ArmDims, JVec, PVec, Reg, RobotModel};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, U1};

/// Exact discretisation coefficients of `ż = −a z + u(t)` over a step `h`
/// with `u` linear between samples (first-order hold; also exact for a held `u`).
#[derive(Debug, Clone, Copy)]
struct Foh {
    decay: f64,
    held: f64,
    ramp: f64,
}

impl Foh {
    fn new(a: f64, h: f64) -> Self {
        let decay = (-a * h).exp();
        // φ1 = ∫0^h e^{−a(h−σ)} dσ, φ2 = ∫0^h e^{−a(h−σ)} σ/h dσ; expm1 keeps small a·h exact.
        let held = -(-a * h).exp_m1() / a;
        let ramp = (h - held) / (a * h);
        Self { decay, held, ramp }
    }

    fn step<R: Dim, C: Dim>(
        &self,
        z: &OMatrix<f64, R, C>,
        u0: &OMatrix<f64, R, C>,
        u1: &OMatrix<f64, R, C>,
    ) -> OMatrix<f64, R, C>
    where
        DefaultAllocator: Allocator<R, C>,
    {
        z * self.decay + u0 * self.held + (u1 - u0) * self.ramp
    }
}

/// Per-step data of the filtered regressor.
#[derive(Debug, Clone)]
struct FilterState<N: Dim, P: Dim>
where
    DefaultAllocator: ArmDims<N, P>,
{
    y1: Reg<N, P>,
    y2: Reg<N, P>,
    z1: Reg<N, P>,
    z2: Reg<N, P>,
    /// Filtered control torque (held over each step: exact).
    yf_tau: JVec<N>,
    /// Filtered external minus friction torque (first-order hold between samples).
    yf_ext: JVec<N>,
    ext: JVec<N>,
}

/// The identification pipeline shared by ACGT and CAC: it yields, at each step, a pair
/// (Y, y) with y = Yθ in the absence of noise, and keeps eq. (14)'s low-pass filters
/// P = μ∫e^{−η(t−σ)}YᵀY dσ and R = μ∫e^{−η(t−σ)}Yᵀy dσ, so z = Pθ̃ = R − Pθ̂.
#[derive(Debug, Clone)]
pub(super) struct Identifier<N: Dim, P: Dim>
where
    DefaultAllocator: ArmDims<N, P>,
{
    kind: RegressorKind,
    lambda_f: f64,
    foh_f: Foh,
    pr_decay: f64,
    pr_gain: f64,
    pub(super) p: OMatrix<f64, P, P>,
    pub(super) r: PVec<P>,
    filt: Option<FilterState<N, P>>,
    prev: Option<(JVec<N>, JVec<N>, JVec<N>)>,
}

/// What one observation gives the controllers: `YᵀY` and `Yᵀy` of the step's regressor
/// `Y` and torque `y` (the identifier's filters take the same products).
#[derive(Debug, Clone)]
pub(super) struct Observed<P: Dim>
where
    DefaultAllocator: Allocator<P, P> + Allocator<P>,
{
    /// `YᵀY`, P×P.
    pub yty: OMatrix<f64, P, P>,
    /// `Yᵀy`.
    pub ytau: PVec<P>,
}

impl<N: Dim, P: Dim> Identifier<N, P>
where
    DefaultAllocator: ArmDims<N, P>,
{
    pub(super) fn new(
        kind: RegressorKind,
        lambda_f: f64,
        mu: f64,
        eta: f64,
        dt: f64,
        _n: N,
        p: P,
    ) -> Self {
        let pr_decay = (-eta * dt).exp();
        Self {
            kind,
            lambda_f,
            foh_f: Foh::new(lambda_f, dt),
            pr_decay,
            pr_gain: -mu * (-eta * dt).exp_m1() / eta,
            p: OMatrix::zeros_generic(p, p),
            r: PVec::zeros_generic(p, U1),
            filt: None,
            prev: None,
        }
    }

    /// Newest (Y, y) pair. `tau_prev` is the control torque applied over the last step.
    pub(super) fn observe<M>(
        &mut self,
        model: &M,
        inp: &Input<'_, N>,
        tau_prev: Option<&JVec<N>>,
    ) -> Option<Observed<P>>
    where
        M: RobotModel<N = N, P = P>,
    {
        let d = model.friction();
        let pair = match self.kind {
            RegressorKind::Ideal => {
                // Y(q, q̇, q̇, q̈)θ = τ + τ_ext − D q̇ over the step that just ended.
                let pair = match (&self.prev, inp.ddq_prev, tau_prev) {
                    (Some((q, dq, ext)), Some(ddq), Some(tau)) => {
                        Some((model.regressor(q, dq, dq, ddq), tau + ext - d * dq))
                    }
                    _ => None,
                };
                self.prev = Some((inp.q.clone(), inp.dq.clone(), inp.tau_ext.clone()));
                pair
            }
            RegressorKind::Filtered => {
                let lf = self.lambda_f;
                let y1 = model.momentum_regressor(inp.q, inp.dq);
                let y2 = model.coriolis_t_regressor(inp.q, inp.dq);
                let ext = inp.tau_ext - d * inp.dq;
                let next = match (self.filt.take(), tau_prev) {
                    (Some(f), Some(tau)) => FilterState {
                        z1: self.foh_f.step(&f.z1, &f.y1, &y1),
                        z2: self.foh_f.step(&f.z2, &f.y2, &y2),
                        y1,
                        y2,
                        // ẏ = −λf y + λf u: the control torque is held, so this is exact.
                        yf_tau: f.yf_tau * self.foh_f.decay + tau * (lf * self.foh_f.held),
                        yf_ext: self.foh_f.step(&f.yf_ext, &(f.ext * lf), &(&ext * lf)),
                        ext,
                    },
                    // Z1(0) = Y1(0)/λf makes the filtered derivative of M q̇ start at zero,
                    // like the filtered torque (so y_f = Wθ holds from t = 0 even when the
                    // arm starts moving).
                    _ => {
                        let (n, p) = y1.shape_generic();
                        FilterState {
                            z1: &y1 / lf,
                            y1,
                            y2,
                            z2: OMatrix::zeros_generic(n, p),
                            yf_tau: JVec::zeros_generic(n, U1),
                            yf_ext: JVec::zeros_generic(n, U1),
                            ext,
                        }
                    }
                };
                let w = (&next.y1 - &next.z1 * lf + &next.z2) * lf;
                let y = &next.yf_tau + &next.yf_ext;
                self.filt = Some(next);
                Some((w, y))
            }
        };
        let (decay, gain) = (self.pr_decay, self.pr_gain);
        pair.map(|(y, tau)| {
            let (yty, ytau) = (y.tr_mul(&y), y.tr_mul(&tau));
            // P ← P·decay + YᵀY·gain, in place (the same operations, element by element).
            self.p.zip_apply(&yty, |a, b| *a = *a * decay + b * gain);
            self.r.zip_apply(&ytau, |a, b| *a = *a * decay + b * gain);
            Observed { yty, ytau }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn foh_is_exact_for_linear_input() {
        // ż = −a z + u0 + (u1−u0) t/h from z(0)=z0, closed form at t = h.
        let (a, h, z0, u0, u1) = (7.0_f64, 0.01_f64, 0.3_f64, 2.0_f64, -1.0_f64);
        let f = Foh::new(a, h);
        let m = nalgebra::Matrix1::new;
        let slope = (u1 - u0) / h;
        // Particular solution z_p(t) = c0 + c1 t with c1 = slope/a, c0 = (u0 − c1)/a.
        let c1 = slope / a;
        let c0 = (u0 - c1) / a;
        let exact = c0 + c1 * h + (z0 - c0) * (-a * h).exp();
        assert!((f.step(&m(z0), &m(u0), &m(u1))[0] - exact).abs() < 1e-14);
    }
}

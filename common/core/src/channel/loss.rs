//! Stage 2 of the pipeline ([`super::pipeline`]): loss ([`LossConfig`]), drawn once per
//! message leaving the rate limiter, after its delay draw (so the loss settings do not
//! shift the delays). Bernoulli losses are independent; a Gilbert–Elliott chain makes
//! them come in bursts.

use super::config::{LossConfig, LossKind};
use crate::rng::Rng;

#[derive(Debug)]
pub(super) enum LossModel {
    None,
    Bernoulli {
        p: f64,
    },
    GilbertElliott {
        p: f64,
        r: f64,
        loss_good: f64,
        loss_bad: f64,
        bad: bool,
    },
}

impl LossModel {
    /// The model `cfg` asks for; a Gilbert–Elliott chain keeps its state `bad` when it
    /// stays one.
    pub(super) fn new(l: &LossConfig, bad: bool) -> Self {
        match l.kind {
            LossKind::None => LossModel::None,
            LossKind::Bernoulli => LossModel::Bernoulli { p: l.p },
            LossKind::GilbertElliott => LossModel::GilbertElliott {
                p: l.p,
                r: l.r,
                loss_good: 1.0 - l.k,
                loss_bad: 1.0 - l.h,
                bad,
            },
        }
    }

    pub(super) fn is_bad(&self) -> bool {
        matches!(self, LossModel::GilbertElliott { bad: true, .. })
    }

    pub(super) fn is_lost(&mut self, rng: &mut Rng) -> bool {
        match self {
            LossModel::None => false,
            LossModel::Bernoulli { p } => rng.bernoulli(*p),
            LossModel::GilbertElliott {
                p,
                r,
                loss_good,
                loss_bad,
                bad,
            } => {
                // Two draws per message whatever happens (see `Rng`), netem's order: the
                // loss depends on the state the message finds, then the chain moves.
                let lost = rng.bernoulli(if *bad { *loss_bad } else { *loss_good });
                let flip = rng.bernoulli(if *bad { *r } else { *p });
                if flip {
                    *bad = !*bad;
                }
                lost
            }
        }
    }
}

//! The research output: `teleop paper` ([`paper`], with the [`outage`] and [`baselines`]
//! studies) and `teleop sweep` ([`sweep`]), run in parallel by [`jobs`] on the
//! [`shipped`] scenarios.

pub mod baselines;
pub mod jobs;
pub mod outage;
pub mod paper;
pub mod rows;
pub mod shipped;
pub mod sweep;

//! The network impairment model, one direction at a time: pure, seeded, in simulated time.
//!
//! Both the in-process simulator and the `teleop-channel-emulator` process drive an
//! [`Impairment`] per direction (`channel.to_slave`, `channel.to_master`). Nothing here
//! reads a clock: every call takes `now_ns`, integer nanoseconds since the run's common
//! start, and every random draw comes from [`crate::rng::Rng`] streams derived from the
//! seed, so a seed reproduces the exact delivery sequence.
//!
//! - [`config`]: the settings of one direction and their validation;
//! - [`trace`]: delay traces read from CSV;
//! - [`pipeline`]: the impairment itself, driving the stages below in order ([`Impairment`]);
//! - [`rate`]: the rate limiter, which decides whether and when a message departs;
//! - [`loss`]: the loss models (Bernoulli, Gilbert–Elliott);
//! - [`delay`]: delay and jitter, and the bounds on the delay;
//! - [`queue`]: the messages on their way and the delivery queue (ordering);
//! - [`schedule`]: changes during a run (`[[channel.schedule]]`, live changes) and outages;
//! - [`network`]: both directions of a run with their changes and bounds ([`Network`]).

pub mod config;
pub mod delay;
pub mod loss;
pub mod network;
pub mod pipeline;
pub mod queue;
pub mod rate;
pub mod schedule;
pub mod trace;

pub use config::*;
pub use network::{Network, NetworkError};
pub use pipeline::{ChannelStats, DelayStats, Delivery, Impairment, Segment};
pub use trace::DelayTrace;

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
//! - [`pipeline`]: the impairment itself (rate limiter, loss, delay, order, delivery);
//! - [`schedule`]: changes during a run (`[[channel.schedule]]`, live changes) and outages;
//! - [`network`]: both directions of a run with their changes and bounds ([`Network`]).

pub mod config;
pub mod network;
pub mod pipeline;
pub mod schedule;
pub mod trace;

pub use config::*;
pub use network::{Network, NetworkError};
pub use pipeline::{ChannelStats, DelayStats, Delivery, Impairment, Segment};
pub use trace::DelayTrace;

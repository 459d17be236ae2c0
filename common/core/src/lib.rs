//! teleop-common: the pure, synchronous core of teleop.
//!
//! Nothing here reads a clock, spawns a task or touches the network: time is always an
//! argument. The async processes (`teleop-master`, `teleop-slave`,
//! `teleop-channel-emulator`) and the in-process simulator (`teleop sim`) are thin shells
//! around the same per-tick function, [`side::Side::step`].
//!
//! - [`model`]: the robot-model trait and the paper's two-link arm (Table I, eq. 51 with the
//!   Christoffel-form Coriolis matrix), regressor `Y(q, q̇, v, a)`.
//! - [`plant`]: fixed-step RK4 integration with the torque held over the step.
//! - [`world`]: the human operator model (master) and the wall with its force sensor (slave).
//! - [`control`]: ACGT (eq. 10, 14–16, 41–42), AC (Nuño 2010), CAC, P+d;
//!   [`passivity`]: wave variables and the passivity observer; [`controller`]: the
//!   `Controller` trait they all implement, and the one registration of them.
//! - [`rng`]: the seeded random generator every random draw comes from.
//! - [`channel`]: the network impairment model (delay, jitter, rate limit, loss, order).
//! - [`scenario`]: typed TOML scenarios with `--set key=value` overrides.
//! - [`log`]: CSV recording; [`metrics`]: settle times and parameter errors.
//! - [`side`]: the per-tick step of one side; [`summary`]: a run's summary and the rule
//!   for its valid part; [`sim`]: the in-process run of both sides.
//! - [`lookahead`]: the emulator's lockstep state, running the sides ahead by the bound.
//! - [`stats`]: bounded-memory histograms (delays, loop timing).
//! - [`codec`]: the versioned wire format; [`keys`]: every Zenoh key expression.
//! - [`admit`]: what a receiver accepts (content rules that hold without authentication).
//! - [`who`]: who is who: the sides, the participants, the channel's directions.
//! - [`robot`]: rigid-body dynamics of a serial chain loaded from URDF (Newton–Euler,
//!   composite rigid bodies, Christoffel `C`, regressors and base parameters).

pub mod admit;
pub mod arm;
pub mod channel;
pub mod codec;
pub mod control;
pub mod controller;
pub mod gain;
pub mod keys;
pub mod linalg;
pub mod log;
pub mod lookahead;
pub mod metrics;
pub mod mmt;
pub mod model;
pub mod msg;
pub mod passivity;
pub mod plant;
pub mod rng;
pub mod robot;
pub mod safe;
pub mod scenario;
pub mod side;
pub mod sim;
pub mod stats;
pub mod summary;
pub mod who;
pub mod world;

//! The shipped scenario files the studies run, embedded at build time so `teleop paper`
//! and the benches reproduce the same runs from any working directory
//! (`teleop sim --scenario deploy/scenarios/...` runs the same files from disk).

/// `paper-free.toml`: free motion, 0.5 s delay each way (Figs 1–4).
pub const FREE: &str = include_str!("../../scenarios/paper-free.toml");
/// `paper-contact.toml`: wall contact, no delay (Figs 6–12).
pub const CONTACT: &str = include_str!("../../scenarios/paper-contact.toml");
/// `paper-contact-delay.toml`: wall contact, 0.5 s delay each way (Fig. 13).
pub const CONTACT_DELAY: &str = include_str!("../../scenarios/paper-contact-delay.toml");
/// `contact-twice.toml`: the wall pressed twice, 2 s delay each way.
pub const CONTACT_TWICE: &str = include_str!("../../scenarios/contact-twice.toml");
/// `outage.toml`: free motion through a delay step and an outage.
pub const OUTAGE: &str = include_str!("../../scenarios/outage.toml");
/// `outage-contact.toml`: the same against the wall.
pub const OUTAGE_CONTACT: &str = include_str!("../../scenarios/outage-contact.toml");

//! What teleop writes for people and tools: figures ([`plot`], [`figures`]), the Foxglove
//! topics of a run ([`feed`]), MCAP files ([`mcap`]) and the console summaries
//! ([`summary`]).

pub mod feed;
pub mod figures;
pub mod mcap;
pub mod plot;
pub mod summary;

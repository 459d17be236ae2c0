//! Transport settings every Zenoh configuration of ours carries, whether a process builds
//! it ([`crate::session`]) or a kit writes it to a file ([`crate::security`]).

/// Batches the transmission queue of our `RealTime` priority holds (the stock default is
/// 2, the most Zenoh allows is 16). An express put takes one batch; with 2, a tx task that
/// is not scheduled for a millisecond (a preempted virtual CPU) made the 1 kHz publishers
/// drop samples (`CongestionControl::Drop` waits at most `wait_before_drop`, 1 ms): 19 and
/// 10 of 6000 in a 6 s run, measured. With 16, none in 10 runs. Local to each process:
/// nothing on the wire changes.
pub const TX_QUEUE_REAL_TIME: usize = 16;

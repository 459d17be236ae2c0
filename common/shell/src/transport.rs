//! Transport settings every Zenoh configuration of ours carries, whether a process builds
//! it ([`crate::session`]) or a kit writes it to a file ([`crate::security`]).

/// Batches the transmission queue of our `RealTime` priority holds (the stock default is
/// 2, the most Zenoh allows is 16). An express put takes one batch; with 2, a tx task that
/// is not scheduled for a millisecond (a preempted virtual CPU) made the 1 kHz publishers
/// drop samples (`CongestionControl::Drop` waits at most `wait_before_drop`, 1 ms): 19 and
/// 10 of 6000 in a 6 s run, measured. With 16, none in 10 runs. Local to each process:
/// nothing on the wire changes.
pub const TX_QUEUE_REAL_TIME: usize = 16;

/// `connect.retry` of every configuration of ours: reconnect fast when the peer comes
/// back, and try again 1, 3, 7 ms after a first refusal, so a side started a moment before
/// its emulator listens joins within milliseconds.
pub fn connect_retry() -> serde_json::Value {
    serde_json::json!({ "period_init_ms": 1, "period_max_ms": 500, "period_increase_factor": 2 })
}

/// The Zenoh transport a run's kit writes into every configuration of it.
#[derive(clap::ValueEnum, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Transport {
    /// Zenoh's stock transport (QoS on), which stock clients and `zenohd` speak too.
    #[default]
    Stock,
    /// Zenoh's low-latency transport (`transport.unicast.lowlatency`, QoS off): a put is
    /// written to the link from the putting thread instead of waking a transmission task,
    /// which shortens every hop of a lockstep exchange. Every end of a link must say the
    /// same (a link whose ends disagree loses the stream silently), and writes block the
    /// putting thread, so only lockstep runs, whose every message is waited for anyway,
    /// use it.
    #[value(name = "lowlatency")]
    LowLatency,
}

impl Transport {
    /// The option's value naming it (`--transport NAME`).
    pub fn name(self) -> &'static str {
        match self {
            Transport::Stock => "stock",
            Transport::LowLatency => "lowlatency",
        }
    }

    /// What the kit adds under `transport.unicast`, if anything.
    pub fn unicast(self) -> Option<serde_json::Value> {
        match self {
            Transport::Stock => None,
            Transport::LowLatency => Some(serde_json::json!({
                "lowlatency": true,
                "qos": { "enabled": false },
            })),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Transport;
    use clap::ValueEnum;

    #[test]
    fn each_name_is_the_options_value() {
        for t in Transport::value_variants() {
            let v = t.to_possible_value().expect("a value");
            assert_eq!(v.get_name(), t.name());
        }
    }
}

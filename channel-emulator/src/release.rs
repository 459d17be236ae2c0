//! What the emulator sends out: each delivery at its time ([`Emulator::release`]), each
//! side's bound of its incoming direction ([`Emulator::send_bounds`]), and the counts and
//! lateness of what went out ([`Emulator::release_stats`]). The realtime loop calls them;
//! the lockstep loop sends its deliveries in batches ([`crate::lockstep`]).

use super::*;

impl Emulator {
    /// Realtime: sends each side the bound of its incoming channel when it changed, or
    /// both when `repeat`; returns whether it sent anything.
    pub(crate) fn send_bounds(&mut self, now: u64, repeat: bool) -> bool {
        let updates = self.la.net.bound_updates(now);
        let current = self.la.net.bounds();
        let dt_ns = self.cfg.run.scenario.dt_ns().max(1);
        let mut sent = false;
        for (i, p) in [(0, &self.to_slave), (1, &self.to_master)] {
            let b = if repeat { current[i] } else { updates[i] };
            // A bound holds from the tick of the change that made it (a trace's step: now).
            if let Some((bound_s, from_ns)) = b {
                let k = from_ns / dt_ns;
                let t_s = (k * dt_ns) as f64 / 1e9;
                if let Err(e) = put(p, codec::encode_bound(&Bound { k, t_s, bound_s })) {
                    tracing::debug!(error = %e, "cannot send a bound");
                }
                sent = true;
            }
        }
        sent
    }

    /// Publishes everything due at `now` (ns since the epoch).
    pub(crate) fn release(&mut self, now: u64, out: &mut Vec<Delivered<StateSample>>) {
        for dir in 0..2 {
            out.clear();
            let (ch, p) = if dir == 0 {
                (&mut self.la.net.to_slave, &self.to_slave)
            } else {
                (&mut self.la.net.to_master, &self.to_master)
            };
            ch.poll(now, out);
            if out.is_empty() {
                continue;
            }
            // Released into a link with no subscriber known behind it (a router gone, the
            // side gone): counted apart, not taken for a delivery.
            let matched = self.subscribed[dir].load(Ordering::Relaxed);
            self.released[dir].0 += out.len() as u64;
            if matched {
                self.released[dir].1 += out.len() as u64;
            }
            let at = self.clock.since_ns(self.epoch_unix_ns);
            for d in out.iter() {
                self.lateness[dir].record_ns(at.saturating_sub(d.deliver_ns));
            }
            // What is due at once (one sample as a rule; a pile-up after this process was
            // stalled) goes as few messages as possible: runs of consecutive samples as
            // realtime `States` batches, so a burst does not overflow the receivers' queues.
            self.burst.clear();
            self.burst.extend(out.iter().map(|d| d.payload));
            for part in teleop_shell::burst::runs(&self.burst) {
                // Samples were judged (joint count included) when they came in: they encode.
                let sent = teleop_shell::burst::encode(part)
                    .map_err(|e| ShellError::Internal(e.to_string()))
                    .and_then(|b| put(p, b));
                if let Err(e) = sent {
                    tracing::debug!(error = %e, "cannot forward");
                }
                if part.len() > 1 {
                    self.release_batches[dir] += 1;
                }
            }
        }
    }

    /// Release timing and counts of direction `dir` (0: to slave).
    pub(crate) fn release_stats(&self, dir: usize) -> ReleaseStats {
        let realtime = self.cfg.run.clock == ClockKind::Realtime;
        ReleaseStats {
            realtime_priority: self.realtime_priority,
            lateness_us: self.lateness[dir].quantiles_us(),
            released: realtime.then_some(self.released[dir].0),
            matched: realtime.then_some(self.released[dir].1),
            batches: self.release_batches[dir],
        }
    }
}

//! Realtime: samples stamped on arrival ([`teleop_shell::ingress`]) go into the channel,
//! and a release loop on this OS thread (sleep, then spin) publishes every delivery at its
//! time; each side is sent the bound of its incoming direction when it changes and every
//! [`BOUND_REPEAT`].

use super::*;

impl Emulator {
    pub(crate) fn realtime(&mut self) -> Result<(), ShellError> {
        let scn = &self.cfg.run.scenario;
        let end_ns = scn.steps().saturating_mul(scn.dt_ns());
        let epoch = self.epoch_unix_ns;
        let mut out = Vec::new();
        let mut progress = Progress::new(Participant::Emulator.as_str(), scn.steps(), scn.dt_s);
        let dt_ns = scn.dt_ns().max(1);
        for inlet in &self.inlets {
            inlet.set_epoch(epoch);
            inlet.wake(std::thread::current());
        }
        let _awake = self
            .cfg
            .run
            .keep_cpus_awake
            .then(teleop_shell::clock::KeepAwake::start)
            .flatten();
        let priority =
            teleop_shell::clock::try_realtime_priority(teleop_shell::clock::LOOP_PRIORITY);
        match &priority {
            Ok(()) => tracing::info!("release loop on SCHED_FIFO"),
            Err(e) => tracing::info!(reason = %e, "release loop at normal priority"),
        }
        self.realtime_priority = priority.is_ok();
        let mut bounds_sent_at = Instant::now();
        let mut status_at = Instant::now();
        loop {
            if self.shutdown.is_requested() {
                // The sides integrate on (safe behaviour) and may get a new emulator.
                self.interrupted = true;
                break;
            }
            let now = self.clock.since_ns(epoch);
            if now >= end_ns {
                break;
            }
            // A live change applies at the next tick.
            self.serve_queries(now / dt_ns + 1);
            // Changes apply as the samples they concern arrive (`take_arrivals`).
            self.take_arrivals(epoch);
            // (A trace's steps are seen within one wake-up, at most `SLICE`.)
            if self.send_bounds(now, bounds_sent_at.elapsed() >= BOUND_REPEAT) {
                bounds_sent_at = Instant::now();
            }
            self.release(now, &mut out);
            progress.tick(now / dt_ns);
            if status_at.elapsed() >= STATUS_EVERY {
                status_at = Instant::now();
                self.publish_status(now / dt_ns, false);
            }
            let next = [
                self.la.net.to_slave.next_event_ns(),
                self.la.net.to_master.next_event_ns(),
            ]
            .into_iter()
            .flatten()
            .min();
            let target = next.unwrap_or(now + 10_000_000).min(end_ns);
            let wait = Duration::from_nanos(target.saturating_sub(self.clock.since_ns(epoch)));
            if wait > SPIN_MARGIN {
                // Sleep until an arrival unparks us (to push it, then re-plan) or it is time.
                std::thread::park_timeout((wait - SPIN_MARGIN).min(SLICE));
                continue;
            }
            // Spin to the delivery time, still taking arrivals as they come.
            while self.clock.since_ns(epoch) < target {
                if !self.take_arrivals(epoch) {
                    std::hint::spin_loop();
                }
            }
        }
        // Changes due in a direction no sample came through after their tick (a side gone)
        // still apply, so the record is whole.
        self.la
            .net
            .apply_due(self.clock.since_ns(epoch).min(end_ns.saturating_sub(1)));
        Ok(())
    }

    /// Pushes every sample the inlets admitted into the channel; `false` if there was none.
    /// Only samples newer than every one before pass an inlet, so this is bounded by the
    /// run's steps, not by the traffic.
    pub(crate) fn take_arrivals(&mut self, epoch: u64) -> bool {
        let mut any = false;
        for i in 0..2 {
            while let Some(a) = self.inlets[i].take() {
                any = true;
                let at = a.at_unix_ns.saturating_sub(epoch);
                self.rx_from[i].accepted += 1;
                self.arrivals[i].push(a.sample.seq, a.at_unix_ns);
                // The changes due by the sample's own time apply to its direction first:
                // a change at tick K concerns the samples stamped K·dt on, as in `teleop
                // sim`, however late they arrive.
                let origin = ((a.sample.t_s * 1e9).max(0.0) as u64).min(at);
                let d = Role::of_index(i).outgoing();
                self.la.net.apply_due_to(origin, d);
                self.la
                    .net
                    .direction_mut(d)
                    .push_from(at, origin, a.sample.seq, a.sample);
            }
        }
        any
    }
}

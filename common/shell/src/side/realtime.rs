//! Realtime: the side loop on its own 1 kHz clock.

use super::e2e::E2e;
use super::outbox::Outbox;
use super::step_loop::SideLoop;
use crate::deadlines::Deadlines;
use crate::progress::Progress;
use crate::ShellError;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use teleop_common::side::Reception;

impl SideLoop {
    pub(super) fn realtime(&mut self) -> Result<(), ShellError> {
        let scn = &self.cfg.run.scenario;
        let steps = scn.steps();
        let dt_ns = scn.dt_ns();
        let epoch = self.epoch();
        let Some(inlet) = self.inlet.clone() else {
            return Err(ShellError::Internal(
                "a realtime side without an inlet".into(),
            ));
        };
        let mut progress = Progress::new(self.name(), steps, scn.dt_s);
        let mut e2e = E2e::default();
        let mut deadlines = Deadlines::new(dt_ns);
        let mut stop = None;
        let mut outbox = Outbox::start(self.publisher.clone())?;
        let _awake = self
            .cfg
            .run
            .keep_cpus_awake
            .then(crate::clock::KeepAwake::start)
            .flatten();
        let priority = crate::clock::try_realtime_priority(crate::clock::LOOP_PRIORITY);
        match &priority {
            Ok(()) => tracing::info!("control loop on SCHED_FIFO"),
            Err(e) => tracing::info!(reason = %e, "control loop at normal priority"),
        }
        while self.side.step_index() < steps {
            let k = self.side.step_index();
            let deadline_ns = epoch.saturating_add(k.saturating_mul(dt_ns));
            let deadline = self.clock.instant_of(deadline_ns);
            // Long waits (before the epoch) in slices, so a signal is seen.
            loop {
                if self.shutdown.is_requested() {
                    self.interrupted = true;
                    break;
                }
                let left = deadline.saturating_duration_since(Instant::now());
                if left <= Duration::from_millis(30) {
                    break;
                }
                std::thread::sleep(left - Duration::from_millis(25));
            }
            if self.interrupted {
                break;
            }
            let start = self.clock.sleep_until(deadline);
            let t = self.side.time();
            if deadlines.started(deadline_ns, self.clock.unix_ns_of(start), t) {
                tracing::debug!(k, "missed deadline");
            }
            // Our sample first: it is the one the peer waits for.
            let put_at = Instant::now();
            outbox.send(self.side.sample());
            deadlines.published(put_at.elapsed().as_nanos() as u64);
            // Bounded work whatever arrived: one stop flag, at most one sample.
            if let Some(r) = self.control.stop() {
                stop = Some(r);
                break;
            }
            // The emulator's bounds (a handful per change at most, bounded per tick).
            for _ in 0..4 {
                let Some(b) = inlet.take_bound() else { break };
                self.side.incoming_bound(t, b.bound_s);
                e2e.phase(b.t_s, b.bound_s);
            }
            if let Some(a) = inlet.take() {
                let since_ns = a.at_unix_ns.saturating_sub(epoch);
                let was_safe = self.side.in_safe();
                if self.side.receive_at(&a.sample, since_ns as f64 / 1e9) == Reception::Accepted {
                    let sample_ns = (a.sample.t_s * 1e9).max(0.0) as u64;
                    e2e.record(a.sample.t_s, since_ns.saturating_sub(sample_ns));
                    if was_safe && !self.side.in_safe() {
                        tracing::info!(t, "remote samples are back");
                    }
                }
            }
            let was_safe = self.side.in_safe();
            self.side.step();
            if self.side.in_safe() && !was_safe {
                tracing::warn!(
                    t,
                    "remote sample too old: safe behaviour (e = ė = 0) until fresh samples return"
                );
            }
            self.log_row(false);
            tracing::trace!(k, "step");
            deadlines.took(start.elapsed().as_nanos() as u64);
            progress.tick(self.side.step_index());
            if self.shutdown.is_requested() {
                self.interrupted = true;
                break;
            }
        }
        let superseded = outbox.superseded;
        let errors = outbox.errors.load(Ordering::Relaxed);
        let (batches, batched) = (outbox.batches.clone(), outbox.batched.clone());
        let put_time = outbox.finish();
        self.link.send_superseded += superseded;
        self.link.send_batches += batches.load(Ordering::Relaxed);
        self.link.send_batched += batched.load(Ordering::Relaxed);
        self.link.put_errors += errors;
        let mut stats = deadlines.stats(priority.is_ok());
        stats.put_us = put_time.quantiles_us();
        self.loop_stats = Some(stats);
        self.e2e = Some(e2e);
        match stop {
            Some(r) => self.stopped(r),
            None => Ok(()),
        }
    }
}

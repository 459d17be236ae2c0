//! Lockstep: the side loop driven by the emulator's step orders, answered with its samples.

use super::step_loop::SideLoop;
use super::{LOCKSTEP_SPIN, SLICE};
use crate::progress::Progress;
use crate::protocol::{count_rejection, LOCKSTEP_RESEND};
use crate::report::LockstepTime;
use crate::session::{self, put, Event};
use crate::ShellError;
use std::collections::VecDeque;
use std::sync::mpsc::RecvTimeoutError;
use std::time::Instant;
use teleop_common::codec::{self, Message};
use teleop_common::lookahead::{Intake, Taken};
use teleop_common::msg::StateSample;
use teleop_common::who::Participant;

impl SideLoop {
    /// Lockstep: sends `samples` (consecutive) as [`codec::States`] messages, saying how
    /// many step-order messages this side has taken.
    fn publish_samples(
        &self,
        samples: &[StateSample],
        orders: u64,
        time: &mut LockstepTime,
    ) -> Result<(), ShellError> {
        let (layout, joints) = (self.side.layout(), self.side.joints());
        for chunk in samples.chunks(codec::max_samples(layout, joints)) {
            let t0 = Instant::now();
            let m = codec::States {
                first: chunk[0].seq,
                t_s: chunk[0].t_s,
                layout,
                joints,
                orders,
                samples: chunk.to_vec(),
            };
            let b = codec::encode_states(&m).map_err(|e| ShellError::Internal(e.to_string()))?;
            let t1 = LockstepTime::lap(&mut time.encode_s, t0);
            put(&self.publisher, b)?;
            LockstepTime::lap(&mut time.put_s, t1);
            time.messages_out += 1;
        }
        Ok(())
    }

    /// Takes one message from the emulator: a step order is run (its ticks stepped and
    /// logged, their samples added to `unacked`); anything else is counted. Whether ticks
    /// were run. `t1` is when the message was taken.
    fn run_order(
        &mut self,
        bytes: &[u8],
        intake: &mut Intake,
        unacked: &mut Vec<StateSample>,
        time: &mut LockstepTime,
        t1: Instant,
    ) -> bool {
        time.messages_in += 1;
        let decoded = codec::decode(bytes);
        let t2 = LockstepTime::lap(&mut time.decode_s, t1);
        let m = match decoded {
            Ok(Message::Steps(m)) => m,
            Ok(_) => {
                self.link.wrong_kind += 1;
                return false;
            }
            Err(e) => {
                count_rejection(self.side.rx_mut(), &e);
                return false;
            }
        };
        let received = m.received;
        let taken = intake.take(m, self.side.step_index());
        let t3 = LockstepTime::lap(&mut time.decode_s, t2);
        let ticks = match taken {
            Taken::Run(ticks) => ticks,
            Taken::Copy | Taken::Gap | Taken::WrongTick => {
                self.link.unexpected_steps += 1;
                return false;
            }
        };
        unacked.retain(|s| s.seq >= received);
        for (_, bound, deliveries) in ticks.iter() {
            if let Some(b) = bound {
                self.side.incoming_bound(self.side.time(), b);
            }
            for (_, d) in deliveries {
                self.side.receive(d);
            }
            self.side.step();
            self.log_row(true);
            unacked.push(self.side.sample());
        }
        LockstepTime::lap(&mut time.work_s, t3);
        if ticks.is_empty() {
            return false;
        }
        tracing::trace!(k = ticks.first(), ticks = ticks.len(), "steps");
        true
    }

    pub(super) fn lockstep(&mut self) -> Result<(), ShellError> {
        let steps = self.cfg.run.scenario.steps();
        let mut progress = Progress::new(self.name(), steps, self.cfg.run.scenario.dt_s);
        let mut intake = Intake::default();
        let mut time = LockstepTime::default();
        // Samples the emulator has not said it has (sent again after a silence); each batch
        // of ticks run adds its samples, sent at once.
        let mut unacked: Vec<StateSample> = vec![self.side.sample()];
        self.publish_samples(&unacked, 0, &mut time)?;
        let mut last = Instant::now();
        let mut resent_at = Instant::now();
        // Events taken before the loop, then any the loop looked at and left for later.
        let mut pending: VecDeque<Event> = std::mem::take(&mut self.pending).into();
        let result = loop {
            if self.side.step_index() >= steps {
                break Ok(());
            }
            if self.shutdown.is_requested() {
                self.interrupted = true;
                break Ok(());
            }
            if let Some(r) = self.control.stop() {
                break self.stopped(r);
            }
            let t0 = Instant::now();
            let next = pending
                .pop_front()
                .map(Ok)
                .unwrap_or_else(|| session::recv_spinning(&self.events.rx, LOCKSTEP_SPIN, SLICE));
            let t1 = LockstepTime::lap(&mut time.wait_s, t0);
            let ev = match next {
                Ok(e) => e,
                Err(RecvTimeoutError::Timeout) => {
                    if last.elapsed() > self.cfg.run.stall_timeout {
                        break Err(ShellError::Timeout(format!(
                            "no step order for {:?} at step {}: the emulator is gone or stalled",
                            self.cfg.run.stall_timeout,
                            self.side.step_index()
                        )));
                    }
                    if last.elapsed() > LOCKSTEP_RESEND && resent_at.elapsed() > LOCKSTEP_RESEND {
                        if let Err(e) = self.publish_samples(&unacked, intake.orders(), &mut time) {
                            break Err(e);
                        }
                        self.link.resent += 1;
                        resent_at = Instant::now();
                    }
                    continue;
                }
                Err(RecvTimeoutError::Disconnected) => {
                    break Err(ShellError::Internal("event queue closed".into()))
                }
            };
            let bytes = match ev {
                Event::Data { bytes, .. } => bytes,
                Event::Presence(Participant::Emulator, false) => {
                    // Nothing can drive the run any more: end now, not at the stall timeout.
                    break Err(ShellError::Lost(format!(
                        "{} at step {}",
                        session::departure_cause(&self.session, "the emulator", self.had_router),
                        self.side.step_index()
                    )));
                }
                Event::Presence(..) => continue,
            };
            let fresh = self.side.step_index() + 1;
            if !self.run_order(&bytes, &mut intake, &mut unacked, &mut time, t1) {
                continue;
            }
            // Orders that came while this one ran are run before the samples go out, so
            // their samples travel together: the emulator, which issues as soon as a side's
            // samples free ticks, would otherwise answer each small message with a small
            // order of its own, and the run would keep two rounds where one does.
            while self.side.step_index() < steps {
                let ev = match pending.pop_front() {
                    Some(e) => e,
                    None => match self.events.rx.try_recv() {
                        Ok(e) => e,
                        Err(_) => break,
                    },
                };
                match ev {
                    Event::Data { bytes, .. } => {
                        self.run_order(
                            &bytes,
                            &mut intake,
                            &mut unacked,
                            &mut time,
                            Instant::now(),
                        );
                    }
                    other => {
                        pending.push_front(other);
                        break;
                    }
                }
            }
            // The samples of the ticks run since `fresh` − 1 (the acknowledgements of the
            // orders may have dropped older ones from the front).
            let from = unacked.partition_point(|s| s.seq < fresh);
            if let Err(e) = self.publish_samples(&unacked[from..], intake.orders(), &mut time) {
                break Err(e);
            }
            last = Instant::now();
            progress.tick(self.side.step_index());
            // A restarted emulator asks: a lockstep run under way cannot resume.
            if let Ok(mut i) = self.info.lock() {
                i.seq = self.side.step_index();
            }
        };
        self.lockstep_time = Some(time);
        result
    }
}

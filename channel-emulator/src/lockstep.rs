//! Lockstep (`--clock sim`): the emulator drives the run through [`Lookahead`], issuing
//! each side every tick the channel's smallest delay allows, packed into `Steps`
//! messages, and taking the sides' `States` answers in order. The logs equal `teleop sim`'s.

use super::*;

impl Emulator {
    pub(crate) fn next_event_spinning(
        &mut self,
        spin: Duration,
        timeout: Duration,
    ) -> Result<Option<Event>, ShellError> {
        if !self.pending.is_empty() {
            return Ok(Some(self.pending.remove(0)));
        }
        match session::recv_spinning(&self.events.rx, spin, timeout) {
            Ok(e) => Ok(Some(e)),
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => {
                Err(ShellError::Internal("event queue closed".into()))
            }
        }
    }

    pub(crate) fn lockstep(&mut self) -> Result<(), ShellError> {
        let scn = self.cfg.run.scenario.clone();
        let joints = scn.joints()?;
        let steps = scn.steps();
        let mut progress = Progress::new(Participant::Emulator.as_str(), steps, scn.dt_s);
        let mut last = Instant::now();
        let mut resent_at = Instant::now();
        // Per side: the messages sent and not yet taken (order, bytes), to send again
        // after a silence (see `LOCKSTEP_RESEND`), and the next order number.
        let mut unacked: [VecDeque<(u64, Vec<u8>)>; 2] = [VecDeque::new(), VecDeque::new()];
        let mut next_order = [0u64; 2];
        // Past the last tick the sides answer with sample `steps`: wait for both, so the
        // last step orders are known to have arrived before this session closes.
        let mut done = [false; 2];
        let mut finished_at: Option<Instant> = None;
        let mut orders = lookahead::Ticks::default();
        loop {
            if self.la.all_issued() {
                if done == [true, true] {
                    break;
                }
                let at = *finished_at.get_or_insert_with(Instant::now);
                if at.elapsed() > Duration::from_secs(5) {
                    tracing::warn!("the sides did not confirm the last step");
                    break;
                }
            }
            if self.shutdown.is_requested() {
                self.interrupted = true;
                self.stop(StopReason::Interrupted);
                return Ok(());
            }
            // A live change applies at the first tick nothing has been issued or pushed for.
            self.serve_queries(self.la.live_tick());
            let t0 = Instant::now();
            let next = self.next_event_spinning(teleop_shell::side::LOCKSTEP_SPIN, SLICE)?;
            let t1 = LockstepTime::lap(&mut self.lockstep_time.wait_s, t0);
            let Some(ev) = next else {
                if last.elapsed() > self.cfg.run.stall_timeout {
                    return Err(ShellError::Timeout(format!(
                        "no sample for {:?} at tick {} (master) / {} (slave): a side is gone or stalled",
                        self.cfg.run.stall_timeout,
                        self.la.pushed(0),
                        self.la.pushed(1)
                    )));
                }
                if last.elapsed() > LOCKSTEP_RESEND && resent_at.elapsed() > LOCKSTEP_RESEND {
                    // Whoever we still wait for may have lost a step order.
                    for (i, sent) in unacked.iter().enumerate() {
                        if done[i] || sent.is_empty() {
                            continue;
                        }
                        let p = if i == 0 {
                            &self.to_master
                        } else {
                            &self.to_slave
                        };
                        for (_, m) in sent {
                            put(p, m.clone())?;
                            self.lockstep_time.messages_out += 1;
                        }
                        self.link.resent += 1;
                    }
                    resent_at = Instant::now();
                }
                continue;
            };
            match ev {
                Event::Data { from, bytes, .. } => {
                    let Some(i) = from.role().map(Role::index) else {
                        continue;
                    };
                    self.lockstep_time.messages_in += 1;
                    let decoded = codec::decode(&bytes);
                    let t2 = LockstepTime::lap(&mut self.lockstep_time.decode_s, t1);
                    let batch = match decoded {
                        Ok(Message::States(b)) if b.layout == scn.controller.kind.layout() => b,
                        Ok(Message::States(b)) => {
                            self.rx_from[i].wrong_layout += b.samples.len() as u64;
                            continue;
                        }
                        Ok(_) => {
                            self.link.wrong_kind += 1;
                            continue;
                        }
                        Err(e) => {
                            count_rejection(&mut self.rx_from[i], &e);
                            continue;
                        }
                    };
                    tracing::trace!(
                        side = i,
                        first = batch.first,
                        n = batch.samples.len(),
                        "samples"
                    );
                    // What the side has taken needs no resending.
                    while unacked[i].front().is_some_and(|(o, _)| *o < batch.orders) {
                        unacked[i].pop_front();
                    }
                    // A side's sample k exists once it has been issued tick k − 1.
                    let now_s = self.la.issued(i) as f64 * scn.dt_s;
                    let mut progressed = false;
                    for s in &batch.samples {
                        match admit::check_sample(s, scn.dt_s, now_s) {
                            Ok(()) => {}
                            Err(Implausible::Inconsistent) => {
                                self.rx_from[i].inconsistent += 1;
                                continue;
                            }
                            Err(Implausible::FromTheFuture) => {
                                self.rx_from[i].from_the_future += 1;
                                continue;
                            }
                        }
                        match self.la.offer(i, s) {
                            Offered::Pushed => {
                                self.rx_from[i].accepted += 1;
                                progressed = true;
                            }
                            Offered::Stale => self.rx_from[i].stale += 1,
                            Offered::Ahead => self.link.unexpected_steps += 1,
                            Offered::Last => {
                                done[i] = true;
                                progressed = true;
                            }
                        }
                    }
                    if progressed {
                        last = Instant::now();
                    }
                    LockstepTime::lap(&mut self.lockstep_time.work_s, t2);
                }
                Event::Presence(who @ (Participant::Master | Participant::Slave), false) => {
                    // A side issued every tick may have finished: through a router its
                    // token can vanish before its last samples arrive, which still count.
                    let i = usize::from(who == Participant::Slave);
                    if self.la.issued(i) < scn.steps() {
                        return Err(ShellError::Lost(format!(
                            "{} at tick {}",
                            session::departure_cause(&self.session, who.as_str(), self.had_router),
                            self.la.pushed(i)
                        )));
                    }
                }
                Event::Presence(..) => {}
            }
            for r in 0..2 {
                // A side with many ticks still to run is topped up when its samples are in
                // (see `HOLD_BACKLOG_TICKS`).
                if self.la.unanswered(r) >= HOLD_BACKLOG_TICKS {
                    continue;
                }
                let t0 = Instant::now();
                let issued = self.la.issue(r, MAX_BATCH_TICKS, &mut orders);
                let mut t = LockstepTime::lap(&mut self.lockstep_time.work_s, t0);
                if issued == 0 {
                    continue;
                }
                let p = if r == 0 {
                    &self.to_master
                } else {
                    &self.to_slave
                };
                let received = self.la.pushed(r);
                for m in lookahead::pack(
                    &orders,
                    scn.dt_s,
                    scn.controller.kind.layout(),
                    joints,
                    &mut next_order[r],
                    received,
                ) {
                    let b = codec::encode_steps(&m)
                        .map_err(|e| ShellError::Internal(format!("tick {}: {e}", m.k)))?;
                    t = LockstepTime::lap(&mut self.lockstep_time.encode_s, t);
                    put(p, b.clone())?;
                    t = LockstepTime::lap(&mut self.lockstep_time.put_s, t);
                    self.lockstep_time.messages_out += 1;
                    unacked[r].push_back((m.order, b));
                }
                tracing::trace!(side = r, ticks = orders.len(), "issued");
            }
            self.ticks = self.la.issued(0).min(self.la.issued(1));
            progress.tick(self.ticks);
        }
        if self.la.settle() != 0 {
            return Err(ShellError::Internal(
                "a delivery came out after its tick was issued (the lookahead bound is wrong)"
                    .into(),
            ));
        }
        Ok(())
    }
}

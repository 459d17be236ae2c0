//! The start: waits for both sides' liveliness tokens, asks each what it runs (its
//! `run/<role>` queryable: the scenario's fingerprint and the clock must equal ours, and a
//! side must answer), waits for every subscription to match, then announces the run's
//! epoch, or joins a realtime run already going.

use super::*;

impl Emulator {
    /// Waits for both sides' liveliness tokens. `false`: interrupted.
    pub(crate) fn wait_for_sides(&mut self, deadline: Instant) -> Result<bool, ShellError> {
        loop {
            let m = self.events.is_present(Participant::Master);
            let s = self.events.is_present(Participant::Slave);
            if m && s {
                return Ok(true);
            }
            if self.shutdown.is_requested() {
                self.interrupted = true;
                return Ok(false);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                let missing = match (m, s) {
                    (false, false) => "master and slave",
                    (false, true) => "master",
                    _ => "slave",
                };
                let run = &self.cfg.run.run_id;
                return Err(ShellError::Timeout(format!(
                    "{missing} of run {run} did not appear within {:?}: start them with --run-id {run} and --connect to this emulator's --listen endpoint",
                    self.cfg.run.start_timeout
                )));
            }
            self.serve_queries(0);
            match self.events.rx.recv_timeout(left.min(SLICE)) {
                Ok(e @ Event::Data { .. }) if self.pending.len() < session::QUEUE_CAPACITY => {
                    self.pending.push(e)
                }
                Ok(Event::Data { .. }) => self.link.queue_overflow += 1,
                Ok(_) | Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(ShellError::Internal("event queue closed".into()))
                }
            }
        }
    }

    /// Asks the sides what they run, then starts the run or joins the one going on.
    /// `false`: interrupted.
    pub(crate) fn start(&mut self, deadline: Instant) -> Result<bool, ShellError> {
        let mine = self.mine();
        let mut running = None;
        // Each side must describe its run: one that announced itself and answers nothing
        // cannot be checked, so it is asked again until the start timeout, then refused.
        let mut answered = [false; 2];
        while answered != [true, true] {
            if Instant::now() > deadline {
                let run = &self.cfg.run.run_id;
                let who: Vec<&str> = [Role::Master, Role::Slave]
                    .into_iter()
                    .filter(|r| !answered[r.index()])
                    .map(Role::as_str)
                    .collect();
                return Err(ShellError::Timeout(format!(
                    "the {} of run {run} announced itself but did not answer its run-description query (teleop/{run}/run/<role>) within {:?}: a side declares that queryable before its liveliness token (docs/external.md)",
                    who.join(" and the "),
                    self.cfg.run.start_timeout
                )));
            }
            if self.shutdown.is_requested() {
                self.interrupted = true;
                return Ok(false);
            }
            let replies = self
                .session
                .get(self.cfg.run.run_id.run_info_all())
                .target(QueryTarget::All)
                .timeout(
                    deadline
                        .saturating_duration_since(Instant::now())
                        .clamp(Duration::from_millis(100), Duration::from_secs(2)),
                )
                .wait()
                .map_err(|e| ShellError::Zenoh(format!("querying the sides: {e}")))?;
            while let Ok(reply) = replies.recv() {
                let Ok(sample) = reply.result() else { continue };
                let key = sample.key_expr().as_str();
                let role = [Role::Master, Role::Slave]
                    .into_iter()
                    .find(|r| key.ends_with(&format!("/run/{}", r.as_str())));
                match codec::decode(&sample.payload().to_bytes()) {
                    Ok(Message::RunInfo(theirs)) => {
                        if theirs.fingerprint != mine.fingerprint
                            && !self.their_fingerprints.contains(&theirs.fingerprint)
                        {
                            self.their_fingerprints.push(theirs.fingerprint);
                        }
                        // The message speaks from the side's view: its info first.
                        check_run_info(&theirs, &mine, key)?;
                        if let Some(r) = role {
                            answered[r.index()] = true;
                        }
                        if theirs.epoch_unix_ns != 0 || theirs.seq != 0 {
                            running = Some(theirs);
                        }
                    }
                    Ok(_) => self.link.wrong_kind += 1,
                    Err(e) => tracing::warn!(error = %e, key, "undecodable run description"),
                }
            }
            if answered != [true, true] {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        if let Some(theirs) = running {
            if self.cfg.run.clock == ClockKind::Sim {
                return Err(ShellError::Mismatch(
                    "the sides are in the middle of a lockstep run: it cannot be resumed; restart all three".into(),
                ));
            }
            self.epoch_unix_ns = theirs.epoch_unix_ns;
            let t = self.clock.since_ns(self.epoch_unix_ns) as f64 / 1e9;
            self.resumed_at_s = Some(t);
            tracing::warn!(
                t,
                "joining a realtime run already going (fresh channel state)"
            );
        } else if self.cfg.run.clock == ClockKind::Realtime {
            let lead = u64::try_from(self.cfg.start_lead.as_nanos()).unwrap_or(u64::MAX);
            self.epoch_unix_ns = self.clock.now_unix_ns().saturating_add(lead);
        } else {
            // Lockstep uses no clock: the epoch only names the run (a stop must carry it).
            self.epoch_unix_ns = self.clock.now_unix_ns();
        }
        // Every subscription of the sides must be known before the first put.
        let deadline = Instant::now() + Duration::from_secs(5);
        while !(session::matches(&self.to_master)
            && session::matches(&self.to_slave)
            && session::matches(&self.control))
        {
            if Instant::now() > deadline {
                return Err(ShellError::Timeout(
                    "the sides' subscriptions never arrived".into(),
                ));
            }
            if self.shutdown.is_requested() {
                self.interrupted = true;
                return Ok(false);
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        self.had_router = session::routers(&self.session) > 0;
        if self.resumed_at_s.is_none() {
            let start = RunInfo {
                epoch_unix_ns: self.epoch_unix_ns,
                ..mine
            };
            put(&self.control, codec::encode_run_info(&start))?;
            tracing::info!(epoch_unix_ns = self.epoch_unix_ns, "run started");
        }
        Ok(true)
    }
}

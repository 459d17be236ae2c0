//! The view's one loop: what the subscribers received goes into the Foxglove feed (and the
//! recording), in the order it came, until the run ends.

use super::*;

/// Queues `m` for the feed; a full queue drops it (counted): a callback never blocks.
pub(super) fn offer(tx: &SyncSender<Input>, dropped: &AtomicU64, m: Input) {
    if let Err(TrySendError::Full(_)) = tx.try_send(m) {
        dropped.fetch_add(1, Ordering::Relaxed);
    }
}

pub(super) struct FeedArgs {
    pub(super) run: RunId,
    pub(super) fingerprint: u64,
    pub(super) scn: teleop_common::scenario::Scenario,
    pub(super) start_timeout: Duration,
    pub(super) keep: bool,
}

/// After the emulator's final status, the sides' last rows get this long to come (a side
/// publishes its last ones when it has written its log).
pub(super) const AFTER_END: Duration = Duration::from_secs(3);

pub(super) fn feed_loop(
    topics: Feed,
    rx: Receiver<Input>,
    a: FeedArgs,
    shutdown: &Shutdown,
    emulator: &AtomicUsize,
    server: &OnceLock<WebSocketServerHandle>,
) -> Result<ViewReport> {
    let mut report = ViewReport {
        run_id: a.run.to_string(),
        ..Default::default()
    };
    let started = Instant::now();
    let mut early: Vec<Input> = Vec::new();
    // The topics exist from the start (a client that connects early is told of all of
    // them at once); their times are set when the run's epoch is known.
    let mut topics = Some(topics);
    let mut feed: Option<Feed> = None;
    let mut next_row = [0u64; 2];
    let mut first_at: Option<Instant> = None;
    let mut last_at = Instant::now();
    let mut ended: Option<Instant> = None;
    loop {
        if let Some(s) = server.get() {
            report.max_clients = report.max_clients.max(s.client_count());
        }
        if shutdown.is_requested() {
            break;
        }
        if let Some(t) = ended {
            let all = next_row.iter().all(|n| *n >= a.scn.steps());
            if (all || t.elapsed() >= AFTER_END) && !a.keep {
                break;
            }
        }
        if feed.is_none() && started.elapsed() > a.start_timeout {
            bail!(
                "run {} did not start within {:?} (is it going, with this --run-id, and may this identity subscribe?)",
                a.run,
                a.start_timeout
            );
        }
        // The emulator left without a final status (killed, or gone with its router).
        if emulator.load(Ordering::Relaxed) == 2 && ended.is_none() && feed.is_some() {
            ended = Some(Instant::now());
        }
        let m = match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(m) => m,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let Some(f) = feed.as_mut() else {
            if let Input::Start(i) = &m {
                if i.fingerprint != a.fingerprint {
                    bail!(
                        "run {} runs another scenario (fingerprint {:016x}, ours {:016x}): give teleop view the run's --scenario and --set",
                        a.run,
                        i.fingerprint,
                        a.fingerprint
                    );
                }
                report.epoch_unix_ns = i.epoch_unix_ns;
                let mut f = topics.take().context("started twice")?;
                f.set_epoch(i.epoch_unix_ns);
                for e in early.drain(..) {
                    apply(&mut f, e, &mut report, &mut next_row, &mut ended);
                }
                feed = Some(f);
            } else if early.len() < INBOX * 4 {
                early.push(m);
            }
            continue;
        };
        first_at.get_or_insert_with(Instant::now);
        last_at = Instant::now();
        apply(f, m, &mut report, &mut next_row, &mut ended);
    }
    if let Some(f) = &feed {
        report.messages = f.counts().clone();
    }
    if report.saw_end {
        // Rows at the end that never came are missed too.
        for (m, n) in report.rows_missed.iter_mut().zip(next_row) {
            *m += a.scn.steps().saturating_sub(n);
        }
    }
    report.span_s = first_at.map_or(0.0, |t| last_at.duration_since(t).as_secs_f64());
    Ok(report)
}

pub(super) fn apply(
    f: &mut Feed,
    m: Input,
    report: &mut ViewReport,
    next_row: &mut [u64; 2],
    ended: &mut Option<Instant>,
) {
    match m {
        Input::Rows(role, rows) => {
            let i = role.index();
            report.row_messages[i] += 1;
            if rows.first < next_row[i] {
                return; // A copy, or older than what was shown.
            }
            report.rows_missed[i] += rows.first - next_row[i];
            if rows.columns == f.columns().width() {
                for j in 0..rows.rows() {
                    f.row(role, rows.row(j));
                }
            } else {
                report.row_messages_wrong_width[i] += 1;
            }
            report.rows[i] += rows.rows() as u64;
            next_row[i] = rows.first + rows.rows() as u64;
        }
        Input::Status(s) => {
            report.statuses += 1;
            f.status(&s);
            if s.end {
                report.saw_end = true;
                ended.get_or_insert_with(Instant::now);
            }
        }
        Input::Start(_) => {}
    }
}

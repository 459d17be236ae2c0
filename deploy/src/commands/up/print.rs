//! What `teleop up` prints: one progress line a second and the run's summary.

use super::*;

pub(super) fn print_progress(procs: &[Proc], started: Instant, dt_s: f64) {
    let parts: Vec<String> = procs
        .iter()
        .map(|p| {
            let s = p.seen.lock().map(|s| *s).unwrap_or_default();
            match p.status {
                Some(st) if st.success() => format!("{} done", p.name),
                Some(st) => format!("{} FAILED ({st})", p.name),
                None if s.steps == 0 => format!("{} starting", p.name),
                None => format!(
                    "{} t={:.2}/{:.2} s",
                    p.name,
                    s.step as f64 * dt_s,
                    s.steps as f64 * dt_s
                ),
            }
        })
        .collect();
    println!(
        "up: {:5.1} s | {}",
        started.elapsed().as_secs_f64(),
        parts.join(" | ")
    );
}

pub(super) fn loop_line(r: &SideReport) -> Option<String> {
    let l = r.loop_stats.as_ref()?;
    let safe = r.safe.map_or(0, |s| s.entries);
    Some(format!(
        "loop {:<6}: period error p50 {:.0} / p99 {:.0} / max {:.0} µs, missed deadlines {} (in {} stalls: longest {:.1} ms, {:.1} ms in all), step p99 {:.0} µs{}, safe-mode entries {safe}",
        r.role.as_str(),
        l.period_error_us.p50,
        l.period_error_us.p99,
        l.period_error_us.max,
        l.missed_deadlines,
        l.missed_episodes,
        l.stalls.longest_ms,
        l.stalls.total_ms,
        l.step_us.p99,
        if l.realtime_priority { " (SCHED_FIFO)" } else { " (normal priority)" },
    ))
}

/// What a change did, in words: `delay_ms=1500, outage 2 s (source schedule[0])`.
pub fn change_text(c: &teleop_common::channel::schedule::Applied) -> String {
    let mut parts: Vec<String> = c.set.iter().map(|(k, v)| format!("{k}={v}")).collect();
    if let Some(o) = c.outage_s {
        parts.push(format!("outage {o} s"));
    }
    format!("{} ({})", parts.join(", "), c.source)
}

/// The safe behaviour's counts, in words.
/// A side's clock offset in words.
pub fn clock_text(c: &teleop_shell::clocksync::ClockOffset) -> String {
    let Some(start) = &c.start else {
        return "offset to the emulator not measured (no answer)".into();
    };
    let mut t = format!(
        "{:+.3} ms ± {:.3} ms from the emulator's at start",
        start.offset_ms, start.uncertainty_ms
    );
    if let (Some(lo), Some(hi)) = (c.offset_min_ms, c.offset_max_ms) {
        t.push_str(&format!(
            "; {} estimates between {lo:+.3} and {hi:+.3} ms",
            c.estimates
        ));
    }
    if c.failed > 0 {
        t.push_str(&format!(", {} exchanges unanswered", c.failed));
    }
    if c.exceeded {
        t.push_str(&format!(
            " — BEYOND --max-clock-offset-ms {}: end-to-end delays are shifted by it",
            c.tolerance_ms
        ));
    }
    t
}

pub fn safe_text(s: &teleop_common::safe::SafeStats) -> String {
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3} s"));
    let mut t = format!(
        "entries {}, steps {}, first {}, last resume {}, age limit up to {:.3} s, bounds {}, too old to resume {}",
        s.entries,
        s.steps,
        opt(s.first_at_s),
        opt(s.last_resume_at_s),
        s.max_age_s,
        s.bound_changes,
        s.too_old_to_resume
    );
    if let Some(since) = s.in_safe_at_end_since_s {
        t.push_str(&format!(", IN SAFE AT THE END since {since:.3} s"));
    }
    t
}

/// Every receive counter of one receiver, in one line.
pub(super) fn rx_line(rx: &teleop_common::side::RxStats, l: &LinkStats) -> String {
    format!(
        "accepted {}, superseded {}, stale {}, non-finite {}, undecodable {}, inconsistent {}, from the future {}, wrong layout {}, wrong kind {}, before start {}, control ignored {}, queue overflow {}, unexpected steps {}, resent {}",
        rx.accepted,
        rx.superseded,
        rx.stale,
        rx.non_finite,
        rx.undecodable,
        rx.inconsistent,
        rx.from_the_future,
        rx.wrong_layout,
        l.wrong_kind,
        l.before_start,
        l.control_ignored,
        l.queue_overflow,
        l.unexpected_steps,
        l.resent,
    )
}

/// The short summary: metrics, delays, loop statistics, receive counters.
pub fn print_summary(s: &RunSummary, out: &Path) {
    println!("{}", describe(&s.summary));
    for (name, d) in [
        ("master→slave", &s.delay_to_slave),
        ("slave→master", &s.delay_to_master),
    ] {
        let mut line = format!(
            "delay {name}: configured {} | emulator p50 {:.3} / p99 {:.3} ms",
            d.configured, d.emulator_ms.p50, d.emulator_ms.p99
        );
        if let Some(e) = &d.end_to_end_ms {
            line.push_str(&format!(
                " | end to end p50 {:.3} / p99 {:.3} / max {:.3} ms",
                e.p50, e.p99, e.max
            ));
        }
        println!("{line}");
        for g in &d.segments {
            let mut line = format!(
                "  sent from {:7.3} s: emulator p50 {:.3} / p99 {:.3} ms ({} delivered)",
                g.from_s, g.emulator_ms.p50, g.emulator_ms.p99, g.emulator_ms.count
            );
            if let Some(e) = &g.end_to_end_ms {
                line.push_str(&format!(
                    " | end to end p50 {:.3} / p99 {:.3} ms",
                    e.p50, e.p99
                ));
            }
            println!("{line}");
        }
    }
    for c in &s.summary.channel_changes {
        println!(
            "change t={:.3} s (tick {}) {}: {}",
            c.t_s,
            c.tick,
            c.direction.as_str(),
            change_text(c)
        );
    }
    for r in [&s.master, &s.slave].into_iter().filter(|r| r.external) {
        let mut line = format!("external {:<6}: its own report", r.role.as_str());
        if let Some(t) = &r.timing {
            line.push_str(&format!(
                " | period p50 {:.3} / p99 {:.3} / max {:.3} ms, {} late steps (max {:.3} ms)",
                t.period_ms.p50, t.period_ms.p99, t.period_ms.max, t.late_steps, t.max_lateness_ms
            ));
        }
        println!("{line}");
    }
    for (name, a) in [
        ("master", &s.emulator.arrivals_from_master),
        ("slave", &s.emulator.arrivals_from_slave),
    ] {
        if let Some(a) = a {
            println!(
                "arrivals from {name:<6}: {} samples, period p50 {:.3} / p99 {:.3} / max {:.3} ms, jitter {:.3} ms rms, {} gaps ({} missing)",
                a.samples, a.period_ms.p50, a.period_ms.p99, a.period_ms.max, a.jitter_ms, a.gaps, a.missing
            );
        }
    }
    for r in [&s.master, &s.slave] {
        if let Some(c) = &r.clock_offset {
            println!("clock {:<6}: {}", r.role.as_str(), clock_text(c));
        }
    }
    for (name, r) in [
        ("to slave", &s.emulator.release_to_slave),
        ("to master", &s.emulator.release_to_master),
    ] {
        if let (Some(released), Some(matched)) = (r.released, r.matched) {
            let unmatched = released - matched.min(released);
            println!(
                "release {name}: {released} samples released, {matched} to a known subscriber{}{}",
                if unmatched > 0 {
                    format!(", {unmatched} INTO A LINK WITH NOBODY BEHIND IT")
                } else {
                    String::new()
                },
                if r.batches > 0 {
                    format!(
                        ", {} batches of samples due at once (the release ran a step or more late)",
                        r.batches
                    )
                } else {
                    String::new()
                }
            );
        }
    }
    for r in [&s.master, &s.slave] {
        if let Some(safe) = &r.safe {
            println!("safe {:<6}: {}", r.role.as_str(), safe_text(safe));
        }
    }
    for r in [&s.master, &s.slave] {
        if let Some(l) = loop_line(r) {
            println!("{l}");
        }
        println!("rx   {:<6}: {}", r.role.as_str(), rx_line(&r.rx, &r.link));
        if r.link.send_batches > 0 {
            println!(
                "send {:<6}: {} catch-up samples sent in {} batches (after host stalls)",
                r.role.as_str(),
                r.link.send_batched,
                r.link.send_batches
            );
        }
        if r.link.send_superseded + r.link.put_errors > 0 {
            println!(
                "send {:<6}: {} samples dropped before the publisher sent them, {} puts failed",
                r.role.as_str(),
                r.link.send_superseded,
                r.link.put_errors
            );
        }
        if r.log_rows_lost > 0 {
            println!(
                "log  {:<6}: {} ROWS LOST (the disk did not keep up)",
                r.role.as_str(),
                r.log_rows_lost
            );
        }
    }
    for (name, hop) in [("master", &s.hop_from_master), ("slave", &s.hop_from_slave)] {
        if let Some(h) = hop {
            println!(
                "hop  {name:<6} → emulator: sent {} = accepted {} + rejected {} + after the end {} + superseded at the sender {} + missing in transit {}",
                h.sent, h.accepted, h.rejected, h.after_end, h.superseded_at_sender, h.missing_in_transit
            );
        }
    }
    for (name, rx) in [
        ("from master", &s.emulator.rx_from_master),
        ("from slave", &s.emulator.rx_from_slave),
    ] {
        println!(
            "rx   emulator {name}: {}",
            rx_line(rx, &LinkStats::default())
        );
    }
    let l = &s.emulator.link;
    println!(
        "link emulator: wrong kind {}, before start {}, queue overflow {}, unexpected steps {}, resent {}",
        l.wrong_kind, l.before_start, l.queue_overflow, l.unexpected_steps, l.resent
    );
    for c in &s.caveats {
        println!("CAVEAT: {c}");
    }
    println!("logs in {}", out.display());
}

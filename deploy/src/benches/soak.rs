//! `teleop bench --what soak`: a long realtime run, its memory and its processes.

use super::*;

/// One long realtime run; RSS of each process sampled every second.
pub(super) fn bench_soak(a: &BenchArgs) -> Result<()> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let tmp = scratch_dir("soak");
    let dur = a.soak_s;
    let args = UpArgs::paper_free_realtime(dur, tmp.join("up"), a.keep_cpus_awake);
    let stop = AtomicBool::new(false);
    // name → (RSS at 5 s, at 60 s, at the last sample, max), kB.
    type Rss = std::collections::BTreeMap<String, (u64, u64, u64, u64)>;
    let (run, rss): (Result<_>, Rss) = std::thread::scope(|sc| {
        let sampler = sc.spawn(|| {
            let mut rss = Rss::new();
            let t0 = Instant::now();
            while !stop.load(Ordering::Relaxed) {
                let t = t0.elapsed().as_secs_f64();
                for (pid, name) in children() {
                    if let Some(kb) = rss_kb(pid) {
                        let e = rss.entry(name).or_insert((0, 0, 0, 0));
                        if t < 5.0 || e.0 == 0 {
                            e.0 = kb;
                        }
                        if t < 60.0 || e.1 == 0 {
                            e.1 = kb;
                        }
                        e.2 = kb;
                        e.3 = e.3.max(kb);
                    }
                }
                std::thread::sleep(Duration::from_secs(1));
            }
            rss
        });
        let run = crate::commands::up::launch(&args);
        stop.store(true, Ordering::Relaxed);
        (run, sampler.join().unwrap_or_default())
    });
    let (s, wall) = run?;
    println!(
        "soak: paper-free realtime {dur:.0} s, 3 processes (wall {:.1} s):",
        wall.as_secs_f64()
    );
    for (name, (first, at60, last, max)) in &rss {
        println!(
            "  RSS {name:<24} at start {:.1} MB, at 60 s {:.1} MB, at the end {:.1} MB (growth after the first minute {:+.1} MB), max {:.1} MB",
            *first as f64 / 1024.0,
            *at60 as f64 / 1024.0,
            *last as f64 / 1024.0,
            (*last as f64 - *at60 as f64) / 1024.0,
            *max as f64 / 1024.0
        );
    }
    for f in teleop_shell::rundir::RUN_FILES {
        if let Ok(m) = std::fs::metadata(args.out.join(f)) {
            println!("  file {f:<14} {:.1} MB", m.len() as f64 / 1e6);
        }
    }
    for r in [&s.master, &s.slave] {
        if let Some(l) = &r.loop_stats {
            println!(
                "  loop {:<6} steps {} of {}, log rows lost {} | lateness p50 {:.0} / p99 {:.0} / max {:.0} µs, last step {:.0} µs late | missed deadlines {} in {} stalls | step p99.9 {:.1} / max {:.1} µs, of which the hand-over to the publisher p99.9 {:.1} / max {:.1} µs; the put on its own thread p99.9 {:.1} / max {:.1} µs",
                r.role.as_str(),
                r.steps,
                r.steps_planned,
                r.log_rows_lost,
                l.lateness_us.p50,
                l.lateness_us.p99,
                l.lateness_us.max,
                l.final_lateness_us,
                l.missed_deadlines,
                l.missed_episodes,
                l.step_us.p999.unwrap_or(f64::NAN),
                l.step_us.max,
                l.publish_us.p999.unwrap_or(f64::NAN),
                l.publish_us.max,
                l.put_us.p999.unwrap_or(f64::NAN),
                l.put_us.max,
            );
        }
    }
    println!(
        "  {} | settle(0.2°) {}",
        match &s.summary.why_incomplete {
            None => "complete".to_string(),
            Some(why) => format!("INCOMPLETE: {why}"),
        },
        s.summary
            .metrics
            .settle_0_2deg_s
            .map_or("never".into(), |t| format!("{t:.3} s"))
    );
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

/// Resident set size of process `pid`, kB.
pub(super) fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// Our child processes: (pid, command name).
pub(super) fn children() -> Vec<(u32, String)> {
    let me = std::process::id();
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        let Some((head, rest)) = stat.rsplit_once(')') else {
            continue;
        };
        let comm = head.split_once('(').map_or("", |(_, c)| c).to_string();
        if rest
            .split_whitespace()
            .nth(1)
            .and_then(|p| p.parse::<u32>().ok())
            == Some(me)
        {
            out.push((pid, comm));
        }
    }
    out
}

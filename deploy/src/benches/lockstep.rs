//! `teleop bench --what lockstep`: whole `teleop up --clock sim` processes with and without
//! the lookahead against whole `teleop sim` processes.

use super::*;
use teleop_shell::transport::Transport;

/// Pings of the round trip measured before each per-tick run.
const PAIRED_PINGS: usize = 1000;

/// `teleop bench` figure: lockstep three-process runs of a scenario (default paper-free)
/// with the lookahead and with the per-tick exchange (`--lookahead-ticks 0`), against the
/// whole `teleop sim` process in the same invocation; best and median of `runs`, whether
/// the logs equal `teleop sim`'s, how far ahead the runs went, and where each process's
/// time went (its own counters, medians over the runs).
pub(super) fn bench_lockstep(scn: &ScenarioArgs, runs: usize) -> Result<()> {
    let tmp = scratch_dir("lockstep");
    let loaded = scn.load()?;
    let sim = teleop_common::sim::run(&loaded)?;
    let runs = runs.max(1);
    let mut sim_walls = time_sim_process(scn, &tmp.join("sim"), runs)?;
    let (sim_best, sim_med) = best_median(&mut sim_walls);
    println!(
        "lockstep {} ({:.0} s simulated, {} steps per side):",
        loaded.name,
        loaded.duration_s,
        loaded.steps()
    );
    println!(
        "  teleop sim, whole process: best {:.1} ms, median {:.1} ms over {runs} runs (the baseline; warm-up run not counted, as below)",
        sim_best * 1e3,
        sim_med * 1e3
    );
    let out = tmp.join("up");
    // Median whole-run walls: with the lookahead, then per tick (stock transport).
    let mut per_run: Vec<f64> = Vec::new();
    for (label, limit, transport) in [
        ("lookahead", None, Transport::Stock),
        (
            "per-tick exchange (--lookahead-ticks 0)",
            Some(0),
            Transport::Stock,
        ),
        (
            "per-tick exchange, low-latency transport (--lookahead-ticks 0 --transport lowlatency)",
            Some(0),
            Transport::LowLatency,
        ),
    ] {
        let up = |out: &Path| -> Result<Command> {
            let mut c = teleop_cmd(&["up", "--clock", "sim"], scn, out)?;
            if let Some(n) = limit {
                c.args(["--lookahead-ticks", &n.to_string()]);
            }
            c.args(["--transport", transport.name()]);
            Ok(c)
        };
        // The whole `teleop up` process: start-up, the run, and the summary it writes.
        time_process(up(&out)?)?;
        let mut walls = Vec::new();
        let mut identical = true;
        let mut ahead = Vec::new();
        let mut times: Vec<[teleop_shell::report::LockstepTime; 3]> = Vec::new();
        // Per tick: Zenoh's round trip measured just before each run, both ends with the
        // run's transport, so a machine whose speed drifts over the invocation (here by up
        // to 2× within minutes) is compared with itself.
        let mut paired: Vec<(f64, f64)> = Vec::new();
        for _ in 0..runs {
            let rtt_before = match limit {
                Some(0) => Some(super::rtt::round_trips(PAIRED_PINGS, transport)?),
                _ => None,
            };
            let wall = time_process(up(&out)?)?;
            walls.push(wall);
            if let Some(r) = rtt_before {
                paired.push((wall / loaded.steps() as f64 * 1e6, r[r.len() / 2]));
            }
            let s: teleop_shell::report::RunSummary = serde_json::from_str(
                &std::fs::read_to_string(out.join(teleop_shell::rundir::SUMMARY_JSON))
                    .context("reading the run's summary.json")?,
            )
            .context("parsing the run's summary.json")?;
            for (f, log) in [
                (teleop_shell::rundir::MASTER_CSV, &sim.master.log),
                (teleop_shell::rundir::SLAVE_CSV, &sim.slave.log),
            ] {
                let got = std::fs::read(out.join(f)).with_context(|| format!("reading {f}"))?;
                identical &= got == log.to_csv();
            }
            ahead.push(s.emulator.lookahead.unwrap_or_default());
            times.push([
                s.master.lockstep_time.unwrap_or_default(),
                s.slave.lockstep_time.unwrap_or_default(),
                s.emulator.lockstep_time.unwrap_or_default(),
            ]);
        }
        let (best, med) = best_median(&mut walls);
        per_run.push(med);
        let la = ahead[0];
        println!(
            "  teleop up --clock sim, whole process (3 processes), {label}: wall best {:.1} ms, median {:.1} ms ({:.1}× / {:.1}× teleop sim); logs byte-identical to teleop sim: {}; lookahead used: up to {} ticks ahead, {} batches for {} ticks",
            best * 1e3,
            med * 1e3,
            best / sim_best,
            med / sim_med,
            if identical { "yes" } else { "NO" },
            la.max_ahead,
            la.batches,
            la.ticks
        );
        if !paired.is_empty() {
            let mut ratios: Vec<f64> = paired.iter().map(|(t, r)| t / r).collect();
            let (rb, rm) = best_median(&mut ratios);
            let list = |f: fn(&(f64, f64)) -> f64| {
                paired
                    .iter()
                    .map(|p| format!("{:.1}", f(p)))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            println!(
                "    per tick against Zenoh's round trip measured just before each run ({PAIRED_PINGS} pings, median; {} transport at both ends): best {rb:.2}×, median {rm:.2}× (µs per tick {}; round trips {})",
                transport.name(),
                list(|p| p.0),
                list(|p| p.1)
            );
        }
        for (i, who) in ["master", "slave", "emulator"].iter().enumerate() {
            let part = |f: fn(&teleop_shell::report::LockstepTime) -> f64| {
                let mut v: Vec<f64> = times.iter().map(|t| f(&t[i]) * 1e3).collect();
                best_median(&mut v).1
            };
            let work = part(|t| t.work_s);
            let dec = part(|t| t.decode_s);
            let enc = part(|t| t.encode_s);
            let put = part(|t| t.put_s);
            let wait = part(|t| t.wait_s);
            let t = &times[0][i];
            println!(
                "    {who:<8} {} {work:.1} ms, decode {dec:.1}, encode {enc:.1}, Zenoh put {put:.1}, waiting {wait:.1} ms; {} messages in, {} out",
                if i == 2 { "channel" } else { "stepping" },
                t.messages_in,
                t.messages_out
            );
        }
    }
    // The three processes alone, as a user starts them by hand: the run's credentials
    // written before the clock starts, no `teleop up` around them, no summary.
    let dir = crate::commands::up::find_programs()?;
    let mut walls = Vec::new();
    let mut identical = true;
    for r in 0..=runs {
        let port = crate::commands::up::free_port()?;
        let run_id = format!("bench-{}-{r}", std::process::id());
        let kit = tmp.join(format!("kit-{r}"));
        let kit = crate::commands::up::write_run_kit(
            &kit,
            &run_id,
            &format!("tcp/127.0.0.1:{port}"),
            false,
            Transport::Stock,
        )?;
        let out = tmp.join(format!("hand-{r}"));
        let t0 = Instant::now();
        let mut children = Vec::new();
        for (who, program) in crate::commands::up::PROGRAMS {
            let mut c = Command::new(dir.join(program));
            c.arg("--zenoh-config")
                .arg(kit.join(teleop_shell::security::config_file(who.into())))
                .args(["--run-id", &run_id, "--clock", "sim", "--out"])
                .arg(&out)
                .args(["--exit-with-parent", &std::process::id().to_string()]);
            scenario_args(&mut c, scn);
            c.stdin(std::process::Stdio::null())
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null());
            children.push(c.spawn().with_context(|| format!("starting {program}"))?);
        }
        for mut c in children {
            let st = c.wait()?;
            anyhow::ensure!(
                st.success(),
                "a process of the hand-started run failed: {st}"
            );
        }
        // The first run warms up, as for the others.
        if r > 0 {
            walls.push(t0.elapsed().as_secs_f64());
        }
        for (f, log) in [
            (teleop_shell::rundir::MASTER_CSV, &sim.master.log),
            (teleop_shell::rundir::SLAVE_CSV, &sim.slave.log),
        ] {
            let got = std::fs::read(out.join(f)).with_context(|| format!("reading {f}"))?;
            identical &= got == log.to_csv();
        }
    }
    let (best, med) = best_median(&mut walls);
    println!(
        "  the 3 processes alone (started directly, authenticated, peer mode; no teleop up, no summary): wall best {:.1} ms, median {:.1} ms ({:.1}× / {:.1}× teleop sim); logs byte-identical to teleop sim: {}",
        best * 1e3,
        med * 1e3,
        best / sim_best,
        med / sim_med,
        if identical { "yes" } else { "NO" }
    );
    // The measure of the per-tick exchange: one Zenoh round trip (a side's sample
    // to the emulator, the emulator's answer back; both sides wait in parallel).
    let rtt = super::rtt::round_trips(5000, Transport::Stock)?;
    let q = |p: f64| rtt[((rtt.len() - 1) as f64 * p).round() as usize];
    let ticks = loaded.steps() as f64;
    if let [with, per_tick, ..] = per_run[..] {
        let exchange_us = (per_tick - with) / ticks * 1e6;
        let whole_us = per_tick / ticks * 1e6;
        println!(
            "  Zenoh's own loopback round trip (two processes, this run's kit and publisher settings, stock transport, 5000 pings of {} bytes, pong answering in its callback): min {:.1} µs, median {:.1} µs, p99 {:.1} µs; the per-tick exchange (stock) costs {:.1} µs per tick beyond the lookahead run ({:.2}× the median round trip; {:.1} µs per tick for the whole per-tick run, {:.2}×)",
            super::rtt::PAYLOAD,
            rtt[0],
            q(0.5),
            q(0.99),
            exchange_us,
            exchange_us / q(0.5),
            whole_us,
            whole_us / q(0.5)
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

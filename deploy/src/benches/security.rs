//! `teleop bench --what security`: the realtime run's cost of each security mode.

use super::*;

/// The three link modes `teleop up` has.
pub(super) const MODES: [(&str, bool, bool); 3] = [
    ("insecure", true, false),
    ("user/password + ACL", false, false),
    ("mutual TLS + ACL", false, true),
];

/// Lockstep runs interleaved over the modes (so drifts of the machine hit them alike), then
/// one realtime run of `--realtime-s` per mode.
pub(super) fn bench_security(a: &BenchArgs) -> Result<()> {
    let tmp = scratch_dir("security");
    let up = |insecure: bool, tls: bool, clock: ClockArg, sets: Vec<String>| UpArgs {
        scn: ScenarioArgs {
            scenario: a.scenario.clone(),
            sets,
        },
        out: tmp.join("up"),
        clock,
        quiet: true,
        insecure,
        tls,
        keep_cpus_awake: a.keep_cpus_awake,
        ..UpArgs::default()
    };
    let runs = a.lockstep_runs.max(1);
    let mut walls: Vec<Vec<f64>> = vec![Vec::new(); MODES.len()];
    let scn = up(true, false, ClockArg::Sim, vec![]).scn.load()?;
    let sim = teleop_common::sim::run(&scn)?;
    let mut identical = true;
    for _ in 0..runs {
        for (i, (_, insecure, tls)) in MODES.iter().enumerate() {
            let args = up(*insecure, *tls, ClockArg::Sim, vec![]);
            let (_, wall) = crate::commands::up::launch(&args)?;
            walls[i].push(wall.as_secs_f64());
            for (f, log) in [
                (teleop_shell::rundir::MASTER_CSV, &sim.master.log),
                (teleop_shell::rundir::SLAVE_CSV, &sim.slave.log),
            ] {
                identical &= std::fs::read(args.out.join(f))? == log.to_csv();
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (
            v.first().copied().unwrap_or(f64::NAN),
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN),
        )
    };
    let (_, base) = median(&mut walls[0].clone());
    println!(
        "security cost, lockstep {} ({:.0} s simulated, 3 processes), {runs} runs per mode, interleaved; logs byte-identical to teleop sim: {}",
        scn.name,
        scn.duration_s,
        if identical { "yes" } else { "NO" }
    );
    for (i, (name, _, _)) in MODES.iter().enumerate() {
        let (best, med) = median(&mut walls[i]);
        println!(
            "  {name:<20} wall best {best:.3} s, median {med:.3} s ({:+.1} % vs insecure median)",
            100.0 * (med / base - 1.0)
        );
    }
    let rt_s = a.realtime_s;
    let rt_runs = a.realtime_runs.max(1);
    println!(
        "security cost, realtime {} ({rt_s:.0} s each, {rt_runs} runs per mode, interleaved), end-to-end delay (median over runs of each run's p50 / p99, both directions pooled) and missed deadlines (master + slave):",
        scn.name
    );
    // Per mode: p50s, p99s, missed deadlines.
    let mut rt: Vec<(Vec<f64>, Vec<f64>, Vec<u64>)> = vec![Default::default(); MODES.len()];
    let mut failures: Vec<Vec<String>> = vec![Vec::new(); MODES.len()];
    for _ in 0..rt_runs {
        for (i, (_, insecure, tls)) in MODES.iter().enumerate() {
            let args = up(
                *insecure,
                *tls,
                ClockArg::Realtime,
                vec![format!("duration_s={rt_s}")],
            );
            // A failing mode is a figure too (see docs/security.md, "TLS and a patched zenoh-link-tls").
            let s = match crate::commands::up::launch(&args) {
                Ok((s, _)) => s,
                Err(e) => {
                    failures[i].push(format!("{e:#}"));
                    continue;
                }
            };
            for d in [&s.delay_to_slave, &s.delay_to_master] {
                let e = d.end_to_end_ms.unwrap_or_default();
                rt[i].0.push(e.p50);
                rt[i].1.push(e.p99);
            }
            rt[i].2.push(
                [&s.master, &s.slave]
                    .iter()
                    .filter_map(|r| r.loop_stats.as_ref().map(|l| l.missed_deadlines))
                    .sum(),
            );
        }
    }
    let (_, base_p99) = median(&mut rt[0].1.clone());
    for (i, (name, _, _)) in MODES.iter().enumerate() {
        if !failures[i].is_empty() {
            println!(
                "  {name:<20} {} of {rt_runs} runs FAILED, first: {}",
                failures[i].len(),
                failures[i][0]
            );
        }
        if rt[i].1.is_empty() {
            continue;
        }
        let (_, p50) = median(&mut rt[i].0);
        let (lo, p99) = median(&mut rt[i].1);
        let hi = rt[i].1.last().copied().unwrap_or(f64::NAN);
        println!(
            "  {name:<20} p50 {p50:.3} ms, p99 {p99:.3} ms (runs {lo:.3}–{hi:.3}; {:+.3} ms vs insecure) | missed deadlines {:?}",
            p99 - base_p99,
            rt[i].2
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

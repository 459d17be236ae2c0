//! `teleop bench --what router`: concurrent lockstep runs through one zenohd.

use super::*;

/// `teleop bench --what router`: 1, 2, 4, 8 concurrent lockstep runs of paper-free (or
/// `--scenario`/`--set`) through one stock `zenohd` with `deploy/zenoh/router.json5` on
/// loopback; every process a client with `deploy/zenoh/client.json5`, unauthenticated
/// (`--insecure`: the router's configuration has no credentials), each run under its own
/// run id.
pub(super) fn bench_router(a: &BenchArgs) -> Result<()> {
    let zenohd = a
        .zenohd
        .clone()
        .or_else(|| on_path("zenohd"))
        .context("no zenohd: give --zenohd PATH or install it (cargo install zenohd --version 1.10.2 --locked)")?;
    let scn_args = ScenarioArgs {
        scenario: a.scenario.clone(),
        sets: a.sets.clone(),
    };
    let scn = scn_args.load()?;
    let sim = teleop_common::sim::run(&scn)?;
    let (want_m, want_s) = (sim.master.log.to_csv(), sim.slave.log.to_csv());
    let ws = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let tmp = scratch_dir("router");
    std::fs::create_dir_all(&tmp)?;
    let port = crate::commands::up::free_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router_log = std::fs::File::create(tmp.join("zenohd.log"))?;
    let mut router = Command::new(&zenohd)
        .arg("-c")
        .arg(ws.join("deploy/zenoh/router.json5"))
        .arg(format!("--cfg=listen/endpoints:[\"{endpoint}\"]"))
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(router_log)
        .spawn()
        .with_context(|| format!("starting {}", zenohd.display()))?;
    let result = (|| -> Result<()> {
        wait_for_listener(port, Duration::from_secs(10))?;
        let dir = crate::commands::up::find_programs()?;
        let client = ws.join("deploy/zenoh/client.json5");
        println!(
            "{} ({:.0} s simulated, {} steps) through one zenohd ({}) on {endpoint}, lockstep, --insecure:",
            scn.name,
            scn.duration_s,
            scn.steps(),
            zenohd.display()
        );
        // `n` concurrent runs, every process started at once; the wall time from the first
        // start to the last exit, and how many runs' logs equal `teleop sim`'s.
        let concurrent = |n: usize, via_router: bool, tag: &str| -> Result<(f64, usize)> {
            let t0 = Instant::now();
            let mut children = Vec::new();
            let mut outs = Vec::new();
            for i in 0..n {
                let out = tmp.join(format!("{tag}-{n}-{i}"));
                let _ = std::fs::remove_dir_all(&out);
                let run_id = format!("bench-{}-{tag}-{n}-{i}", std::process::id());
                let direct = format!("tcp/127.0.0.1:{}", crate::commands::up::free_port()?);
                for (who, program) in crate::commands::up::PROGRAMS {
                    let mut c = Command::new(dir.join(program));
                    c.arg("--insecure");
                    if via_router {
                        c.arg("--zenoh-config")
                            .arg(&client)
                            .args(["--connect", &endpoint]);
                    } else if who == teleop_common::who::Participant::Emulator {
                        // The default deployment: the emulator listens, the sides connect.
                        c.args(["--listen", &direct]);
                    } else {
                        c.args(["--connect", &direct]);
                    }
                    c.args(["--run-id", &run_id, "--clock", "sim"])
                        .args(["--exit-with-parent", &std::process::id().to_string()])
                        .arg("--out")
                        .arg(&out);
                    scenario_args(&mut c, &scn_args);
                    c.stdin(std::process::Stdio::null())
                        .stdout(std::process::Stdio::null())
                        .stderr(std::fs::File::create(
                            tmp.join(format!("{tag}-{n}-{i}-{program}.log")),
                        )?);
                    children.push((
                        program,
                        c.spawn().with_context(|| format!("starting {program}"))?,
                    ));
                }
                outs.push(out);
            }
            let mut failed = Vec::new();
            for (program, mut c) in children {
                let st = c.wait()?;
                if !st.success() {
                    failed.push(format!("{program}: {st}"));
                }
            }
            let wall = t0.elapsed().as_secs_f64();
            anyhow::ensure!(
                failed.is_empty(),
                "{n} concurrent runs ({tag}): {} (logs in {})",
                failed.join(", "),
                tmp.display()
            );
            let mut equal = 0;
            for out in &outs {
                let m = std::fs::read(out.join(teleop_shell::rundir::MASTER_CSV))?;
                let s = std::fs::read(out.join(teleop_shell::rundir::SLAVE_CSV))?;
                equal += usize::from(m == want_m && s == want_s);
            }
            Ok((wall, equal))
        };
        // One run through the router against the same run on the default loopback
        // deployment (no router), interleaved, best of 3 each.
        let (mut direct, mut routed) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..3 {
            direct = direct.min(concurrent(1, false, "direct")?.0);
            routed = routed.min(concurrent(1, true, "routed")?.0);
        }
        println!(
            "  one run, best of 3: through the router {:.0} ms, without one (the emulator listening, the sides its peers) {:.0} ms: {:.2}× the loopback time",
            routed * 1e3,
            direct * 1e3,
            routed / direct
        );
        let mut base = f64::NAN;
        for &n in &a.router_runs {
            let (wall, equal) = concurrent(n, true, "routed")?;
            let rate = (n as u64 * scn.steps()) as f64 / wall;
            if base.is_nan() {
                base = rate;
            }
            println!(
                "  {n} concurrent run(s): wall {:.0} ms, {:.0} k steps/s in total ({:.2}× one run), logs equal to teleop sim: {equal} of {n}",
                wall * 1e3,
                rate / 1e3,
                rate / base
            );
        }
        Ok(())
    })();
    let _ = router.kill();
    let _ = router.wait();
    if result.is_ok() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

//! A process pointed at a router that is not there (the shipped client configuration,
//! which keeps Zenoh trying for ever) neither hangs nor ignores signals: it exits non-zero
//! within `--start-timeout-s` + 1 s naming the endpoint, and within 1 s of SIGINT or
//! SIGTERM while it is still trying.

use std::time::{Duration, Instant};
use teleop_tests::{free_port, is_running, out_dir, run_id, workspace, Proc};

fn process_args(program: &str, port: u16, timeout_s: f64, dir: &std::path::Path) -> Vec<String> {
    let mut a = vec![
        "--zenoh-config".into(),
        workspace()
            .join("deploy/zenoh/client.json5")
            .display()
            .to_string(),
        "--connect".into(),
        format!("tcp/127.0.0.1:{port}"),
        "--insecure".into(),
        "--run-id".into(),
        run_id(program),
        "--out".into(),
        dir.join(program).display().to_string(),
        "--start-timeout-s".into(),
        timeout_s.to_string(),
    ];
    if program == "teleop-channel-emulator" {
        // The emulator listens too; a port of its own.
        a.extend(["--listen".into(), format!("tcp/127.0.0.1:{}", free_port())]);
    }
    a
}

const PROGRAMS: [&str; 3] = ["teleop-master", "teleop-slave", "teleop-channel-emulator"];

#[test]
fn an_absent_router_is_an_error_naming_it_within_the_start_timeout() {
    let dir = out_dir("unreachable-timeout");
    // Nothing listens there: the port was free a moment ago.
    let port = free_port();
    let procs: Vec<(Proc, Instant)> = PROGRAMS
        .iter()
        .map(|p| {
            (
                Proc::spawn(p, p, &process_args(p, port, 2.0, &dir), &dir),
                Instant::now(),
            )
        })
        .collect();
    for (mut p, t0) in procs {
        let st = p.wait(Duration::from_secs(10));
        let took = t0.elapsed();
        let err = p.stderr_text();
        println!(
            "{}: {st} after {took:?}: {}",
            p.name,
            err.lines().last().unwrap_or("")
        );
        assert!(!st.success(), "{}", p.name);
        assert!(took < Duration::from_secs(3), "{}: {took:?}", p.name);
        assert!(
            err.contains(&format!("tcp/127.0.0.1:{port}")),
            "{} does not name the endpoint: {err}",
            p.name
        );
    }
}

#[test]
fn a_signal_ends_a_process_still_trying_to_reach_its_router() {
    let dir = out_dir("unreachable-signal");
    let port = free_port();
    for (i, signal) in ["INT", "TERM", "INT"].iter().enumerate() {
        let program = PROGRAMS[i];
        let mut p = Proc::spawn(
            &format!("{program}-{signal}"),
            program,
            &process_args(program, port, 60.0, &dir),
            &dir,
        );
        // Its signal handlers are in place and it is opening its session: the line comes
        // from the session's configuration, made after the handlers.
        p.wait_for_log("--insecure: no authentication", Duration::from_secs(20));
        assert!(
            is_running(p.id()),
            "{program} ended by itself: {}",
            p.stderr_text()
        );
        let t0 = Instant::now();
        p.signal(signal);
        let st = p.wait(Duration::from_secs(10));
        let took = t0.elapsed();
        println!("{program} SIG{signal}: {st} after {took:?}");
        assert!(took < Duration::from_secs(1), "{program}: {took:?}");
        assert!(!st.success(), "{program}: interrupted before it could run");
    }
}

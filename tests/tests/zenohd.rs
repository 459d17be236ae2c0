//! The three processes through a router, on three hosts: network namespaces when the tests
//! run as root (router and emulator on one, master and slave on the others), this host's
//! loopback otherwise. The router is `teleop router` (teleop's zenoh with the fixed TLS
//! link, what the docs tell users to run) or a stock `zenohd` ([`teleop_tests::zenohd`],
//! installed pinned by the harness; still supported). Mutual TLS with `teleop certs
//! --router` (the router enforces the ACL by certificate); each host writes its own
//! `--out`, combined by `teleop collect` as a user would.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use teleop_tests::{json, out_dir, scenario, teleop, zenohd, Host, Hosts, Proc};

const LIMIT: Duration = Duration::from_secs(180);

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

/// One run across the [`Hosts`]: certificates, the router, the three processes.
struct Deployment {
    hosts: Hosts,
    dir: PathBuf,
    certs: PathBuf,
    port: u16,
    run_id: String,
    sets: Vec<String>,
    clock: &'static str,
}

impl Deployment {
    fn new(tag: &str, clock: &'static str, sets: &[&str]) -> Self {
        let hosts = Hosts::new();
        let dir = out_dir(tag);
        let port = teleop_tests::free_port();
        let run_id = teleop_tests::run_id(tag);
        let certs = dir.join("certs");
        let mut a = args(&[
            "certs",
            "--out",
            &certs.display().to_string(),
            "--router",
            "--run-id",
            &run_id,
            "--endpoint",
            &format!("tls/localhost:{port}"),
        ]);
        for h in [Host::Master, Host::Slave] {
            a.extend(args(&["--host", hosts.router_address(h)]));
        }
        teleop(&a, &dir, "certs", LIMIT);
        Self {
            hosts,
            dir,
            certs,
            port,
            run_id,
            sets: sets.iter().map(|s| s.to_string()).collect(),
            clock,
        }
    }

    fn host_dir(&self, who: &str) -> PathBuf {
        self.dir.join("hosts").join(who)
    }

    /// Starts the router (`teleop router`, or with `stock` a stock zenohd) with the kit's
    /// configuration (this run's ACL), listening on every address of its host.
    fn router(&self, name: &str, stock: bool) -> Proc {
        let mut c = if stock {
            self.hosts.command(Host::Router, &zenohd())
        } else {
            let mut c = self
                .hosts
                .command(Host::Router, &teleop_tests::bin_dir().join("teleop"));
            c.arg("router");
            c
        };
        let listen = if self.hosts.separate() {
            "0.0.0.0"
        } else {
            "127.0.0.1"
        };
        c.arg("-c")
            .arg(self.certs.join("router.json5"))
            .arg("--listen")
            .arg(format!("tls/{listen}:{}", self.port));
        // The processes would wait for it anyway (clients retry until their start
        // timeout); waiting here keeps their start-up out of the figures.
        let p = Proc::spawn_command(name, c, &self.dir);
        if stock {
            listening(p)
        } else {
            let mut p = p;
            p.wait_for_stdout("teleop router", Duration::from_secs(20));
            p
        }
    }

    /// Starts `who` (emulator, master, slave) on its host, a client of the router.
    fn process(&self, who: &str, extra: &[String]) -> Proc {
        let host = match who {
            "master" => Host::Master,
            "slave" => Host::Slave,
            _ => Host::Router,
        };
        let program = match who {
            "emulator" => "teleop-channel-emulator".to_string(),
            w => format!("teleop-{w}"),
        };
        let mut c = self
            .hosts
            .command(host, &teleop_tests::bin_dir().join(program));
        let address = match host {
            Host::Router => "localhost".to_string(),
            h => self.hosts.router_address(h).to_string(),
        };
        c.args(["--scenario", &scenario("paper-free").display().to_string()]);
        for s in &self.sets {
            c.args(["--set", s]);
        }
        c.args(["--clock", self.clock, "--run-id", &self.run_id])
            .arg("--out")
            .arg(self.host_dir(who))
            .arg("--zenoh-config")
            .arg(self.certs.join(format!("{who}.json5")))
            .args(["--connect", &format!("tls/{address}:{}", self.port)])
            .args(["--start-timeout-s", "30"])
            .args(extra);
        Proc::spawn_command(who, c, &self.dir)
    }

    fn start(&self, extra: &[String]) -> [Proc; 3] {
        [
            self.process("emulator", extra),
            self.process("master", extra),
            self.process("slave", extra),
        ]
    }

    /// `teleop collect` of the three hosts' outputs into `dir/run`.
    fn collect(&self) -> PathBuf {
        let run = self.dir.join("run");
        let mut a = args(&[
            "collect",
            "--scenario",
            &scenario("paper-free").display().to_string(),
            "--out",
            &run.display().to_string(),
        ]);
        for s in &self.sets {
            a.extend(args(&["--set", s]));
        }
        for h in ["emulator", "master", "slave"] {
            a.push(self.host_dir(h).display().to_string());
        }
        let printed = teleop(&a, &self.dir, "collect", LIMIT);
        eprintln!("{printed}");
        run
    }

    fn where_(&self) -> &'static str {
        if self.hosts.separate() {
            "three network namespaces"
        } else {
            "loopback"
        }
    }
}

fn same_bytes(a: &Path, b: &Path) {
    for f in ["master.csv", "slave.csv"] {
        let x = std::fs::read(a.join(f)).unwrap_or_else(|e| panic!("{}: {e}", a.display()));
        let y = std::fs::read(b.join(f)).unwrap_or_else(|e| panic!("{}: {e}", b.display()));
        assert!(x.len() > 1000, "{f} is nearly empty");
        assert!(
            x == y,
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn lockstep_through_zenohd_equals_teleop_sim() {
    lockstep_through_a_router_equals_teleop_sim(true);
}

#[test]
fn lockstep_through_teleop_router_equals_teleop_sim() {
    lockstep_through_a_router_equals_teleop_sim(false);
}

fn lockstep_through_a_router_equals_teleop_sim(stock: bool) {
    let name = if stock { "zenohd" } else { "teleop router" };
    let d = Deployment::new(
        if stock {
            "zenohd-lockstep"
        } else {
            "router-lockstep"
        },
        "sim",
        &["duration_s=2"],
    );
    let mut router = d.router(name, stock);
    let t0 = Instant::now();
    let mut procs = d.start(&[]);
    for p in &mut procs {
        p.expect_success(LIMIT);
    }
    let wall = t0.elapsed();
    let run = d.collect();
    let sim = d.dir.join("sim");
    teleop(
        &args(&[
            "sim",
            "--scenario",
            &scenario("paper-free").display().to_string(),
            "--set",
            "duration_s=2",
            "--out",
            &sim.display().to_string(),
            "-q",
        ]),
        &d.dir,
        "sim",
        LIMIT,
    );
    same_bytes(&sim, &run);
    let s = json(&run.join("summary.json"));
    let m = &s["master"];
    eprintln!(
        "lockstep through {name} on {}: 2 s of paper-free, byte-identical to teleop sim; processes {:.0} ms from start to the last exit, master's run loop {:.0} ms",
        d.where_(),
        wall.as_secs_f64() * 1e3,
        m["wall_s"].as_f64().unwrap_or(f64::NAN) * 1e3
    );
    assert_eq!(s["complete"], true, "{s}");
    router.kill();
}

/// The settle time and the delays of the realtime run through the router, from the
/// summary `teleop collect` made.
fn print_realtime(what: &str, s: &serde_json::Value) {
    for d in ["delay_to_slave", "delay_to_master"] {
        let e = &s[d]["end_to_end_ms"];
        eprintln!(
            "{what}: {d} end to end p50 {} / p99 {} / max {} ms",
            e["p50"], e["p99"], e["max"]
        );
    }
    eprintln!(
        "{what}: settle(0.2°) {} s, settle(2°) {} s",
        s["metrics"]["settle_0_2deg_s"], s["metrics"]["settle_2deg_s"]
    );
}

#[test]
fn realtime_through_teleop_router_converges() {
    let _slot = teleop_tests::realtime_slot();
    let d = Deployment::new("router-realtime", "realtime", &["duration_s=4"]);
    let mut router = d.router("teleop-router", false);
    let mut procs = d.start(&[]);
    for p in &mut procs {
        p.expect_success(LIMIT);
    }
    let run = d.collect();
    let s = json(&run.join("summary.json"));
    print_realtime(
        &format!("realtime through teleop router on {}", d.where_()),
        &s,
    );
    assert_eq!(s["complete"], true, "{s}");
    // Paper-free converges at 2.134 s in `teleop sim`; a realtime run within 0.5 s of it.
    let settle = s["metrics"]["settle_0_2deg_s"].as_f64();
    assert!(
        settle.is_some_and(|t| (t - 2.134).abs() < 0.5),
        "settle(0.2°) {settle:?}"
    );
    for (dir, side) in [("delay_to_slave", "slave"), ("delay_to_master", "master")] {
        let e = &s[dir]["end_to_end_ms"];
        let p50 = e["p50"].as_f64().unwrap_or(f64::NAN);
        // 500 ms configured: never faster, and nearer it than twice it (how close it comes
        // is the host's: `teleop bench --what realtime`).
        assert!((500.0..750.0).contains(&p50), "{side}: {e}");
        let c = &s[side]["clock_offset"]["start"];
        let u = c["uncertainty_ms"].as_f64().unwrap_or(f64::NAN);
        assert!(u < 5.0, "{side}'s clock offset: {c}");
    }
    router.kill();
}

#[test]
fn realtime_through_zenohd_rides_out_a_router_restart() {
    let _slot = teleop_tests::realtime_slot();
    let d = Deployment::new("zenohd-restart", "realtime", &["duration_s=8"]);
    let mut router = d.router("zenohd", true);
    let mut procs = d.start(&[]);
    // Kill the router 2 s into the run (after the start lead and the 0.5 s delay), start it
    // again 1 s of the master's run time later on the same port.
    procs[1].wait_for_run_time("master", 2.0, LIMIT);
    router.kill();
    let killed = Instant::now();
    let at = procs[1].progress("master").map_or(2.0, |l| l.t_s);
    procs[1].wait_for_run_time("master", at + 1.0, LIMIT);
    let mut again = d.router("zenohd-again", true);
    eprintln!(
        "router restarted {:.0} ms after the SIGKILL",
        killed.elapsed().as_secs_f64() * 1e3
    );
    for p in &mut procs {
        p.expect_success(LIMIT);
    }
    let run = d.collect();
    let s = json(&run.join("summary.json"));
    print_realtime(
        &format!("router restart through zenohd on {}", d.where_()),
        &s,
    );
    for side in ["master", "slave"] {
        let r = &s[side];
        let safe = &r["safe"];
        eprintln!("{side}: safe {safe}, lost {}", r["lost"]);
        assert_eq!(r["steps"], 8000, "{side}");
        assert!(
            safe["entries"].as_u64() >= Some(1),
            "{side} never went to the safe behaviour: {safe}"
        );
        assert!(safe["in_safe_at_end_since_s"].is_null(), "{side}: {safe}");
    }
    for dir in ["release_to_slave", "release_to_master"] {
        let r = &s["emulator"][dir];
        let (released, matched) = (r["released"].as_u64(), r["matched"].as_u64());
        eprintln!("{dir}: released {released:?}, matched {matched:?}");
        assert!(
            released > matched,
            "no release went into the dead router? {r}"
        );
    }
    let (e, _) = teleop_tests::last_rows_synchronised(&run);
    assert!(e < 0.2, "not synchronised at the end: {e}°");
    // Ridden out: complete, the episode listed (every token vanished and came back).
    assert_eq!(s["complete"], true, "{}", s["why_incomplete"]);
    let lost = s["emulator"]["lost"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert!(
        lost.iter()
            .any(|d| d["who"] == "emulator" && d["back_at_s"].as_f64() > d["at_s"].as_f64()),
        "the emulator's own token did not vanish and come back: {lost:?}"
    );
    let caveats = s["caveats"].as_array().cloned().unwrap_or_default();
    eprintln!("caveats: {caveats:?}");
    assert!(
        caveats
            .iter()
            .any(|c| c.as_str().is_some_and(|c| c.contains("rode out"))),
        "the episode is not among the caveats: {caveats:?}"
    );
    again.kill();
}

#[test]
fn lockstep_through_a_failing_router_names_the_router_and_ends_promptly() {
    // Long enough that the router dies mid-run (lockstep runs 10 s of simulated time in
    // about 1.5 s through a router here).
    let d = Deployment::new("router-fail", "sim", &["duration_s=600"]);
    let mut router = d.router("teleop-router", false);
    let stall = args(&["--stall-timeout-s", "60"]);
    let mut procs = d.start(&stall);
    // Mid-run: 0.5 s of simulated time done.
    procs[1].wait_for_run_time("master", 0.5, LIMIT);
    router.kill();
    let killed = Instant::now();
    let mut ended = Vec::new();
    for p in &mut procs {
        let st = p.wait(Duration::from_secs(30));
        ended.push((p.name.clone(), killed.elapsed(), st));
        assert!(!st.success(), "{} succeeded after its router died", p.name);
        let err = p.stderr_text();
        assert!(
            err.contains("the Zenoh router (or the link to it) was lost"),
            "{} did not name the router:\n{}",
            p.name,
            err.lines().rev().take(5).collect::<Vec<_>>().join("\n")
        );
    }
    for (name, after, st) in &ended {
        eprintln!(
            "{name}: {st} {:.0} ms after the router's SIGKILL (stall timeout 60 s)",
            after.as_secs_f64() * 1e3
        );
        assert!(*after < Duration::from_secs(10), "{name} took {after:?}");
    }
    // Every host kept what it ran, and says why it ended.
    for who in ["master", "slave"] {
        let r = json(&d.host_dir(who).join(format!("{who}.json")));
        let why = r["ended_early"].as_str().unwrap_or("");
        assert!(why.contains("router"), "{who}: {why}");
    }
}

/// Starts a stock zenohd on loopback with `config` (none: its defaults); returns it once
/// it listens, and its endpoint.
fn loopback_router(dir: &Path, name: &str, config: Option<&Path>) -> (Proc, String) {
    let endpoint = format!("tcp/127.0.0.1:{}", teleop_tests::free_port());
    let mut c = std::process::Command::new(zenohd());
    if let Some(f) = config {
        c.arg("-c").arg(f);
    }
    c.args(["--listen", &endpoint, "--no-multicast-scouting"]);
    (listening(Proc::spawn_command(name, c, dir)), endpoint)
}

/// Returns the zenohd `p` once its log says it listens.
fn listening(mut p: Proc) -> Proc {
    p.wait_for_stdout("Zenoh can be reached at", Duration::from_secs(20));
    p
}

/// Replies a stock client gets from the router's admin space.
async fn admin_space_replies(endpoint: &str) -> usize {
    let mut cfg = zenoh::Config::default();
    cfg.insert_json5("mode", "\"client\"").expect("mode");
    cfg.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .expect("endpoint");
    cfg.insert_json5("scouting/multicast/enabled", "false")
        .expect("scouting");
    let s = zenoh::open(cfg).await.expect("a client of the router");
    let replies = s
        .get("@/**")
        .timeout(Duration::from_secs(2))
        .await
        .expect("a query");
    let mut n = 0;
    let me = s.zid().to_string();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(sample) = r.result() {
            // The client's own session answers for itself (`@/<its id>/...`).
            let key = sample.key_expr().as_str();
            if !key.contains(&me) {
                eprintln!("admin space of the router: {key}");
                n += 1;
            }
        }
    }
    s.close().await.expect("close");
    n
}

/// zenohd enables its admin space and plugin loading whatever the file says; the shipped
/// router configuration closes the admin space with permissions zenohd honours (and
/// `teleop router` on the same file answers nothing either). The same
/// query to a zenohd on its defaults gets answers, so the check can fail.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_shipped_router_config_closes_a_stock_zenohds_admin_space() {
    let dir = out_dir("zenohd-admin");
    let shipped = teleop_tests::workspace().join("deploy/zenoh/router.json5");
    let (mut ours, endpoint) = loopback_router(&dir, "zenohd-shipped", Some(&shipped));
    let conf = ours.stdout_text();
    assert!(
        conf.contains(r#""permissions":{"read":false,"write":false}"#),
        "zenohd did not take the admin-space permissions:\n{conf}"
    );
    let closed = admin_space_replies(&endpoint).await;
    ours.kill();
    // `teleop router` on the same file.
    let endpoint2 = format!("tcp/127.0.0.1:{}", teleop_tests::free_port());
    let mut c = std::process::Command::new(teleop_tests::bin_dir().join("teleop"));
    c.arg("router")
        .arg("-c")
        .arg(&shipped)
        .args(["--listen", &endpoint2]);
    let mut teleop_router = Proc::spawn_command("teleop-router-shipped", c, &dir);
    teleop_router.wait_for_stdout("teleop router", Duration::from_secs(20));
    let closed_teleop = admin_space_replies(&endpoint2).await;
    teleop_router.kill();
    let (mut stock, endpoint) = loopback_router(&dir, "zenohd-defaults", None);
    let open = admin_space_replies(&endpoint).await;
    stock.kill();
    eprintln!("admin-space replies: shipped router.json5 {closed} (teleop router: {closed_teleop}), zenohd's defaults {open}");
    assert_eq!(closed, 0);
    assert_eq!(closed_teleop, 0);
    assert!(open > 0, "a stock zenohd answers its admin space");
}

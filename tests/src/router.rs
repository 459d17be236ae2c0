//! The stock Zenoh router (`zenohd`) the router tests run, and the network namespaces that
//! put the processes on hosts of their own.

use super::*;

/// The stock Zenoh router the router tests run: `zenohd` [`ZENOHD_VERSION`] from the crate
/// registry, installed on first use with `cargo install zenohd --version V --locked --root
/// target/zenohd` (its build in `target/zenohd/build`, kept, so a rebuild is incremental)
/// and cached there between runs. Panics (the test fails) when it cannot be installed.
pub fn zenohd() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let root = workspace().join("target/zenohd");
        let bin = root.join("bin/zenohd");
        let marker = root.join(format!("installed-{ZENOHD_VERSION}"));
        if marker.is_file() && bin.is_file() {
            return bin;
        }
        let mut cargo = Command::new(env!("CARGO"));
        teleop_shell::process::without_package_env(&mut cargo);
        let st = cargo
            .env("CARGO_TARGET_DIR", root.join("build"))
            .args([
                "install",
                "zenohd",
                "--version",
                ZENOHD_VERSION,
                "--locked",
                "--root",
            ])
            .arg(&root)
            .status()
            .unwrap_or_else(|e| panic!("cargo install zenohd: {e}"));
        assert!(
            st.success(),
            "cargo install zenohd {ZENOHD_VERSION} failed ({st})"
        );
        std::fs::write(&marker, "").expect("writing the install marker");
        bin
    })
    .clone()
}

/// The zenohd the router tests install (the version of the zenoh crate the processes use).
pub const ZENOHD_VERSION: &str = "1.10.2";

/// Where a multi-host test's processes run: the router's host (router and emulator), the
/// master's and the slave's. As root (CI), three network namespaces joined by two veth
/// pairs (router host ↔ master host, router host ↔ slave host) on private addresses that
/// exist only inside them; otherwise all three are this host's loopback.
#[derive(Debug)]
pub struct Hosts {
    /// The namespaces (router, master, slave), `None` on loopback.
    pub netns: Option<[String; 3]>,
    /// The address the master's host reaches the router at.
    pub router_for_master: String,
    /// The address the slave's host reaches the router at.
    pub router_for_slave: String,
}

/// A host of [`Hosts`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Host {
    /// Router and emulator.
    Router,
    /// The master.
    Master,
    /// The slave.
    Slave,
}

impl Hosts {
    /// Network namespaces when this process may make them (root and `ip netns` working),
    /// loopback otherwise. Each call gets its own namespaces and subnets.
    pub fn new() -> Self {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let root = Command::new("id")
            .arg("-u")
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
        if root {
            if let Some(h) = Self::namespaces(pid, n) {
                return h;
            }
            eprintln!("network namespaces could not be made: the hosts are this host's loopback");
        }
        Self {
            netns: None,
            router_for_master: "127.0.0.1".into(),
            router_for_slave: "127.0.0.1".into(),
        }
    }

    fn namespaces(pid: u32, n: u32) -> Option<Self> {
        let tag = format!("{}{n}", pid % 100_000);
        let ns = [
            format!("teleop-{tag}-r"),
            format!("teleop-{tag}-m"),
            format!("teleop-{tag}-s"),
        ];
        // Private subnets 10.A.B.0/24 (A from the pid, B from the call): parallel test
        // processes get different ones, and none exists outside the namespaces.
        let a = 100 + pid % 150;
        let b = (2 * n) % 250;
        let nets = [format!("10.{a}.{b}"), format!("10.{a}.{}", b + 1)];
        let ip = |args: &[&str]| {
            Command::new("ip")
                .args(args)
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        };
        let hosts = Self {
            netns: Some(ns.clone()),
            router_for_master: format!("{}.1", nets[0]),
            router_for_slave: format!("{}.1", nets[1]),
        };
        for name in &ns {
            if !ip(&["netns", "add", name]) || !ip(&["-n", name, "link", "set", "lo", "up"]) {
                return None; // `hosts` drops: what was made is removed
            }
        }
        for (i, net) in nets.iter().enumerate() {
            let (near, far) = (format!("tr{tag}{i}a"), format!("tr{tag}{i}b"));
            let other = &ns[i + 1];
            let ok = ip(&[
                "link", "add", &near, "netns", &ns[0], "type", "veth", "peer", "name", &far,
                "netns", other,
            ]) && ip(&[
                "-n",
                &ns[0],
                "addr",
                "add",
                &format!("{net}.1/24"),
                "dev",
                &near,
            ]) && ip(&[
                "-n",
                other,
                "addr",
                "add",
                &format!("{net}.2/24"),
                "dev",
                &far,
            ]) && ip(&["-n", &ns[0], "link", "set", &near, "up"])
                && ip(&["-n", other, "link", "set", &far, "up"]);
            if !ok {
                return None;
            }
        }
        Some(hosts)
    }

    /// Whether the hosts are namespaces (otherwise loopback).
    pub fn separate(&self) -> bool {
        self.netns.is_some()
    }

    /// A command running `program` on `host`.
    pub fn command(&self, host: Host, program: &Path) -> Command {
        match &self.netns {
            Some(ns) => {
                let i = match host {
                    Host::Router => 0,
                    Host::Master => 1,
                    Host::Slave => 2,
                };
                let mut c = Command::new("ip");
                c.args(["netns", "exec", &ns[i]]).arg(program);
                c
            }
            None => Command::new(program),
        }
    }

    /// The address `host` reaches the router at.
    pub fn router_address(&self, host: Host) -> &str {
        match host {
            Host::Router => "127.0.0.1",
            Host::Master => &self.router_for_master,
            Host::Slave => &self.router_for_slave,
        }
    }
}

impl Default for Hosts {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        if let Some(ns) = &self.netns {
            for name in ns {
                // Its veth ends go with it.
                let _ = Command::new("ip")
                    .args(["netns", "del", name])
                    .stderr(Stdio::null())
                    .status();
            }
        }
    }
}

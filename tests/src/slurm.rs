//! A real single-node SLURM for the scale-out test: Debian's `slurmctld`, `slurmd`,
//! `slurm-client` and `munge`, installed on first use (as root, with apt-get), and the three
//! daemons started by the test in a directory of its own: a munge key and socket, a
//! `slurm.conf` for one node on loopback ports picked free, state and spool directories,
//! the daemons and jobs running as this process's user. Nothing outside that directory is
//! configured or started; [`Cluster`] stops the daemons when dropped. Not root and nothing
//! installed: the test fails, saying what to install.

use super::*;

/// The Debian packages the cluster needs.
pub const SLURM_PACKAGES: [&str; 4] = ["slurmctld", "slurmd", "slurm-client", "munge"];

/// CPUs the node declares. The README's array script asks for 8 per task; the node says it
/// has them (`SlurmdParameters=config_overrides`: slurmd does not check them against the
/// machine's), so the script runs as written on a 2-core machine, one task at a time.
pub const NODE_CPUS: u32 = 8;

/// What `program arg` prints, trimmed (empty when it cannot run).
fn output_of(program: &str, arg: &str) -> String {
    Command::new(program)
        .arg(arg)
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

fn is_root() -> bool {
    output_of("id", "-u") == "0"
}

fn installed() -> bool {
    ["slurmctld", "slurmd", "sbatch", "munged"].iter().all(|p| {
        Command::new("sh")
            .args(["-c", &format!("command -v {p}")])
            .stdout(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })
}

/// Installs the packages if a daemon or `sbatch` is missing; panics (the test fails) when
/// they cannot be: not root, or apt-get fails.
fn install() {
    if installed() {
        return;
    }
    assert!(
        is_root(),
        "SLURM is not installed and only root can install it here: apt-get install {}",
        SLURM_PACKAGES.join(" ")
    );
    let apt = |args: &[&str]| {
        Command::new("apt-get")
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .status()
            .is_ok_and(|s| s.success())
    };
    let mut args = vec!["install", "-y", "-q", "--no-install-recommends"];
    args.extend(SLURM_PACKAGES);
    // The package lists of a fresh machine may be stale: update once and try again.
    if !apt(&args) {
        assert!(apt(&["update", "-q"]), "apt-get update failed");
        assert!(apt(&args), "apt-get install {SLURM_PACKAGES:?} failed");
    }
    assert!(
        installed(),
        "the SLURM packages installed, but a program is missing"
    );
}

/// The three daemons of a one-node cluster, their configuration in `dir`.
#[derive(Debug)]
pub struct Cluster {
    /// The `slurm.conf` every client command needs (as `SLURM_CONF`).
    pub conf: PathBuf,
    daemons: Vec<Proc>,
}

impl Cluster {
    /// Installs SLURM if needed, starts munged, slurmctld and slurmd under `dir` and waits
    /// (bounded) until the node is idle.
    pub fn start(dir: &Path) -> Self {
        install();
        let user = output_of("id", "-un");
        assert!(!user.is_empty(), "id -un printed no user name");
        let dir = dir.join("slurm");
        for d in ["munge", "state", "spool", "log"] {
            std::fs::create_dir_all(dir.join(d)).expect("creating the cluster's directories");
        }
        let key = dir.join("munge/munge.key");
        let secret = teleop_shell::security::random_hex(512).expect("a random munge key");
        teleop_shell::security::write_private(&key, &secret).expect("writing the munge key");
        let socket = dir.join("munge/munge.socket");
        let p = |s: &str| dir.join(s).display().to_string();
        let daemon = |name: &str, args: &[String]| {
            let mut c = Command::new(name);
            c.args(args);
            Proc::spawn_command(name, c, &dir)
        };
        let munge = daemon(
            "munged",
            &[
                "--foreground".into(),
                "--force".into(),
                format!("--socket={}", socket.display()),
                format!("--key-file={}", key.display()),
                format!("--pid-file={}", p("munge/munged.pid")),
                format!("--log-file={}", p("munge/munged.log")),
                format!("--seed-file={}", p("munge/munged.seed")),
            ],
        );
        wait_until(
            Duration::from_secs(20),
            || "munged's socket",
            || socket.exists(),
        );
        let host = output_of("hostname", "-s");
        assert!(!host.is_empty(), "hostname -s printed no host name");
        let conf = dir.join("slurm.conf");
        let text = format!(
            "ClusterName=teleoptest\n\
             SlurmctldHost={host}(127.0.0.1)\n\
             SlurmctldPort={ctld}\n\
             SlurmdPort={slurmd}\n\
             SlurmUser={user}\n\
             SlurmdUser={user}\n\
             AuthType=auth/munge\n\
             CredType=cred/munge\n\
             AuthInfo=socket={socket}\n\
             StateSaveLocation={state}\n\
             SlurmdSpoolDir={spool}\n\
             SlurmctldPidFile={ctld_pid}\n\
             SlurmdPidFile={slurmd_pid}\n\
             SlurmctldLogFile={ctld_log}\n\
             SlurmdLogFile={slurmd_log}\n\
             ProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\n\
             JobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\n\
             SchedulerType=sched/backfill\n\
             SelectType=select/cons_tres\n\
             SelectTypeParameters=CR_Core\n\
             SlurmdParameters=config_overrides\n\
             ReturnToService=2\n\
             MpiDefault=none\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs={NODE_CPUS} State=UNKNOWN\n\
             PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            ctld = free_port(),
            slurmd = free_port(),
            socket = socket.display(),
            state = p("state"),
            spool = p("spool"),
            ctld_pid = p("slurmctld.pid"),
            slurmd_pid = p("slurmd.pid"),
            ctld_log = p("log/slurmctld.log"),
            slurmd_log = p("log/slurmd.log"),
        );
        std::fs::write(&conf, text).expect("writing slurm.conf");
        let c = conf.display().to_string();
        let ctld = daemon(
            "slurmctld",
            &["-D".into(), "-i".into(), "-f".into(), c.clone()],
        );
        let slurmd = daemon("slurmd", &["-D".into(), "-f".into(), c]);
        let cluster = Self {
            conf,
            daemons: vec![slurmd, ctld, munge],
        };
        let idle = within(Duration::from_secs(60), || {
            cluster
                .command("sinfo")
                .args(["-h", "-o", "%T"])
                .output()
                .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
        });
        assert!(
            idle,
            "the SLURM node did not become idle in 60 s; slurmctld: {}; slurmd: {}",
            super::process::read(&dir.join("log/slurmctld.log")),
            super::process::read(&dir.join("log/slurmd.log"))
        );
        cluster
    }

    /// A SLURM client command (`sbatch`, `sinfo`, ...) for this cluster.
    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for d in &mut self.daemons {
            d.kill();
        }
    }
}

//! One run's processes ([`RunArgs`]: the arguments every process of a run shares) and what
//! its outputs must show.

use super::*;

/// Arguments every process of one run shares.
#[derive(Debug, Clone)]
pub struct RunArgs {
    /// `--scenario` and `--set` arguments.
    pub scenario: Vec<String>,
    /// `sim` or `realtime`.
    pub clock: &'static str,
    /// Key prefix.
    pub run_id: String,
    /// Output directory.
    pub out: PathBuf,
    /// The emulator's endpoint.
    pub endpoint: String,
    /// `--start-timeout-s`.
    pub start_timeout_s: f64,
    /// The run's security kit (`teleop creds`), each process started with its own
    /// configuration from it; `None`: every process with `--insecure`.
    pub kit: Option<PathBuf>,
}

impl RunArgs {
    /// A run of the shipped scenario `name` with overrides.
    pub fn new(name: &str, sets: &[&str], clock: &'static str, out: &Path) -> Self {
        let mut scenario = vec![
            "--scenario".to_string(),
            scenario(name).display().to_string(),
        ];
        for s in sets {
            scenario.extend(["--set".to_string(), s.to_string()]);
        }
        let mut run = Self {
            scenario,
            clock,
            run_id: run_id(name),
            out: out.to_path_buf(),
            endpoint: format!("tcp/127.0.0.1:{}", free_port()),
            start_timeout_s: 20.0,
            kit: None,
        };
        run.kit = Some(run.write_kit(&[]));
        run
    }

    /// Writes fresh credentials for this run with `teleop creds` (plus `extra` options).
    fn write_kit(&self, extra: &[&str]) -> PathBuf {
        std::fs::create_dir_all(&self.out).expect("creating the run directory");
        let dir = self.out.join(format!("zenoh-{}", self.run_id));
        let mut a: Vec<String> = ["creds", "--out", &dir.display().to_string()]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(["--run-id".into(), self.run_id.clone()]);
        a.extend(["--endpoint".into(), self.endpoint.clone()]);
        a.extend(extra.iter().map(|s| s.to_string()));
        teleop(&a, &self.out, "creds", Duration::from_secs(30));
        dir
    }

    /// The same run without authentication (`--insecure`), for tests with foreign clients.
    pub fn insecure(mut self) -> Self {
        self.kit = None;
        self
    }

    /// The same run over Zenoh's low-latency transport: a fresh kit from `teleop creds
    /// --transport lowlatency`.
    pub fn low_latency(mut self) -> Self {
        let name = teleop_shell::transport::Transport::LowLatency.name();
        self.kit = Some(self.write_kit(&["--transport", name]));
        self
    }

    /// The same run with every process a client of the router at `endpoint`
    /// (`teleop creds --router`; the router's configuration is `kit/router.json5`).
    pub fn through_router(mut self, endpoint: String) -> Self {
        self.endpoint = endpoint;
        if self.kit.is_some() {
            self.kit = Some(self.write_kit(&["--router"]));
        }
        self
    }

    /// How `who` reaches the others: its configuration from the kit, or `--insecure` with
    /// `--listen` (the emulator without a router) or `--connect`.
    fn zenoh_args(&self, who: &str, listens: bool) -> Vec<String> {
        match &self.kit {
            Some(d) => vec![
                "--zenoh-config".into(),
                d.join(format!("{who}.json5")).display().to_string(),
            ],
            None => vec![
                "--insecure".into(),
                if listens { "--listen" } else { "--connect" }.into(),
                self.endpoint.clone(),
            ],
        }
    }

    fn common(&self) -> Vec<String> {
        let mut a = self.scenario.clone();
        a.extend([
            "--clock".into(),
            self.clock.into(),
            "--run-id".into(),
            self.run_id.clone(),
            "--out".into(),
            self.out.display().to_string(),
            "--start-timeout-s".into(),
            self.start_timeout_s.to_string(),
        ]);
        a
    }

    /// Starts the emulator (listening on the run's endpoint).
    pub fn emulator(&self, name: &str) -> Proc {
        self.emulator_with(name, &[])
    }

    /// [`RunArgs::emulator`] plus `extra` args.
    pub fn emulator_with(&self, name: &str, extra: &[String]) -> Proc {
        let mut a = self.common();
        a.extend(self.zenoh_args("emulator", true));
        a.extend(extra.iter().cloned());
        Proc::spawn(name, "teleop-channel-emulator", &a, &self.out)
    }

    /// Starts the emulator as a client of the run's router (see [`RunArgs::through_router`]).
    pub fn emulator_client(&self, name: &str) -> Proc {
        let mut a = self.common();
        a.extend(self.zenoh_args("emulator", false));
        Proc::spawn(name, "teleop-channel-emulator", &a, &self.out)
    }

    /// Starts a side (`master` or `slave`), connecting to the emulator, plus `extra` args.
    pub fn side(&self, role: &str, extra: &[String]) -> Proc {
        let mut a = self.common();
        a.extend(self.zenoh_args(role, false));
        a.extend(extra.iter().cloned());
        Proc::spawn(role, &format!("teleop-{role}"), &a, &self.out)
    }
}

/// Asserts that `side`'s report in `dir` ran all `steps`, entered the safe behaviour and
/// came back from it (`context` goes into the messages).
pub fn assert_safe_and_resumed(dir: &Path, side: &str, steps: u64, context: &str) {
    let r = json(&dir.join(format!("{side}.json")));
    assert_eq!(r["steps"], steps, "{side}");
    let safe = &r["safe"];
    assert!(
        safe["entries"].as_u64() >= Some(1),
        "{side} never went to the safe behaviour: {safe}"
    );
    let (first, back) = (
        safe["first_at_s"].as_f64(),
        safe["last_resume_at_s"].as_f64(),
    );
    assert!(
        first.zip(back).is_some_and(|(f, b)| b > f),
        "{side}: no resume after the safe behaviour ({safe}; {context})"
    );
    assert!(safe["in_safe_at_end_since_s"].is_null(), "{side}: {safe}");
}

/// The sync error (degrees) at the last row of the run in `dir`, and the master's rows.
pub fn last_rows_synchronised(dir: &Path) -> (f64, usize) {
    use teleop_common::log::Log;
    let m = Log::read(&dir.join("master.csv")).expect("master.csv");
    let s = Log::read(&dir.join("slave.csv")).expect("slave.csv");
    let e = teleop_common::metrics::sync_error_deg(&m, &s).expect("sync error");
    (*e.last().expect("rows"), m.rows())
}

/// Reads a JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

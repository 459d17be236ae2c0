//! `teleop impair`: change a running experiment's channel, or show it, through the
//! emulator's live-control queryables (`teleop/<run>/channel/set`, `.../channel/config`).

use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use std::time::Duration;
use teleop_common::keys::RunId;
use zenoh::Wait;

/// How a foreign client (`teleop impair`, `teleop view`) reaches a run:
/// `--run-id R (--zenoh-config FILE | --connect EP --insecure)`.
#[derive(clap::Args, Debug, Clone)]
pub struct RunClient {
    /// The run's id (what `teleop up` printed, or `--run-id` of the processes).
    #[arg(long)]
    pub run_id: String,
    /// Zenoh configuration of an identity of the run: `observer` (watch) or `operator`
    /// (watch and change the channel), written by `teleop up` into the run directory's
    /// `zenoh/`, or by `teleop creds` / `teleop certs`.
    #[arg(long, conflicts_with = "connect")]
    pub zenoh_config: Option<PathBuf>,
    /// Endpoint of an unauthenticated run (`tcp/127.0.0.1:P`); needs `--insecure`.
    #[arg(long, requires = "insecure")]
    pub connect: Option<String>,
    /// Connect without authentication (only a run started with `--insecure` accepts it).
    #[arg(long)]
    pub insecure: bool,
}

impl RunClient {
    /// The run id, checked, and the client's Zenoh configuration; `which` says which
    /// configuration to give when neither was.
    pub fn resolve(&self, which: &str) -> Result<(RunId, zenoh::Config)> {
        let run =
            RunId::new(&self.run_id).with_context(|| format!("--run-id {:?}", self.run_id))?;
        let config = client_config(self.zenoh_config.as_deref(), self.connect.as_deref(), which)?;
        Ok((run, config))
    }
}

/// `teleop impair (--zenoh-config FILE | --connect EP --insecure) --run-id R
/// (--set channel.KEY=VALUE... | --show)`
#[derive(clap::Args, Debug, Clone)]
pub struct ImpairArgs {
    #[command(flatten)]
    pub client: RunClient,
    /// A change: `channel.to_slave.delay_ms=1500`, `channel.to_master.loss.p=0.1`,
    /// `channel.delay_ms=800` (both directions), `channel.to_slave.outage_s=2` (link down
    /// for 2 s). All of one invocation apply at the same tick.
    #[arg(
        long = "set",
        value_name = "KEY=VALUE",
        required_unless_present = "show"
    )]
    pub sets: Vec<String>,
    /// Print the channel settings in force instead.
    #[arg(long, conflicts_with = "sets")]
    pub show: bool,
    /// How long to wait for the emulator's answer, s.
    #[arg(long, default_value_t = 10.0)]
    pub timeout_s: f64,
}

/// Runs the command: one query, the answer on stdout (or the refusal as the error).
pub fn run(a: ImpairArgs) -> Result<()> {
    let (run, config) = a.client.resolve(
        "--zenoh-config RUN_DIR/zenoh/operator.json5 (an authenticated run: only the operator identity may change the channel)",
    )?;
    let timeout = Duration::try_from_secs_f64(a.timeout_s)
        .ok()
        .filter(|d| !d.is_zero())
        .context("--timeout-s: expected a positive number of seconds")?;
    // Bounded by --timeout-s (a client of an absent router would wait for ever).
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(zenoh::open(config).wait());
    });
    let session = match rx.recv_timeout(timeout) {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => bail!("opening the Zenoh session: {e}"),
        Err(_) => bail!(
            "could not open the Zenoh session within {timeout:?}: nothing answered at the configuration's endpoints"
        ),
    };
    let (key, body) = if a.show {
        (run.channel_config(), String::new())
    } else {
        (run.channel_set(), a.sets.join("\n"))
    };
    let mut get = session.get(key.clone()).timeout(timeout);
    if !a.show {
        get = get.payload(body);
    }
    let replies = get
        .wait()
        .map_err(|e| anyhow::anyhow!("querying {key}: {e}"))?;
    let mut answered = false;
    while let Ok(reply) = replies.recv() {
        answered = true;
        match reply.result() {
            Ok(sample) => {
                println!("{}", String::from_utf8_lossy(&sample.payload().to_bytes()));
            }
            Err(err) => {
                let why = String::from_utf8_lossy(&err.payload().to_bytes()).into_owned();
                let _ = session.close().wait();
                bail!("the emulator refused the change: {why}");
            }
        }
    }
    let _ = session.close().wait();
    if !answered {
        bail!(
            "no answer on {key} within {timeout:?}: is the run {} going, and may this identity query it (only `operator` may)?",
            a.client.run_id
        );
    }
    Ok(())
}

/// The Zenoh configuration of a foreign client of a run: `file` (an identity's configuration
/// written by `teleop up`, `teleop creds` or `teleop certs`), or a plain client of `connect`
/// (a run started with `--insecure`). `which` says which file to give when neither is.
pub fn client_config(
    file: Option<&std::path::Path>,
    connect: Option<&str>,
    which: &str,
) -> Result<zenoh::Config> {
    match (file, connect) {
        (Some(path), _) => zenoh::Config::from_file(path)
            .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display())),
        (None, Some(ep)) => {
            let mut c = zenoh::Config::default();
            let set = |c: &mut zenoh::Config, k: &str, v: &str| {
                c.insert_json5(k, v)
                    .map_err(|e| anyhow::anyhow!("client config {k}: {e}"))
            };
            set(&mut c, "mode", "\"client\"")?;
            set(
                &mut c,
                "connect/endpoints",
                &serde_json::json!([ep]).to_string(),
            )?;
            set(&mut c, "scouting/multicast/enabled", "false")?;
            Ok(c)
        }
        (None, None) => bail!("say how to reach the run: {which}, or --connect EP --insecure"),
    }
}

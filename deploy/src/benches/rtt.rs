//! Zenoh's own loopback round trip, the floor of a per-tick lockstep exchange: a ping
//! process (this one, as the run's master) and a pong process (`teleop zenoh-pong`, as
//! the run's emulator), with the credentials kit, the keys and the publisher settings of
//! a lockstep run (express, blocking, real-time priority). The pong answers from its
//! subscriber's callback: nothing of teleop between the two puts.

use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use teleop_common::keys::RunId;
use teleop_common::who::{Participant, Role};
use teleop_shell::security::{config_file, Identity};
use teleop_shell::session::{self, Delivery};
use teleop_shell::shutdown::Shutdown;
use teleop_shell::transport::Transport;
use zenoh::Wait;

/// The payload of each ping: a two-joint lockstep `State` message's size.
pub(super) const PAYLOAD: usize = 64;

/// `teleop zenoh-pong`: answers every put on the master's state key with the same bytes
/// on the master's inbox, until `count` answers or its parent is gone.
#[derive(clap::Args, Debug)]
pub struct PongArgs {
    /// The emulator's configuration of the kit the ping wrote.
    #[arg(long)]
    pub zenoh_config: PathBuf,
    /// The kit's run id.
    #[arg(long)]
    pub run_id: String,
    /// Answers to give before ending.
    #[arg(long)]
    pub count: u64,
}

/// Runs the pong side.
pub fn pong(a: PongArgs) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let run = RunId::new(&a.run_id)?;
        let c = zenoh::Config::from_file(&a.zenoh_config)
            .map_err(|e| anyhow::anyhow!("reading {}: {e}", a.zenoh_config.display()))?;
        let s = session::open_config(c, Duration::from_secs(10), &Shutdown::new(), false).await?;
        let back = session::publisher(&s, run.inbox(Role::Master), Delivery::Reliable).await?;
        let (tx, rx) = mpsc::channel::<()>();
        let left = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(a.count));
        let _sub = s
            .declare_subscriber(run.state(Role::Master))
            .callback(move |sample| {
                let _ = back.put(sample.payload().clone()).wait();
                if left.fetch_sub(1, std::sync::atomic::Ordering::Relaxed) == 1 {
                    let _ = tx.send(());
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("declaring the pong subscriber: {e}"))?;
        // Bounded: a ping that died leaves no pong behind for long.
        let _ = tokio::task::spawn_blocking(move || rx.recv_timeout(Duration::from_secs(60))).await;
        let _ = s.close().await;
        Ok::<(), anyhow::Error>(())
    })
}

/// Round trips of `n` pings after a warm-up, in µs (sorted), both ends with `transport`.
pub(super) fn round_trips(n: usize, transport: Transport) -> Result<Vec<f64>> {
    let warm = 200usize;
    let exe = std::env::current_exe().context("locating the teleop executable")?;
    let tmp = super::scratch_dir("rtt");
    let port = crate::commands::up::free_port()?;
    let run_id = format!("rtt-{}-{port}", std::process::id());
    let kit = crate::commands::up::write_run_kit(
        &tmp.join("kit"),
        &run_id,
        &format!("tcp/127.0.0.1:{port}"),
        false,
        transport,
    )?;
    let mut child = Command::new(exe)
        .arg("zenoh-pong")
        .arg("--zenoh-config")
        .arg(kit.join(config_file(Identity::from(Participant::Emulator))))
        // More than the pings: the first ones, sent until an answer comes, count too.
        // The pong is ended below once the pings are done.
        .args([
            "--run-id",
            &run_id,
            "--count",
            &(2 * (warm + n) + 1000).to_string(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .context("starting teleop zenoh-pong")?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let result = rt.block_on(async {
        let run = RunId::new(&run_id)?;
        let c =
            zenoh::Config::from_file(kit.join(config_file(Identity::from(Participant::Master))))
                .map_err(|e| anyhow::anyhow!("reading the master's configuration: {e}"))?;
        let s = session::open_config(c, Duration::from_secs(10), &Shutdown::new(), true).await?;
        let ping = session::publisher(&s, run.state(Role::Master), Delivery::Reliable).await?;
        let (tx, rx) = mpsc::sync_channel::<()>(1024);
        let _sub = s
            .declare_subscriber(run.inbox(Role::Master))
            .callback(move |_| {
                let _ = tx.try_send(());
            })
            .await
            .map_err(|e| anyhow::anyhow!("declaring the ping subscriber: {e}"))?;
        let times = tokio::task::spawn_blocking(move || -> Result<Vec<f64>> {
            // The pong's subscriber and publisher are declared once a first answer comes.
            let t0 = Instant::now();
            loop {
                session::put(&ping, vec![0u8; PAYLOAD])?;
                if rx.recv_timeout(Duration::from_millis(50)).is_ok() {
                    break;
                }
                if t0.elapsed() > Duration::from_secs(10) {
                    bail!("no answer from teleop zenoh-pong within 10 s");
                }
            }
            // Answers to unanswered early pings may still be on their way.
            while rx.recv_timeout(Duration::from_millis(100)).is_ok() {}
            let mut times = Vec::with_capacity(n);
            for i in 0..warm + n {
                let t = Instant::now();
                session::put(&ping, vec![0u8; PAYLOAD])?;
                rx.recv_timeout(Duration::from_secs(2))
                    .context("a ping went unanswered for 2 s")?;
                if i >= warm {
                    times.push(t.elapsed().as_secs_f64() * 1e6);
                }
            }
            Ok(times)
        })
        .await??;
        let _ = s.close().await;
        Ok::<Vec<f64>, anyhow::Error>(times)
    });
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&tmp);
    let mut t = result?;
    t.sort_by(f64::total_cmp);
    Ok(t)
}

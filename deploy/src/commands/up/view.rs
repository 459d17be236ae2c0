//! The live view `teleop up` starts beside a run (`teleop view`, read-only unless
//! `--view-control`), and ends after the run's files are combined.

use super::*;

/// How long the live view may take to serve.
pub(super) const VIEW_READY: Duration = Duration::from_secs(20);

/// Starts `teleop view` for the run and waits for its URL line.
pub(super) fn start_view(
    a: &UpArgs,
    run_id: &str,
    kit: Option<&Path>,
    endpoint: &str,
    logs: &Path,
    out: &Path,
    url_file: &Path,
) -> Result<(Child, String)> {
    let log = logs.join("view.log");
    let file =
        std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
    let exe = std::env::current_exe().context("locating this executable")?;
    let mut cmd = Command::new(exe);
    cmd.arg("view").args(["--run-id", run_id]);
    if let Some(p) = &a.scn.scenario {
        cmd.arg("--scenario").arg(std::fs::canonicalize(p)?);
    }
    for set in &a.scn.sets {
        cmd.args(["--set", set]);
    }
    cmd.args(["--exit-with-parent", &std::process::id().to_string()]);
    // It waits for the run as long as the sides do, plus the time they may take to start.
    cmd.args(["--start-timeout-s", &(a.start_timeout_s + 10.0).to_string()]);
    match (kit, a.view_control) {
        (Some(d), false) => {
            cmd.arg("--zenoh-config")
                .arg(d.join(config_file(Identity::Observer)));
        }
        (Some(d), true) => {
            cmd.arg("--operator-config")
                .arg(d.join(config_file(Identity::Operator)));
        }
        (None, control) => {
            cmd.args(["--connect", endpoint, "--insecure"]);
            if control {
                cmd.arg("--control");
            }
        }
    }
    cmd.arg("--port").arg(a.view_port.to_string());
    cmd.arg("--url-file").arg(url_file);
    cmd.arg("--out").arg(out);
    if let Some(r) = &a.record {
        cmd.arg("--record").arg(r);
        cmd.args(["--await-summary-s", "10"]);
    }
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::from(file.try_clone()?));
    let mut child = cmd.spawn().context("starting teleop view")?;
    let (tx, rx) = std::sync::mpsc::channel();
    if let Some(stdout) = child.stdout.take() {
        let mut file = file;
        std::thread::spawn(move || {
            let mut sent = false;
            for line in BufReader::new(stdout).lines().map_while(|l| l.ok()) {
                if !sent {
                    if let Some(url) = line
                        .strip_prefix("view: ")
                        .and_then(|l| l.split_whitespace().next())
                    {
                        let _ = tx.send(url.to_string());
                        sent = true;
                        // The URL holds the view's token: not into the log.
                        let _ = writeln!(file, "{}", line.replace(url, &redacted(url)));
                        continue;
                    }
                }
                let _ = writeln!(file, "{line}");
            }
        });
    }
    let deadline = Instant::now() + VIEW_READY;
    loop {
        if let Ok(url) = rx.recv_timeout(Duration::from_millis(20)) {
            return Ok((child, url));
        }
        if let Some(st) = child.try_wait()? {
            bail!(
                "the live view exited ({st}) before serving: {}",
                last_error_line(&log).unwrap_or_else(|| format!("see {}", log.display()))
            );
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            bail!(
                "the live view did not serve within {VIEW_READY:?}; see {}",
                log.display()
            );
        }
    }
}

/// A view URL without its token: `ws://127.0.0.1:P/<token>`.
pub(super) fn redacted(url: &str) -> String {
    let end = url.find("://").map_or(0, |i| i + 3);
    match url[end..].find('/') {
        Some(i) => format!("{}/<token>", &url[..end + i]),
        None => url.to_string(),
    }
}

/// Waits for the view to end after the run (it ends by itself within a second of the
/// emulator's final status; SIGTERM after 10 s); an error names why it failed.
pub(super) fn end_view(mut c: Child, logs: &Path) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(10);
    let st = loop {
        if let Some(st) = c.try_wait()? {
            break st;
        }
        if Instant::now() > deadline {
            let _ = Command::new("kill")
                .arg("-TERM")
                .arg(c.id().to_string())
                .status();
            break c.wait()?;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    if st.success() {
        Ok(())
    } else {
        let log = logs.join("view.log");
        bail!(
            "the live view failed ({st}): {}",
            last_error_line(&log).unwrap_or_else(|| format!("see {}", log.display()))
        )
    }
}

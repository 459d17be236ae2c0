//! `teleop router -c CONFIG [--listen ENDPOINT]...`: a Zenoh router in one command, built
//! from the same zenoh as teleop's processes, so with the same fixed TLS link (`vendor/`:
//! the stock `zenohd` 1.10.2 keeps the stream race on its side of every TLS link). It loads
//! a `zenohd` configuration as `zenohd -c` does (`teleop certs --router`'s `router.json5`,
//! `deploy/zenoh/router.json5`, `router-tls.json5`; relative paths from the working
//! directory), routes until SIGINT or SIGTERM, and loads no plugins (teleop needs none).

use anyhow::{anyhow, bail, Context, Result};
use std::path::PathBuf;

/// `teleop router` options.
#[derive(clap::Args, Debug, Clone)]
pub struct RouterArgs {
    /// The router's Zenoh configuration (JSON5, as for `zenohd -c`): its mode must be
    /// `router` (or unset).
    #[arg(short = 'c', long = "config")]
    pub config: PathBuf,
    /// Listen on this endpoint instead of the configuration's (repeatable), e.g.
    /// tls/0.0.0.0:7447.
    #[arg(long)]
    pub listen: Vec<String>,
}

/// The configuration `a` asks for, checked.
pub fn config(a: &RouterArgs) -> Result<zenoh::Config> {
    let mut cfg =
        zenoh::Config::from_file(&a.config).map_err(|e| anyhow!("{}: {e}", a.config.display()))?;
    let mode = cfg.get_json("mode").unwrap_or_else(|_| "null".into());
    match mode.trim_matches('"') {
        "router" | "null" => {}
        other => bail!(
            "{}: mode is \"{other}\": a router's configuration has mode \"router\" (the processes' own configurations are clients or peers)",
            a.config.display()
        ),
    }
    cfg.insert_json5("mode", "\"router\"")
        .map_err(|e| anyhow!("mode: {e}"))?;
    if !a.listen.is_empty() {
        let list = serde_json::to_string(&a.listen)?;
        cfg.insert_json5("listen/endpoints", &list)
            .map_err(|e| anyhow!("--listen {}: {e}", a.listen.join(", ")))?;
    }
    Ok(cfg)
}

/// `teleop router`.
pub fn run(a: RouterArgs) -> Result<()> {
    let cfg = config(&a)?;
    let listen = cfg
        .get_json("listen/endpoints")
        .unwrap_or_else(|_| "[]".into());
    let rt = tokio::runtime::Runtime::new().context("starting the runtime")?;
    rt.block_on(async move {
        let session = zenoh::open(cfg)
            .await
            .map_err(|e| anyhow!("opening the router ({}): {e}", a.config.display()))?;
        println!(
            "teleop router {} listening on {listen} ({})",
            session.zid(),
            a.config.display()
        );
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .context("installing the SIGTERM handler")?;
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
        println!("teleop router: stopping");
        session
            .close()
            .await
            .map_err(|e| anyhow!("closing the router: {e}"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(file: &str, listen: &[&str]) -> RouterArgs {
        RouterArgs {
            config: std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file),
            listen: listen.iter().map(|s| s.to_string()).collect(),
        }
    }

    #[test]
    fn the_shipped_router_configurations_load_and_a_client_one_is_refused() {
        for f in ["zenoh/router.json5", "zenoh/router-tls.json5"] {
            let cfg = config(&args(f, &["tcp/127.0.0.1:17447"])).expect(f);
            assert_eq!(cfg.get_json("mode").expect("mode"), "\"router\"");
            assert_eq!(
                cfg.get_json("listen/endpoints").expect("listen"),
                "[\"tcp/127.0.0.1:17447\"]"
            );
        }
        let e = config(&args("zenoh/client.json5", &[])).expect_err("a client's configuration");
        assert!(e.to_string().contains("mode is \"client\""), "{e}");
        let e = config(&args("zenoh/no-such.json5", &[])).expect_err("a missing file");
        assert!(e.to_string().contains("no-such.json5"), "{e}");
    }
}

//! What `teleop up` starts: the programs beside this executable, the run's credentials kit
//! and a free loopback port.

use super::*;

/// The package selection every release build of the binaries uses: `cargo run --release -p
/// teleop` (the README's main command), the build below and the integration tests' harness.
/// Cargo unifies the features of shared dependencies over the packages it builds together,
/// and `teleop` depends on everything the three processes depend on, so building the three
/// with `teleop` among them reuses every dependency `cargo run -p teleop` just compiled
/// (built alone, the three would ask for fewer features and recompile about 20 crates).
pub const BIN_PACKAGES: [&str; 4] = [
    "teleop",
    "teleop-master",
    "teleop-slave",
    "teleop-channel-emulator",
];

/// Finds the three binaries beside this executable. Under `cargo run` (which builds only
/// `teleop`) missing ones are built first with the same profile and the same package
/// selection as [`BIN_PACKAGES`].
pub(crate) fn find_programs() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating this executable")?;
    let dir = exe
        .parent()
        .context("this executable has no directory")?
        .to_path_buf();
    let missing = |d: &Path| PROGRAMS.iter().any(|(_, p)| !d.join(p).is_file());
    if missing(&dir) {
        if let Some(cargo) = std::env::var_os("CARGO") {
            eprintln!("up: building teleop-master, teleop-slave and teleop-channel-emulator first");
            let mut c = Command::new(cargo);
            teleop_shell::process::without_package_env(&mut c);
            let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../Cargo.toml");
            c.arg("build").arg("--manifest-path").arg(manifest);
            for p in BIN_PACKAGES {
                c.args(["-p", p]);
            }
            if dir.file_name().is_some_and(|n| n == "release") {
                c.arg("--release");
            }
            let st = c.status().context("running cargo build")?;
            if !st.success() {
                bail!("cargo build of the three processes failed ({st})");
            }
        }
    }
    for (_, p) in PROGRAMS {
        if !dir.join(p).is_file() {
            bail!(
                "{p} not found beside {}: build the workspace's binaries first (cargo build --release --bins)",
                exe.display()
            );
        }
    }
    Ok(dir)
}

/// Writes a run's security kit into `dir` (peer topology, the ACL for `run_id`): TLS
/// certificates and configurations, or fresh user/password credentials. Returns `dir`
/// made absolute.
pub fn write_run_kit(
    dir: &Path,
    run_id: &str,
    endpoint: &str,
    tls: bool,
    transport: Transport,
) -> Result<PathBuf> {
    let auth = if tls {
        private_dir(dir)?;
        let dir = std::fs::canonicalize(dir)?;
        crate::commands::creds::make_certs(&dir, &[])?;
        Auth::Tls(CertFiles { dir })
    } else {
        Auth::UsrPwd(Credentials::generate()?)
    };
    let kit = Kit {
        run: run_id.to_string(),
        endpoint: endpoint.to_string(),
        auth,
        topology: Topology::Peer,
        transport,
    };
    write_kit(dir, &kit)
        .with_context(|| format!("writing the run's credentials into {}", dir.display()))
}

/// A free TCP port on 127.0.0.1 (the OS picks it; it is released just before use).
pub fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("finding a free port")?;
    Ok(l.local_addr()?.port())
}

//! `teleop creds` and `teleop certs`: a run's security kit, written by hand for processes
//! started by hand (`teleop up` makes one per run by itself).
//!
//! - `teleop creds --out DIR [--run-id R] [--endpoint tcp/HOST:PORT] [--router]`: fresh
//!   random passwords, the Zenoh dictionary `DIR/dictionary.txt` and one complete Zenoh
//!   configuration per identity (`DIR/master.json5`, `slave`, `emulator`, `observer`,
//!   `operator`); with `--router`, every process is a client and `DIR/router.json5` is the
//!   `zenohd` configuration holding the dictionary and the ACL.
//! - `teleop certs --out DIR [--host NAME]... [...]`: the same for mutual TLS: a CA and one
//!   certificate per identity (common name = identity; the emulator's and the router's
//!   also valid for localhost, 127.0.0.1 and every `--host`), and the configurations.
//!
//! Every file is 0600 in a 0700 directory; nothing secret is printed.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use teleop_common::keys::RunId;
use teleop_shell::security::{
    private_dir, write_kit, write_private, Auth, CertFiles, Credentials, Identity, Kit, Topology,
    IDENTITIES,
};
use teleop_shell::transport::Transport;

/// Options both commands share.
#[derive(clap::Args, Debug, Clone)]
pub struct KitArgs {
    /// Directory to write into (created 0700; files 0600).
    #[arg(long)]
    pub out: PathBuf,
    /// Run id the access-control list is written for (`*`: any run). The processes'
    /// default run id is `teleop`.
    #[arg(long, default_value = "teleop")]
    pub run_id: String,
    /// Listener endpoint written into every configuration (the emulator's, or with
    /// --router the router's). Default: tcp/127.0.0.1:7447 (`creds`), tls/localhost:7447
    /// (`certs`).
    #[arg(long)]
    pub endpoint: Option<String>,
    /// Every process is a client of a zenohd router: also write router.json5.
    #[arg(long)]
    pub router: bool,
    /// The Zenoh transport every configuration speaks: `stock` (Zenoh's default, which
    /// stock clients speak) or `lowlatency` (lockstep runs only: a process on the realtime
    /// clock refuses it; see docs/distributed.md, "Transport").
    #[arg(long, value_enum, default_value_t = Transport::Stock)]
    pub transport: Transport,
}

/// `teleop certs` options.
#[derive(clap::Args, Debug, Clone)]
pub struct CertsArgs {
    #[command(flatten)]
    pub kit: KitArgs,
    /// A host name or address the listener's certificate must also be valid for
    /// (repeatable; localhost and 127.0.0.1 always are).
    #[arg(long = "host", value_name = "NAME")]
    pub hosts: Vec<String>,
}

impl KitArgs {
    fn kit(&self, auth: Auth, default_endpoint: &str) -> Result<Kit> {
        if self.run_id != "*" {
            RunId::new(&self.run_id)?;
        }
        Ok(Kit {
            run: self.run_id.clone(),
            endpoint: self
                .endpoint
                .clone()
                .unwrap_or_else(|| default_endpoint.to_string()),
            auth,
            topology: if self.router {
                Topology::Router
            } else {
                Topology::Peer
            },
            transport: self.transport,
        })
    }
}

/// `teleop creds`.
pub fn run_creds(a: KitArgs) -> Result<()> {
    let kit = a.kit(Auth::UsrPwd(Credentials::generate()?), "tcp/127.0.0.1:7447")?;
    let dir = write_kit(&a.out, &kit).with_context(|| format!("writing {}", a.out.display()))?;
    print_kit(&dir, &kit);
    Ok(())
}

/// `teleop certs`.
pub fn run_certs(a: CertsArgs) -> Result<()> {
    private_dir(&a.kit.out)?;
    let dir = std::fs::canonicalize(&a.kit.out)
        .with_context(|| format!("resolving {}", a.kit.out.display()))?;
    make_certs(&dir, &a.hosts)?;
    let kit = a.kit.kit(
        Auth::Tls(CertFiles { dir: dir.clone() }),
        "tls/localhost:7447",
    )?;
    write_kit(&dir, &kit).with_context(|| format!("writing {}", dir.display()))?;
    print_kit(&dir, &kit);
    Ok(())
}

fn print_kit(dir: &Path, kit: &Kit) {
    println!(
        "wrote the security kit of run {} ({}) into {}:",
        kit.run,
        kit.endpoint,
        dir.display()
    );
    for who in IDENTITIES {
        println!("  {}/{}.json5", dir.display(), who.as_str());
    }
    if kit.topology == Topology::Router {
        println!("  {}/router.json5 (zenohd -c)", dir.display());
    }
    if kit.transport == Transport::LowLatency {
        println!(
            "the configurations speak Zenoh's low-latency transport: lockstep runs (--clock sim) only, and every client must load one of these files"
        );
    }
    println!("start each process with --zenoh-config <its file>; hand observers observer.json5");
}

/// Names a certificate is issued for, besides the identities.
const ROUTER_CERT: &str = "router";

/// Writes `ca.pem` and `<name>.pem`, `<name>-key.pem` for every identity and the router into
/// `dir` (0600 each). The listeners' certificates (emulator, router) are valid for
/// localhost, 127.0.0.1, ::1 and `hosts`. The CA's private key signs them all here and is
/// never written: whoever is handed the directory can use the identities in it, not mint
/// new ones (a new host or identity is a new kit).
pub fn make_certs(dir: &Path, hosts: &[String]) -> Result<()> {
    use rcgen::{
        BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer,
        KeyPair, KeyUsagePurpose,
    };
    let ca_key = KeyPair::generate().context("generating the CA key")?;
    let mut ca = CertificateParams::new(Vec::<String>::new())?;
    ca.distinguished_name
        .push(DnType::CommonName, "teleop run CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let ca_cert = ca.self_signed(&ca_key).context("signing the CA")?;
    let files = CertFiles { dir: dir.into() };
    write_private(&files.ca(), &ca_cert.pem())?;
    let issuer = Issuer::new(ca, ca_key);
    let names = IDENTITIES
        .iter()
        .map(|i| i.as_str())
        .chain(std::iter::once(ROUTER_CERT));
    for name in names {
        let listener = name == Identity::Emulator.as_str() || name == ROUTER_CERT;
        let sans: Vec<String> = if listener {
            ["localhost", "127.0.0.1", "::1"]
                .iter()
                .map(|s| s.to_string())
                .chain(hosts.iter().cloned())
                .collect()
        } else {
            vec![]
        };
        let mut p =
            CertificateParams::new(sans).with_context(|| format!("certificate names of {name}"))?;
        p.distinguished_name.push(DnType::CommonName, name);
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let key = KeyPair::generate().with_context(|| format!("generating {name}'s key"))?;
        let cert = p
            .signed_by(&key, &issuer)
            .with_context(|| format!("signing {name}'s certificate"))?;
        write_private(&files.cert(name), &cert.pem())?;
        write_private(&files.key(name), &key.serialize_pem())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A TLS kit holds the CA's certificate and one certificate and key per identity and
    /// the router, and nothing that can sign another: no CA private key.
    #[test]
    fn a_tls_kit_holds_no_key_that_can_mint_identities() {
        let dir = std::env::temp_dir().join(format!("teleop-certs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        private_dir(&dir).expect("dir");
        make_certs(&dir, &["h1".to_string()]).expect("certs");
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .expect("listing")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        let mut want = vec!["ca.pem".to_string()];
        for n in IDENTITIES
            .iter()
            .map(|i| i.as_str())
            .chain(std::iter::once(ROUTER_CERT))
        {
            want.push(format!("{n}.pem"));
            want.push(format!("{n}-key.pem"));
        }
        want.sort();
        assert_eq!(names, want);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

//! Who may join a run and what each may do: identities, credentials, the Zenoh access-control
//! list, the Zenoh configuration of every role, and the check that a process's configuration
//! is secure before it opens a session.
//!
//! A run has five identities: `master`, `slave` and `emulator` (the processes), `observer`
//! (may subscribe to every key of the run and query the sides' run descriptions, nothing
//! else) and `operator` (an observer that may also query the emulator's `channel/**` keys).
//! They authenticate with Zenoh user/password (the *peer profile*: the emulator listens and
//! holds the dictionary) or with TLS certificates whose common name is the identity (the
//! *TLS profile*). The listener (the emulator, or a `zenohd` router across hosts) enforces
//! [`acl`]: default deny, each identity allowed exactly the messages its role needs, on its
//! own run's keys. docs/security.md is the contract.

use crate::ShellError;
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use teleop_common::who::Participant;

/// One identity of a run (a Zenoh user name or a certificate common name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Identity {
    /// The master process.
    Master,
    /// The slave process.
    Slave,
    /// The channel emulator.
    Emulator,
    /// Read-only: subscribe and get.
    Observer,
    /// An observer that may also change the channel.
    Operator,
}

/// Every identity, in the order files are written.
pub const IDENTITIES: [Identity; 5] = [
    Identity::Master,
    Identity::Slave,
    Identity::Emulator,
    Identity::Observer,
    Identity::Operator,
];

impl Identity {
    /// The user name / common name: a participant's name, `observer` or `operator`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Master => Participant::Master.as_str(),
            Self::Slave => Participant::Slave.as_str(),
            Self::Emulator => Participant::Emulator.as_str(),
            Self::Observer => "observer",
            Self::Operator => "operator",
        }
    }

    /// Parses a name.
    pub fn parse(s: &str) -> Option<Self> {
        IDENTITIES.into_iter().find(|i| i.as_str() == s)
    }
}

impl From<Participant> for Identity {
    fn from(p: Participant) -> Self {
        match p {
            Participant::Master => Self::Master,
            Participant::Slave => Self::Slave,
            Participant::Emulator => Self::Emulator,
        }
    }
}

/// One ACL rule: `messages` on `keys` in one direction, allowed.
struct Rule {
    ingress: bool,
    messages: &'static [&'static str],
    keys: Vec<String>,
}

fn rule(ingress: bool, messages: &'static [&'static str], keys: &[&str], p: &str) -> Rule {
    Rule {
        ingress,
        messages,
        keys: keys.iter().map(|k| format!("{p}/{k}")).collect(),
    }
}

const LIVELINESS_FOLLOW: &[&str] = &["declare_liveliness_subscriber", "liveliness_query"];

/// Every kind of message the ACL knows.
const ALL_MESSAGES: &[&str] = &[
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
];

/// What `who` may send to the listener (ingress), on the run's keys under `p`
/// (`teleop/<run>`). What the listener passes on to `who` (egress) is anything of the run:
/// authorization is on what each identity may *do*; no identity is promised secrecy of the
/// run's samples (an observer may read all of them anyway). (Through a router with any
/// ACL, even one that allows everything, a forwarded message is held now and then; that is
/// why lockstep resends after a silence, `protocol::LOCKSTEP_RESEND`. Opening egress did not
/// change it.)
fn rules_of(who: Identity, p: &str) -> Vec<Rule> {
    use Identity::*;
    let side = |me: &str| {
        vec![
            rule(
                true,
                &["put"],
                &[&format!("state/{me}"), &format!("log/{me}")],
                p,
            ),
            rule(
                true,
                &["declare_subscriber"],
                &[&format!("inbox/{me}"), "control"],
                p,
            ),
            rule(
                true,
                &["declare_queryable", "reply"],
                &[&format!("run/{me}")],
                p,
            ),
            rule(true, &["liveliness_token"], &[&format!("alive/{me}")], p),
            rule(true, LIVELINESS_FOLLOW, &["alive/*"], p),
            rule(true, &["query"], &["clock"], p),
        ]
    };
    let observer = || {
        vec![
            rule(true, &["declare_subscriber"], &["**"], p),
            rule(true, &["query"], &["run/*"], p),
            rule(true, LIVELINESS_FOLLOW, &["alive/*"], p),
        ]
    };
    let mut rules = match who {
        Master => side("master"),
        Slave => side("slave"),
        Emulator => vec![
            rule(
                true,
                &["put"],
                &["inbox/master", "inbox/slave", "control", "channel/stats"],
                p,
            ),
            rule(
                true,
                &["declare_subscriber"],
                &["state/master", "state/slave"],
                p,
            ),
            rule(true, &["query"], &["run/*"], p),
            rule(
                true,
                &["declare_queryable", "reply"],
                &["channel/**", "clock"],
                p,
            ),
            rule(true, &["liveliness_token"], &["alive/emulator"], p),
            rule(true, LIVELINESS_FOLLOW, &["alive/*"], p),
        ],
        Observer => observer(),
        Operator => {
            let mut r = observer();
            r.push(rule(true, &["query"], &["channel/**"], p));
            r
        }
    };
    rules.push(rule(false, ALL_MESSAGES, &["**"], p));
    rules
}

/// How the listener tells identities apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubjectBy {
    /// Zenoh user/password authentication: the user name.
    Username,
    /// Mutual TLS: the certificate's common name.
    CommonName,
}

/// The `access_control` section for the run `run` (a run id, or `*` for any run): default
/// deny, one policy per identity.
pub fn acl(run: &str, by: SubjectBy) -> Value {
    let p = format!("{}/{run}", teleop_common::keys::PREFIX);
    let (mut rules, mut subjects, mut policies) = (vec![], vec![], vec![]);
    for who in IDENTITIES {
        let name = who.as_str();
        let mut ids = vec![];
        for (i, r) in rules_of(who, &p).into_iter().enumerate() {
            let id = format!("{name}-{i}");
            rules.push(json!({
                "id": id,
                "permission": "allow",
                "flows": [if r.ingress { "ingress" } else { "egress" }],
                "messages": r.messages,
                "key_exprs": r.keys,
            }));
            ids.push(id);
        }
        subjects.push(match by {
            SubjectBy::Username => json!({ "id": name, "usernames": [name] }),
            SubjectBy::CommonName => json!({ "id": name, "cert_common_names": [name] }),
        });
        policies.push(json!({ "id": name, "rules": ids, "subjects": [name] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// Random credentials: one password per identity.
#[derive(Clone)]
pub struct Credentials {
    passwords: Vec<(Identity, String)>,
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Credentials { .. }")
    }
}

/// `bytes` random bytes from the OS, as lowercase hex.
pub fn random_hex(bytes: usize) -> Result<String, ShellError> {
    use std::io::Read;
    let path = Path::new("/dev/urandom");
    let mut buf = vec![0u8; bytes];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut buf))
        .map_err(|source| ShellError::Io {
            path: path.into(),
            source,
        })?;
    Ok(buf.iter().map(|b| format!("{b:02x}")).collect())
}

impl Credentials {
    /// Fresh random passwords (128 bits each) for every identity.
    pub fn generate() -> Result<Self, ShellError> {
        let passwords = IDENTITIES
            .into_iter()
            .map(|i| Ok((i, random_hex(16)?)))
            .collect::<Result<_, ShellError>>()?;
        Ok(Self { passwords })
    }

    fn password(&self, who: Identity) -> &str {
        self.passwords
            .iter()
            .find(|(i, _)| *i == who)
            .map_or("", |(_, p)| p.as_str())
    }

    /// The Zenoh dictionary file's contents: `user:password` per line.
    pub fn dictionary(&self) -> String {
        self.passwords
            .iter()
            .map(|(i, p)| format!("{}:{p}\n", i.as_str()))
            .collect()
    }
}

/// The certificate files of the TLS profile (written by `teleop certs`).
#[derive(Debug, Clone)]
pub struct CertFiles {
    /// Directory holding `ca.pem`, `<identity>.pem` and `<identity>-key.pem`.
    pub dir: PathBuf,
}

impl CertFiles {
    /// The CA certificate.
    pub fn ca(&self) -> PathBuf {
        self.dir.join("ca.pem")
    }
    /// `who`'s certificate.
    pub fn cert(&self, who: &str) -> PathBuf {
        self.dir.join(format!("{who}.pem"))
    }
    /// `who`'s private key.
    pub fn key(&self, who: &str) -> PathBuf {
        self.dir.join(format!("{who}-key.pem"))
    }
}

/// How the links of a run are authenticated.
#[derive(Debug, Clone)]
pub enum Auth {
    /// User/password; the dictionary file is written beside the configurations.
    UsrPwd(Credentials),
    /// Mutual TLS with these certificates.
    Tls(CertFiles),
}

/// Where each role sits in the topology.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topology {
    /// No router: the emulator listens (and enforces the ACL), everyone else connects to it.
    Peer,
    /// Every process and client connects to a `zenohd` router that enforces the ACL.
    Router,
}

/// A run's security kit: what [`write_kit`] writes.
#[derive(Debug, Clone)]
pub struct Kit {
    /// Run id the ACL is written for (`*`: any run).
    pub run: String,
    /// The listener's endpoint (`tcp/...` for user/password, `tls/...` for TLS).
    pub endpoint: String,
    /// Authentication.
    pub auth: Auth,
    /// Who listens.
    pub topology: Topology,
    /// The transport every configuration of the kit speaks (the router's too).
    pub transport: crate::transport::Transport,
}

fn path_str(p: &Path) -> String {
    p.display().to_string()
}

/// The Zenoh configuration of `who` in `kit`, with the dictionary at `dictionary`.
pub fn config_of(kit: &Kit, who: Identity, dictionary: &Path) -> Value {
    let process = matches!(who, Identity::Master | Identity::Slave | Identity::Emulator);
    let listens = match kit.topology {
        Topology::Peer => who == Identity::Emulator,
        Topology::Router => false,
    };
    let mode = if process && kit.topology == Topology::Peer {
        "peer"
    } else {
        "client"
    };
    let endpoints = vec![kit.endpoint.clone()];
    let (listen, connect): (Vec<String>, Vec<String>) = if listens {
        (endpoints, vec![])
    } else {
        (vec![], endpoints)
    };
    // The stock transport, which stock clients and zenohd speak too; only the depth of
    // our real-time transmission queue differs, a local setting (see `session`).
    let mut transport = json!({
        "link": { "tx": { "queue": { "size": { "real_time": crate::transport::TX_QUEUE_REAL_TIME } } } },
    });
    if let Some(u) = kit.transport.unicast() {
        transport["unicast"] = u;
    }
    match &kit.auth {
        Auth::UsrPwd(c) => {
            let mut u = json!({ "user": who.as_str(), "password": c.password(who) });
            if listens {
                u["dictionary_file"] = json!(path_str(dictionary));
            }
            transport["auth"] = json!({ "usrpwd": u });
        }
        Auth::Tls(certs) => {
            let name = who.as_str();
            let mut tls = json!({
                "root_ca_certificate": path_str(&certs.ca()),
                "enable_mtls": true,
                "verify_name_on_connect": true,
            });
            if listens {
                tls["listen_certificate"] = json!(path_str(&certs.cert(name)));
                tls["listen_private_key"] = json!(path_str(&certs.key(name)));
            } else {
                tls["connect_certificate"] = json!(path_str(&certs.cert(name)));
                tls["connect_private_key"] = json!(path_str(&certs.key(name)));
            }
            transport["link"]["protocols"] = json!(["tls"]);
            transport["link"]["tls"] = tls;
        }
    }
    let mut c = json!({
        "mode": mode,
        "listen": { "endpoints": listen },
        "connect": {
            "endpoints": connect,
            "retry": crate::transport::connect_retry(),
        },
        // Explicit endpoints only; gossip connects to nobody, so the sides never link to
        // each other (everything goes through the emulator).
        "scouting": { "multicast": { "enabled": false }, "gossip": { "autoconnect": [] } },
        "transport": transport,
    });
    if listens {
        let by = match kit.auth {
            Auth::UsrPwd(_) => SubjectBy::Username,
            Auth::Tls(_) => SubjectBy::CommonName,
        };
        c["access_control"] = acl(&kit.run, by);
    }
    c
}

/// The configuration of a `zenohd` router enforcing the kit's ACL (router topology).
pub fn router_config(kit: &Kit, dictionary: &Path) -> Value {
    let mut c = config_of(
        &Kit {
            topology: Topology::Peer,
            ..kit.clone()
        },
        Identity::Emulator,
        dictionary,
    );
    c["mode"] = json!("router");
    // zenohd turns the admin space on whatever the file says (its command line sets
    // `adminspace.enabled`); these permissions, which it honours, close it to every
    // client (the ACL denies `@/**` too).
    c["adminspace"] = json!({ "permissions": { "read": false, "write": false } });
    if let Auth::Tls(certs) = &kit.auth {
        c["transport"]["link"]["tls"]["listen_certificate"] =
            json!(path_str(&certs.cert("router")));
        c["transport"]["link"]["tls"]["listen_private_key"] = json!(path_str(&certs.key("router")));
    }
    if let Auth::UsrPwd(_) = &kit.auth {
        // The router authenticates others; it presents no user of its own.
        c["transport"]["auth"]["usrpwd"] = json!({ "dictionary_file": path_str(dictionary) });
    }
    c
}

/// Writes a file only its owner can read (0600), replacing what was there.
pub fn write_private(path: &Path, text: &str) -> Result<(), ShellError> {
    use std::os::unix::fs::OpenOptionsExt;
    let io = |source| ShellError::Io {
        path: path.into(),
        source,
    };
    // Unlink first: an existing file keeps its old mode under O_TRUNC.
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io(e)),
    }
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .map_err(io)?;
    f.write_all(text.as_bytes()).map_err(io)
}

/// Creates `dir` (and parents) with mode 0700 for the last component.
pub fn private_dir(dir: &Path) -> Result<(), ShellError> {
    use std::os::unix::fs::PermissionsExt;
    let io = |source| ShellError::Io {
        path: dir.into(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(io)?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700)).map_err(io)
}

/// The file name of `who`'s configuration in a kit directory.
pub fn config_file(who: Identity) -> String {
    format!("{}.json5", who.as_str())
}

/// Name of the dictionary file in a kit directory.
pub const DICTIONARY_FILE: &str = "dictionary.txt";
/// Name of the router configuration in a kit directory (router topology).
pub const ROUTER_FILE: &str = "router.json5";

/// Writes the kit into `dir` (0700): the dictionary (user/password), one configuration per
/// identity and, for the router topology, `router.json5`; every file 0600. Returns `dir`
/// made absolute, so the configurations' paths work from any directory.
pub fn write_kit(dir: &Path, kit: &Kit) -> Result<PathBuf, ShellError> {
    private_dir(dir)?;
    let dir = std::fs::canonicalize(dir).map_err(|source| ShellError::Io {
        path: dir.into(),
        source,
    })?;
    let dictionary = dir.join(DICTIONARY_FILE);
    if let Auth::UsrPwd(c) = &kit.auth {
        write_private(&dictionary, &c.dictionary())?;
    }
    let header = |what: &str| {
        format!(
            "// teleop {what}: run {}, endpoint {}. Secret: keep it 0600.\n",
            kit.run, kit.endpoint
        )
    };
    for who in IDENTITIES {
        let text = serde_json::to_string_pretty(&config_of(kit, who, &dictionary))
            .map_err(|e| ShellError::Report(e.to_string()))?;
        let what = format!("Zenoh configuration of {}", who.as_str());
        write_private(&dir.join(config_file(who)), &(header(&what) + &text + "\n"))?;
    }
    if kit.topology == Topology::Router {
        let text = serde_json::to_string_pretty(&router_config(kit, &dictionary))
            .map_err(|e| ShellError::Report(e.to_string()))?;
        write_private(
            &dir.join(ROUTER_FILE),
            &(header("zenohd configuration") + &text + "\n"),
        )?;
    }
    Ok(dir)
}

fn json_at(c: &zenoh::Config, key: &str) -> Value {
    c.get_json(key)
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or(Value::Null)
}

fn endpoints(c: &zenoh::Config, key: &str) -> Vec<String> {
    let strings = |v: Value| -> Vec<String> {
        v.as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|e| e.as_str().map(str::to_string))
                    .collect()
            })
            .unwrap_or_default()
    };
    match json_at(c, key) {
        // Per-mode endpoints ({ router: [...], peer: [...], client: [...] }, zenoh's
        // defaults): the entry of this configuration's mode.
        Value::Object(mut m) => {
            let mode = json_at(c, "mode");
            let mode = mode.as_str().unwrap_or("peer");
            strings(m.remove(mode).unwrap_or(Value::Null))
        }
        v => strings(v),
    }
}

/// Checks that `c` authenticates every link it makes or accepts and, when it listens,
/// authorizes with an ACL. `Err` says what is missing (the caller adds how to fix it).
pub fn check_secure(c: &zenoh::Config) -> Result<(), String> {
    let listen = endpoints(c, "listen/endpoints");
    let connect = endpoints(c, "connect/endpoints");
    let mtls = json_at(c, "transport/link/tls/enable_mtls") == Value::Bool(true);
    let all_tls = |eps: &[String]| !eps.is_empty() && eps.iter().all(|e| e.starts_with("tls/"));
    let set = |k: &str| !json_at(c, k).is_null();
    if !listen.is_empty() {
        let authenticated = set("transport/auth/usrpwd/dictionary_file")
            || (mtls && all_tls(&listen) && set("transport/link/tls/root_ca_certificate"));
        if !authenticated {
            return Err(format!(
                "it listens on {listen:?} without authentication (no transport.auth.usrpwd.dictionary_file, no mutual TLS on every endpoint)"
            ));
        }
        if json_at(c, "access_control/enabled") != Value::Bool(true) {
            return Err(format!(
                "it listens on {listen:?} without an access-control list (access_control.enabled)"
            ));
        }
    }
    if !connect.is_empty() {
        let authenticated = (set("transport/auth/usrpwd/user")
            && set("transport/auth/usrpwd/password"))
            || (mtls && all_tls(&connect) && set("transport/link/tls/connect_certificate"));
        if !authenticated {
            return Err(format!(
                "it connects to {connect:?} without credentials (no transport.auth.usrpwd user and password, no TLS client certificate)"
            ));
        }
    }
    if listen.is_empty() && connect.is_empty() {
        return Err("it neither listens nor connects anywhere".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rules_for(acl: &Value, who: &str) -> Vec<Value> {
        let ids: Vec<String> = acl["policies"]
            .as_array()
            .expect("policies")
            .iter()
            .find(|p| p["id"] == who)
            .expect("policy")["rules"]
            .as_array()
            .expect("rules")
            .iter()
            .map(|v| v.as_str().expect("id").to_string())
            .collect();
        acl["rules"]
            .as_array()
            .expect("rules")
            .iter()
            .filter(|r| ids.iter().any(|i| r["id"] == i.as_str()))
            .cloned()
            .collect()
    }

    /// Whether `who` may send `message` on `key` toward the listener, by the rules alone
    /// (exact keys or a trailing wildcard, enough for the keys used here).
    fn allowed(acl: &Value, who: &str, flow: &str, message: &str, key: &str) -> bool {
        rules_for(acl, who).iter().any(|r| {
            r["flows"]
                .as_array()
                .expect("flows")
                .iter()
                .any(|f| f == flow)
                && r["messages"]
                    .as_array()
                    .expect("m")
                    .iter()
                    .any(|m| m == message)
                && r["key_exprs"].as_array().expect("k").iter().any(|k| {
                    let k = k.as_str().expect("key");
                    k == key
                        || k.strip_suffix("/**").is_some_and(|p| key.starts_with(p))
                        || k.strip_suffix("/*").is_some_and(|p| {
                            key.strip_prefix(p)
                                .and_then(|r| r.strip_prefix('/'))
                                .is_some_and(|r| !r.contains('/'))
                        })
                })
        })
    }

    #[test]
    fn each_identity_may_put_only_its_own_keys() {
        let a = acl("r1", SubjectBy::Username);
        assert_eq!(a["default_permission"], "deny");
        let p = "teleop/r1";
        for (who, key, ok) in [
            ("master", "state/master", true),
            ("master", "state/slave", false),
            ("master", "inbox/slave", false),
            ("master", "control", false),
            ("master", "log/master", true),
            ("master", "log/slave", false),
            ("slave", "state/slave", true),
            ("slave", "log/slave", true),
            ("slave", "inbox/master", false),
            ("emulator", "channel/stats", true),
            ("emulator", "log/master", false),
            ("observer", "log/master", false),
            ("observer", "channel/stats", false),
            ("operator", "channel/stats", false),
            ("emulator", "inbox/slave", true),
            ("emulator", "inbox/master", true),
            ("emulator", "control", true),
            ("emulator", "state/master", false),
            ("observer", "inbox/slave", false),
            ("observer", "control", false),
            ("observer", "state/master", false),
            ("operator", "inbox/slave", false),
            ("operator", "control", false),
        ] {
            assert_eq!(
                allowed(&a, who, "ingress", "put", &format!("{p}/{key}")),
                ok,
                "{who} put {key}"
            );
        }
        // Nothing of another run.
        assert!(!allowed(
            &a,
            "master",
            "ingress",
            "put",
            "teleop/r2/state/master"
        ));
    }

    #[test]
    fn tokens_queryables_and_queries_are_each_identity_s_own() {
        let a = acl("r", SubjectBy::CommonName);
        let k = |s: &str| format!("teleop/r/{s}");
        assert!(allowed(
            &a,
            "master",
            "ingress",
            "liveliness_token",
            &k("alive/master")
        ));
        assert!(!allowed(
            &a,
            "master",
            "ingress",
            "liveliness_token",
            &k("alive/emulator")
        ));
        assert!(!allowed(
            &a,
            "observer",
            "ingress",
            "liveliness_token",
            &k("alive/emulator")
        ));
        assert!(allowed(
            &a,
            "slave",
            "ingress",
            "declare_queryable",
            &k("run/slave")
        ));
        assert!(!allowed(
            &a,
            "slave",
            "ingress",
            "declare_queryable",
            &k("run/master")
        ));
        assert!(!allowed(
            &a,
            "observer",
            "ingress",
            "declare_queryable",
            &k("run/master")
        ));
        assert!(allowed(
            &a,
            "observer",
            "ingress",
            "declare_subscriber",
            &k("state/master")
        ));
        assert!(allowed(
            &a,
            "observer",
            "ingress",
            "query",
            &k("run/master")
        ));
        assert!(!allowed(
            &a,
            "observer",
            "ingress",
            "query",
            &k("channel/config")
        ));
        assert!(allowed(
            &a,
            "operator",
            "ingress",
            "query",
            &k("channel/config")
        ));
        assert_eq!(a["subjects"][0]["cert_common_names"][0], "master");
    }

    fn kit(topology: Topology) -> Kit {
        Kit {
            run: "r".into(),
            endpoint: "tcp/127.0.0.1:7447".into(),
            auth: Auth::UsrPwd(Credentials::generate().expect("random")),
            topology,
            transport: crate::transport::Transport::Stock,
        }
    }

    fn zenoh_config(v: &Value) -> zenoh::Config {
        zenoh::Config::from_json5(&v.to_string()).expect("a valid zenoh configuration")
    }

    #[test]
    fn every_written_configuration_is_valid_and_secure() {
        let dict = Path::new("/nonexistent/dictionary.txt");
        for topology in [Topology::Peer, Topology::Router] {
            let k = kit(topology);
            for who in IDENTITIES {
                let c = zenoh_config(&config_of(&k, who, dict));
                assert_eq!(check_secure(&c), Ok(()), "{who:?} in {topology:?}");
            }
            let r = zenoh_config(&router_config(&k, dict));
            assert_eq!(check_secure(&r), Ok(()), "router");
        }
        let k = Kit {
            endpoint: "tls/127.0.0.1:7447".into(),
            auth: Auth::Tls(CertFiles {
                dir: "/certs".into(),
            }),
            ..kit(Topology::Peer)
        };
        for who in IDENTITIES {
            let v = config_of(&k, who, dict);
            // The stock transport, with the deeper real-time queue, TLS or not.
            assert_eq!(
                v["transport"]["link"]["tx"]["queue"]["size"]["real_time"],
                crate::transport::TX_QUEUE_REAL_TIME
            );
            assert!(v["transport"]["unicast"].is_null(), "{v}");
            let c = zenoh_config(&v);
            assert_eq!(check_secure(&c), Ok(()), "{who:?} with TLS");
        }
    }

    /// Every file a kit holds reads as Zenoh's own reader reads it; other JSON5 too, and a
    /// bad file gets Zenoh's error.
    #[test]
    fn configuration_files_read_as_zenohs_reader_reads_them() {
        let dir = std::env::temp_dir().join(format!("teleop-read-config-{}", std::process::id()));
        let as_zenoh = |p: &Path, json: bool| {
            let text = std::fs::read_to_string(p).expect("read");
            assert_eq!(
                crate::session::plain_json_config(&text).is_some(),
                json,
                "{}: read as JSON",
                p.display()
            );
            let ours = crate::session::read_config_file(p).expect("our reader");
            let theirs = zenoh::Config::from_file(p).expect("zenoh's reader");
            assert_eq!(
                serde_json::to_value(&*ours).expect("serialisable"),
                serde_json::to_value(&*theirs).expect("serialisable"),
                "{}",
                p.display()
            );
        };
        let tls = Kit {
            endpoint: "tls/127.0.0.1:7447".into(),
            auth: Auth::Tls(CertFiles {
                dir: "/certs".into(),
            }),
            ..kit(Topology::Peer)
        };
        let low = Kit {
            transport: crate::transport::Transport::LowLatency,
            ..kit(Topology::Router)
        };
        for k in [kit(Topology::Peer), kit(Topology::Router), tls, low] {
            let _ = std::fs::remove_dir_all(&dir);
            let d = write_kit(&dir, &k).expect("kit");
            let mut files = 0;
            for e in std::fs::read_dir(&d).expect("kit dir") {
                let p = e.expect("entry").path();
                if p.extension().is_some_and(|x| x == "json5") {
                    as_zenoh(&p, true);
                    files += 1;
                }
            }
            assert!(files >= IDENTITIES.len(), "{files} files");
        }
        // JSON5 proper (comments inside, unquoted keys, a trailing comma): Zenoh's reader.
        let p = dir.join("hand.json5");
        std::fs::write(
            &p,
            "// by hand\n{ mode: 'peer', /* inside */ listen: { endpoints: ['tcp/127.0.0.1:7447',] } }\n",
        )
        .expect("write");
        as_zenoh(&p, false);
        // Plain JSON with a comment line, as a kit writes it, and a `.json` name.
        let p = dir.join("plain.json");
        std::fs::write(&p, "// a\n  // b\n{\"mode\": \"client\"}").expect("write");
        as_zenoh(&p, true);
        for (name, text) in [
            ("broken.json5", "{\"mode\": "),
            ("invalid.json5", "{\"mode\": \"nobody\"}"),
            ("empty.json5", ""),
            ("named.txt", "{\"mode\": \"peer\"}"),
        ] {
            let p = dir.join(name);
            std::fs::write(&p, text).expect("write");
            let ours = crate::session::read_config_file(&p)
                .expect_err(name)
                .to_string();
            let theirs = zenoh::Config::from_file(&p).expect_err(name).to_string();
            assert!(ours.contains(&theirs), "{name}: {ours} / {theirs}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_low_latency_kit_says_so_everywhere_and_stays_secure() {
        let dict = Path::new("/nonexistent/dictionary.txt");
        for topology in [Topology::Peer, Topology::Router] {
            let k = Kit {
                transport: crate::transport::Transport::LowLatency,
                ..kit(topology)
            };
            let mut all: Vec<Value> = IDENTITIES.iter().map(|w| config_of(&k, *w, dict)).collect();
            all.push(router_config(&k, dict));
            for v in all {
                assert_eq!(v["transport"]["unicast"]["lowlatency"], true, "{v}");
                assert_eq!(v["transport"]["unicast"]["qos"]["enabled"], false, "{v}");
                let c = zenoh_config(&v);
                assert_eq!(check_secure(&c), Ok(()), "{topology:?}");
            }
        }
    }

    #[test]
    fn insecure_configurations_are_refused() {
        let c = |s: &str| zenoh::Config::from_json5(s).expect("config");
        let e = check_secure(&c(
            r#"{ mode: "peer", listen: { endpoints: ["tcp/127.0.0.1:7447"] } }"#,
        ));
        assert!(e.is_err_and(|e| e.contains("without authentication")));
        let e = check_secure(&c(
            r#"{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7447"] } }"#,
        ));
        assert!(e.is_err_and(|e| e.contains("without credentials")));
        // A dictionary but no ACL.
        let e = check_secure(&c(
            r#"{ mode: "peer", listen: { endpoints: ["tcp/127.0.0.1:7447"] },
                 transport: { auth: { usrpwd: { dictionary_file: "/d" } } } }"#,
        ));
        assert!(e.is_err_and(|e| e.contains("access-control")));
        // TLS without mTLS is not authentication of the clients.
        let e = check_secure(&c(
            r#"{ mode: "peer", listen: { endpoints: ["tls/127.0.0.1:7447"] },
                 access_control: { enabled: true },
                 transport: { link: { tls: { root_ca_certificate: "/ca.pem" } } } }"#,
        ));
        assert!(e.is_err());
    }

    #[test]
    fn credentials_are_random_and_never_printed() {
        let (a, b) = (
            Credentials::generate().expect("random"),
            Credentials::generate().expect("random"),
        );
        assert_ne!(a.dictionary(), b.dictionary());
        assert_eq!(a.dictionary().lines().count(), 5);
        assert!(a
            .dictionary()
            .lines()
            .all(|l| l.len() == l.find(':').unwrap_or(0) + 33));
        assert_eq!(format!("{a:?}"), "Credentials { .. }");
    }
}

#[cfg(test)]
mod shipped {
    use super::*;

    /// The shipped multi-host router configuration carries exactly the ACL this module
    /// writes (for any run id), so the two cannot drift apart.
    #[test]
    fn the_shipped_tls_router_config_has_the_acl() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/zenoh/router-tls.json5");
        let text = std::fs::read_to_string(&path).expect("router-tls.json5");
        let body: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n");
        let mut v: Value = serde_json::from_str(&body).expect("plain JSON below the comments");
        if std::env::var_os("TELEOP_BLESS").is_some() {
            // `TELEOP_BLESS=1 cargo test -p teleop-shell shipped_tls`: rewrites the ACL.
            v["access_control"] = acl("*", SubjectBy::CommonName);
            let comments: Vec<&str> = text
                .lines()
                .filter(|l| l.trim_start().starts_with("//"))
                .collect();
            let pretty = serde_json::to_string_pretty(&v).expect("JSON");
            std::fs::write(&path, format!("{}\n{pretty}\n", comments.join("\n")))
                .expect("writing router-tls.json5");
        }
        assert_eq!(v["access_control"], acl("*", SubjectBy::CommonName));
        assert_eq!(v["mode"], "router");
        let c = zenoh::Config::from_file(&path).expect("a zenoh configuration");
        assert_eq!(check_secure(&c), Ok(()));
    }
}

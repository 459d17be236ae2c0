//! The foreign clients the tests run: Python (`eclipse-zenoh`, `mcap`, `websockets`) and
//! Node (the Foxglove client library), installed under `target/` on first use, and the
//! documentation's snippets they run.

use super::*;

/// The Python interpreter of the test clients' virtual environment, `target/py-clients`,
/// made on first use with the pinned packages of [`PYTHON_PACKAGES`] from the Python
/// registry. Panics (the test fails) when it cannot be made: a test whose client is missing
/// fails, it does not skip.
pub fn python() -> PathBuf {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| {
        let env = workspace().join("target/py-clients");
        let py = env.join("bin/python");
        let marker = env.join(format!("installed-{}", PYTHON_PACKAGES.join("+")));
        if marker.is_file() && py.is_file() {
            return py;
        }
        let run = |c: &mut Command, what: &str| {
            let st = c.status().unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(st.success(), "{what} failed ({st})");
        };
        run(
            Command::new("python3").args(["-m", "venv"]).arg(&env),
            "python3 -m venv target/py-clients",
        );
        run(
            Command::new(&py)
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                ])
                .args(PYTHON_PACKAGES),
            "pip install of the test clients",
        );
        std::fs::write(&marker, "").expect("writing the install marker");
        py
    })
    .clone()
}

/// The Python packages the foreign-client tests use, pinned, and Pinocchio (`pin`, with the
/// `numpy` it runs on) for the dynamics check of `tests/tests/dynamics.rs`.
pub const PYTHON_PACKAGES: &[&str] = &[
    "eclipse-zenoh==1.10.2",
    "mcap==1.6.0",
    "websockets==15.0.1",
    "pin==4.1.0",
    "numpy==2.2.6",
];

/// The Node packages of the Foxglove client test, pinned: the protocol's own client
/// library and the WebSocket it runs over.
pub const NODE_PACKAGES: &[&str] = &["@foxglove/ws-protocol@0.8.0", "ws@8.18.3"];

/// `target/node-clients/node_modules`, made on first use with [`NODE_PACKAGES`] from the
/// npm registry (what `NODE_PATH` must be for `tests/clients/*.cjs`). Panics (the test
/// fails) when it cannot be made.
pub fn node_modules() -> PathBuf {
    static NM: OnceLock<PathBuf> = OnceLock::new();
    NM.get_or_init(|| {
        let root = workspace().join("target/node-clients");
        let nm = root.join("node_modules");
        let marker = root.join(format!(
            "installed-{}",
            NODE_PACKAGES.join("+").replace('/', "_")
        ));
        if marker.is_file() && nm.is_dir() {
            return nm;
        }
        std::fs::create_dir_all(&root).expect("creating target/node-clients");
        // A package.json of our own, so npm installs here and nowhere above.
        std::fs::write(
            root.join("package.json"),
            "{\"name\": \"teleop-test-clients\", \"private\": true}\n",
        )
        .expect("writing package.json");
        let st = Command::new("npm")
            .current_dir(&root)
            .args([
                "install",
                "--no-audit",
                "--no-fund",
                "--silent",
                "--no-save",
            ])
            .args(NODE_PACKAGES)
            .status()
            .unwrap_or_else(|e| {
                panic!("npm install of the Foxglove client: {e} (is Node installed?)")
            });
        assert!(
            st.success(),
            "npm install of the Foxglove client failed ({st})"
        );
        std::fs::write(&marker, "").expect("writing the install marker");
        nm
    })
    .clone()
}

/// The Python block after the HTML comment `<!-- MARKER:start -->` in the documentation:
/// the snippets the tests run as they stand (`impair-snippet` in `docs/channel.md`,
/// `observer-snippet` and `stock-snippet` in `docs/security.md`). The marker is looked for
/// in `README.md` and in every `docs/*.md` page; it must occur exactly once over all of
/// them, else this panics, naming the pages that hold it.
pub fn readme_snippet(marker: &str) -> String {
    let tag = format!("<!-- {marker}:start -->");
    let ws = workspace();
    let mut pages = vec![ws.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(ws.join("docs"))
        .unwrap_or_else(|e| panic!("reading {}: {e}", ws.join("docs").display()))
        .filter_map(|entry| entry.ok().map(|entry| entry.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    pages.extend(docs);
    let mut found = Vec::new();
    for page in &pages {
        let text = std::fs::read_to_string(page)
            .unwrap_or_else(|e| panic!("reading {}: {e}", page.display()));
        for (at, _) in text.match_indices(&tag) {
            found.push((page.clone(), text[at..].to_string()));
        }
    }
    let (page, from) = match found.as_slice() {
        [one] => one,
        [] => panic!("no {tag} in README.md or docs/*.md"),
        many => panic!(
            "{tag} occurs {} times, expected once: {}",
            many.len(),
            many.iter()
                .map(|(p, _)| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    from.split("```python\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .unwrap_or_else(|| panic!("no python block after {tag} in {}", page.display()))
        .to_string()
}

//! `teleop report` and `teleop sweep` end to end: the files exist and are real pictures
//! and tables, not empty shells.
//!
//! Runs the built binary on short scenarios in unique temporary directories.

use std::path::{Path, PathBuf};
use std::process::Command;

const TELEOP: &str = env!("CARGO_BIN_EXE_teleop");

/// A fresh directory under the system temp dir, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let p =
            std::env::temp_dir().join(format!("teleop-test-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&p).expect("create temp dir");
        Self(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn teleop(args: &[&str]) -> std::process::Output {
    let out = Command::new(TELEOP)
        .args(args)
        .output()
        .expect("run teleop");
    assert!(
        out.status.success(),
        "teleop {args:?} failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Decodes a PNG and checks it is a picture: several colours, a fair share of ink.
fn check_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
        "{}: no PNG signature",
        path.display()
    );
    let decoder = png::Decoder::new(std::io::Cursor::new(&bytes));
    let mut reader = decoder
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        info.width >= 600 && info.height >= 400,
        "{}: {}×{}",
        path.display(),
        info.width,
        info.height
    );
    let channels = info.color_type.samples();
    assert!(channels >= 3, "{}: {:?}", path.display(), info.color_type);
    let px = &buf[..info.buffer_size()];
    let mut colours = std::collections::HashSet::new();
    let mut ink = 0usize;
    let mut total = 0usize;
    for p in px.chunks_exact(channels) {
        let rgb = (p[0], p[1], p[2]);
        colours.insert(rgb);
        if rgb != (255, 255, 255) {
            ink += 1;
        }
        total += 1;
    }
    let frac = ink as f64 / total as f64;
    assert!(
        colours.len() > 16,
        "{}: only {} colours",
        path.display(),
        colours.len()
    );
    assert!(
        frac > 0.01 && frac < 0.9,
        "{}: {:.1}% non-white pixels",
        path.display(),
        100.0 * frac
    );
}

/// Checks an SVG is a whole document with drawn shapes (`shape`: an element name such as
/// `<polyline`) and text.
fn check_svg(path: &Path, shape: &str) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let t = text.trim();
    assert!(
        t.starts_with("<svg") && t.ends_with("</svg>"),
        "{}: not an SVG document",
        path.display()
    );
    assert!(t.contains(shape), "{}: no {shape} element", path.display());
    assert!(
        t.matches("<text").count() >= 5,
        "{}: hardly any text",
        path.display()
    );
    // Every element that opens is closed: a cheap well-formedness check.
    assert_eq!(
        t.matches("<text").count(),
        t.matches("</text>").count(),
        "{}",
        path.display()
    );
}

const FIGURES: [&str; 7] = [
    "joint_angles",
    "joint_velocities",
    "sync_error",
    "estimates",
    "torques",
    "contact_force",
    "poses",
];

#[test]
fn report_writes_every_figure_as_real_png_and_svg() {
    let tmp = TempDir::new("report");
    let run = tmp.0.join("run");
    let run_s = run.to_str().expect("utf-8 temp path");
    teleop(&["sim", "--quiet", "--set", "duration_s=1.5", "--out", run_s]);
    let out = teleop(&["report", run_s]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("14 files"), "{stdout}");
    for f in FIGURES {
        check_png(&run.join("figures").join(format!("{f}.png")));
        check_svg(&run.join("figures").join(format!("{f}.svg")), "<polyline");
    }
}

#[test]
fn report_draws_an_arm_from_urdf_through_its_joint_frames_in_space() {
    let tmp = TempDir::new("report-panda");
    let run = tmp.0.join("run");
    let run_s = run.to_str().expect("utf-8 temp path");
    let scn = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/panda-contact.toml");
    // 4 s: the slave's tool is on the table from 2.87 s.
    teleop(&[
        "sim",
        "--quiet",
        "--scenario",
        scn,
        "--set",
        "duration_s=4",
        "--out",
        run_s,
    ]);
    let out = teleop(&["report", run_s]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("14 files"), "{stdout}");
    for f in FIGURES {
        check_png(&run.join("figures").join(format!("{f}.png")));
        check_svg(&run.join("figures").join(format!("{f}.svg")), "<polyline");
    }
    let svg = |f: &str| {
        std::fs::read_to_string(run.join("figures").join(format!("{f}.svg"))).expect("svg")
    };
    // Seven joints, the side view, the plane, the base-parameter error, the normal force.
    let angles = svg("joint_angles");
    assert!(
        angles.contains("slave q7") && !angles.contains("q8"),
        "q1..q7"
    );
    let poses = svg("poses");
    assert!(poses.contains("z [m]") && poses.contains("plane n = [0, 0, 1]"));
    assert!(svg("estimates").contains("39 base parameters"));
    assert!(svg("contact_force").contains("normal F·n"));
    assert!(svg("sync_error").contains("max_j |e_j|"));
    // The Panda's logs beside the paper's scenario.toml: refused, not drawn as two links.
    let paper = tmp.0.join("paper");
    let paper_s = paper.to_str().expect("utf-8");
    teleop(&[
        "sim",
        "--quiet",
        "--set",
        "duration_s=0.1",
        "--out",
        paper_s,
    ]);
    std::fs::copy(paper.join("scenario.toml"), run.join("scenario.toml")).expect("copy");
    std::fs::remove_file(run.join("summary.json")).expect("rm");
    let out = Command::new(TELEOP)
        .args(["report", run_s])
        .output()
        .expect("run");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("master.csv: its 97 columns are not those of the run's arm (2 joints, 3 parameters: 24 columns"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn report_on_a_bad_directory_is_a_clear_error() {
    let tmp = TempDir::new("report-bad");
    let missing = tmp.0.join("nothing-here");
    let out = Command::new(TELEOP)
        .args(["report", missing.to_str().expect("utf-8")])
        .output()
        .expect("run");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a run directory"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // A log without the standard columns names the missing one.
    std::fs::write(tmp.0.join("master.csv"), "t,q1\n0,0\n").expect("write");
    std::fs::write(tmp.0.join("slave.csv"), "t,q1\n0,0\n").expect("write");
    let out = Command::new(TELEOP)
        .args(["report", tmp.0.to_str().expect("utf-8")])
        .output()
        .expect("run");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no column `q2`"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn tiny_sweep_writes_one_row_per_point_and_heat_maps() {
    let tmp = TempDir::new("sweep");
    let out = tmp.0.join("sweep");
    teleop(&[
        "sweep",
        "--set",
        "duration_s=1",
        "--grid",
        "controller.kind=acgt,pd",
        "--grid",
        "channel.delay_ms=0,50",
        "--jobs",
        "2",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let csv = std::fs::read_to_string(out.join("results.csv")).expect("results.csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 5, "header + 4 points:\n{csv}");
    let header: Vec<&str> = lines[0].split(',').collect();
    for col in [
        "controller.kind",
        "channel.delay_ms",
        "settle_0_2deg_s",
        "did_not_settle",
        "diverged",
    ] {
        assert!(header.contains(&col), "no {col} in {header:?}");
    }
    // First axis slowest; every point ran without error.
    let err_col = header
        .iter()
        .position(|h| *h == "error")
        .expect("error column");
    for (i, (kind, delay)) in [("acgt", "0"), ("acgt", "50"), ("pd", "0"), ("pd", "50")]
        .iter()
        .enumerate()
    {
        let f: Vec<&str> = lines[i + 1].split(',').collect();
        assert_eq!((f[1], f[2]), (*kind, *delay), "{}", lines[i + 1]);
        assert_eq!(f[err_col], "", "{}", lines[i + 1]);
    }
    let md = std::fs::read_to_string(out.join("results.md")).expect("results.md");
    assert!(
        md.contains("| controller.kind \\ channel.delay_ms |"),
        "{md}"
    );
    let map = "heatmap_settle-0.2_controller.kind_x_channel.delay_ms";
    check_png(&out.join(format!("{map}.png")));
    check_svg(&out.join(format!("{map}.svg")), "<rect");
}

/// The columns of a results.csv but `run_s` (the only one that varies between runs).
fn without_run_s(csv: &str) -> Vec<Vec<String>> {
    let header: Vec<&str> = csv.lines().next().unwrap_or("").split(',').collect();
    let skip = header
        .iter()
        .position(|h| *h == "run_s")
        .expect("run_s column");
    csv.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != skip)
                .map(|(_, f)| f.to_string())
                .collect()
        })
        .collect()
}

#[test]
fn sharded_sweep_merges_into_the_unsharded_result() {
    let tmp = TempDir::new("shards");
    let grid = [
        "--set",
        "duration_s=1",
        "--grid",
        "controller.kind=acgt,pd,cac",
        "--grid",
        "channel.delay_ms=0,50,750",
        "--grid",
        "channel.loss_p=0,0.5",
    ];
    let dir = |name: &str| tmp.0.join(name).to_str().expect("utf-8").to_string();
    let run = |extra: &[&str], out: &str| {
        let mut a = vec!["sweep"];
        a.extend(grid);
        a.extend(extra);
        a.extend(["--out", out]);
        teleop(&a);
    };
    run(&[], &dir("whole"));
    for k in 1..=4 {
        run(&["--shard", &format!("{k}/4")], &dir(&format!("s{k}")));
    }
    // Each shard holds its slice only: 18 points over 4 shards, 5 + 5 + 4 + 4.
    let rows = |d: &str| {
        std::fs::read_to_string(Path::new(d).join("results.csv"))
            .expect("results.csv")
            .lines()
            .count()
            - 1
    };
    let sizes: Vec<usize> = (1..=4).map(|k| rows(&dir(&format!("s{k}")))).collect();
    assert_eq!(sizes, [5, 5, 4, 4]);
    let shards: Vec<String> = (1..=4).map(|k| dir(&format!("s{k}"))).collect();
    let mut a = vec!["sweep", "merge", "--out"];
    let merged = dir("merged");
    a.push(&merged);
    a.extend(shards.iter().map(String::as_str));
    teleop(&a);
    let read = |d: &str, f: &str| std::fs::read_to_string(Path::new(d).join(f)).expect(f);
    assert_eq!(
        without_run_s(&read(&merged, "results.csv")),
        without_run_s(&read(&dir("whole"), "results.csv"))
    );
    // The same heat maps, byte for byte (their data comes from the same summaries).
    let maps = |d: &str| {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d)
            .expect("dir")
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "svg"))
            .collect();
        v.sort();
        v
    };
    let (m, w) = (maps(&merged), maps(&dir("whole")));
    assert!(!w.is_empty() && m.len() == w.len(), "{m:?} vs {w:?}");
    for (a, b) in m.iter().zip(&w) {
        assert_eq!(
            std::fs::read(a).expect("svg"),
            std::fs::read(b).expect("svg"),
            "{a:?}"
        );
    }
    // A shard missing, or given twice: refused, naming the problem.
    for bad in [&shards[..3], &[shards[0].clone(), shards[0].clone()][..]] {
        let mut a = vec![
            "sweep".to_string(),
            "merge".into(),
            "--out".into(),
            dir("bad"),
        ];
        a.extend(bad.iter().cloned());
        let out = Command::new(TELEOP).args(&a).output().expect("run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{err}");
        assert!(
            err.contains("in none of the shards") || err.contains("more than one shard"),
            "{err}"
        );
    }
}

#[test]
fn report_on_logs_of_unequal_length_says_so_and_does_not_panic() {
    let tmp = TempDir::new("report-truncated");
    let run = tmp.0.join("run");
    let run_s = run.to_str().expect("utf-8");
    teleop(&["sim", "--quiet", "--set", "duration_s=2", "--out", run_s]);
    // A master log cut off after 1000 rows, mid-line.
    let text = std::fs::read_to_string(run.join("master.csv")).expect("log");
    let cut: String = text.lines().take(1001).collect::<Vec<_>>().join("\n") + "\n0.1,0.";
    std::fs::write(run.join("master.csv"), cut).expect("write");
    let out = Command::new(TELEOP)
        .args(["report", run_s])
        .output()
        .expect("run");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    // The cut line is malformed: a clear error naming the file and line, or a report that
    // says the logs are unequal.
    if out.status.success() {
        assert!(stdout.contains("INCOMPLETE"), "{stdout}");
    } else {
        assert!(stderr.contains("master.csv"), "{stderr}");
    }
    // Whole lines only: the report runs and says INCOMPLETE.
    let whole: String = text.lines().take(1001).collect::<Vec<_>>().join("\n") + "\n";
    std::fs::write(run.join("master.csv"), whole).expect("write");
    let out = teleop(&["report", run_s]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("INCOMPLETE: master.csv has 1000 rows and slave.csv has 2000"),
        "{stdout}"
    );
}

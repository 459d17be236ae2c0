//! `teleop bench --what sweep`: the 120-point sweep in-process and `--distributed`, with
//! the stock and the low-latency transport.

use super::*;

/// `teleop bench --what sweep`: the 120-point sweep of docs/studies.md ("Sweeps") (6 controllers × 5 delays × 4
/// loss rates of paper-free) in-process, `--distributed` and `--distributed --transport
/// lowlatency`, in one invocation.
pub(super) fn bench_sweep() -> Result<()> {
    let exe = std::env::current_exe().context("locating the teleop executable")?;
    let ws = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let tmp = scratch_dir("sweep");
    let grid = [
        "--grid",
        "controller.kind=acgt,ac,cac,pd,wave,tdpa",
        "--grid",
        "channel.delay_ms=0,100,250,500,750",
        "--grid",
        "channel.loss_p=0,0.1,0.5,0.9",
    ];
    println!("teleop sweep, the 120 points of docs/studies.md (paper-free 10 s each):");
    let mut walls = Vec::new();
    let variants: [(&str, &str, &[&str]); 3] = [
        ("in-process", "in-process", &[]),
        ("--distributed", "distributed", &["--distributed"]),
        (
            "--distributed --transport lowlatency",
            "distributed-lowlatency",
            &["--distributed", "--transport", "lowlatency"],
        ),
    ];
    for (label, dir, extra) in variants {
        let mut c = Command::new(&exe);
        c.arg("sweep")
            .arg("--scenario")
            .arg(ws.join("deploy/scenarios/paper-free.toml"))
            .args(grid)
            .arg("--out")
            .arg(tmp.join(dir))
            .args(extra)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        let w = time_process(c)?;
        walls.push(w);
        println!(
            "  {label:<36} wall {w:.2} s{}",
            if walls.len() > 1 {
                format!(" ({:.1}× in-process)", w / walls[0])
            } else {
                String::new()
            }
        );
    }
    // The two give the same results but for the run times.
    let read = |d: &str| std::fs::read_to_string(tmp.join(d).join("results.csv"));
    // run_s and point_dir differ by design.
    let strip = |csv: String| -> Vec<String> {
        let header: Vec<&str> = csv.lines().next().unwrap_or("").split(',').collect();
        let keep: Vec<bool> = header
            .iter()
            .map(|h| *h != "run_s" && *h != "point_dir")
            .collect();
        csv.lines()
            .map(|l| {
                l.split(',')
                    .zip(&keep)
                    .filter(|(_, k)| **k)
                    .map(|(f, _)| f)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    let base = strip(read("in-process")?);
    for (label, dir, _) in &variants[1..] {
        let same = strip(read(dir)?) == base;
        println!(
            "  results.csv of {label} equal to in-process's but run times and point directories: {}",
            if same { "yes" } else { "NO" }
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

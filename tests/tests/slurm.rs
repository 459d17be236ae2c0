//! Scale-out on a real engine: the README's SLURM array script (`deploy/slurm/sweep-array.sh`)
//! submitted as written to a one-node SLURM this test starts (see `teleop_tests::Cluster`),
//! from a directory outside the repository, with `teleop` found through `TELEOP`; the
//! merged slices must equal the unsharded sweep, `run_s` aside.

use std::path::Path;
use std::time::Duration;
use teleop_tests::{bin_dir, out_dir, teleop, workspace, Cluster, Proc};

/// `results.csv` as rows of (column, value), without the wall-time column `run_s`.
fn results(dir: &Path) -> Vec<Vec<(String, String)>> {
    let text = std::fs::read_to_string(dir.join("results.csv"))
        .unwrap_or_else(|e| panic!("reading {}/results.csv: {e}", dir.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .filter(|(h, _)| **h != "run_s")
                .map(|(h, v)| (h.to_string(), v.to_string()))
                .collect()
        })
        .collect()
}

#[test]
fn the_slurm_array_script_runs_as_written_and_merges_into_the_unsharded_sweep() {
    let dir = out_dir("slurm");
    let cluster = Cluster::start(&dir);
    // Submitted from a directory that is not the repository, with teleop off PATH: the
    // script finds it through TELEOP and writes under TELEOP_OUT.
    let submit = dir.join("elsewhere");
    std::fs::create_dir_all(&submit).expect("creating the submit directory");
    let slices = dir.join("slices");
    let script = workspace().join("deploy/slurm/sweep-array.sh");
    let mut c = cluster.command("sbatch");
    c.args(["--wait", "--parsable", "--array=1-4"])
        .arg(&script)
        .current_dir(&submit)
        .env("TELEOP", bin_dir().join("teleop"))
        .env("TELEOP_OUT", &slices)
        .env("PATH", "/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin");
    let mut sbatch = Proc::spawn_command("sbatch", c, &dir);
    let st = sbatch.wait(Duration::from_secs(600));
    let job = sbatch.stdout_text().trim().to_string();
    let task_logs: String = (1..=4)
        .map(|k| {
            let p = submit.join(format!("slurm-{job}_{k}.out"));
            format!(
                "{}: {}\n",
                p.display(),
                std::fs::read_to_string(&p).unwrap_or_default()
            )
        })
        .collect();
    assert!(
        st.success(),
        "sbatch --wait: {st}; {}\n{task_logs}",
        sbatch.stderr_text()
    );
    let shards: Vec<_> = (1..=4)
        .map(|k| slices.join(format!("sweep-{job}/shard-{k}")))
        .collect();
    for s in &shards {
        assert!(
            s.join("sweep.json").is_file(),
            "{} has no sweep.json\n{task_logs}",
            s.display()
        );
    }
    let merged = dir.join("merged");
    let mut args = vec!["sweep".to_string(), "merge".into(), "--out".into()];
    args.push(merged.display().to_string());
    args.extend(shards.iter().map(|s| s.display().to_string()));
    teleop(&args, &dir, "merge", Duration::from_secs(120));
    // The unsharded sweep of the same grid, the script's command without --shard.
    let whole = dir.join("whole");
    let text = std::fs::read_to_string(&script).expect("reading the script");
    let grids: Vec<String> = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("--grid "))
        .map(|g| g.trim_end_matches('\\').trim().to_string())
        .collect();
    assert_eq!(grids.len(), 3, "the script's three --grid lines");
    let mut args = vec!["sweep".to_string()];
    for g in &grids {
        args.extend(["--grid".into(), g.clone()]);
    }
    args.extend(["--out".into(), whole.display().to_string()]);
    teleop(&args, &dir, "whole", Duration::from_secs(300));
    let (m, w) = (results(&merged), results(&whole));
    assert_eq!(w.len(), 80, "the README's grid has 80 points");
    assert_eq!(m, w, "the merged slices differ from the unsharded sweep");
}

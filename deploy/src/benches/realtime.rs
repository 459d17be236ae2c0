//! `teleop bench --what realtime`: the three-process system in real time.

use super::*;

/// `teleop bench` figure: a realtime paper-free run of `duration_s`, its loop statistics
/// and achieved delays (`keep_cpus_awake`: see [`UpArgs::keep_cpus_awake`]).
pub(super) fn bench_realtime(duration_s: f64, keep_cpus_awake: bool) -> Result<()> {
    let tmp = std::env::temp_dir().join(format!("teleop-bench-realtime-{}", std::process::id()));
    let a = UpArgs::paper_free_realtime(duration_s, tmp.join("up"), keep_cpus_awake);
    let (s, _) = launch(&a)?;
    println!(
        "realtime {} ({duration_s:.0} s, 3 processes):",
        s.summary.scenario
    );
    print_summary(&s, &a.out);
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

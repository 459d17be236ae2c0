//! Faults in real time, one smoke test each with generous bounds (the rules themselves,
//! safe behaviour and deadline accounting, have deterministic tests in
//! `teleop_shell::deadlines`): a frozen emulator, a side killed outright, and `teleop up`
//! killed outright.

use std::time::{Duration, Instant};
use teleop_tests::{
    assert_no_panic, children_of, is_running, json, out_dir, realtime_slot, within, Proc, RunArgs,
};

const LIMIT: Duration = Duration::from_secs(60);

#[test]
fn a_frozen_emulator_is_ridden_out_in_the_safe_behaviour() {
    let _slot = realtime_slot();
    let dir = out_dir("fault-sigstop");
    let run = RunArgs::new("paper-free", &["duration_s=8"], "realtime", &dir);
    let mut emulator = run.emulator("emulator");
    let mut master = run.side("master", &[]);
    let mut slave = run.side("slave", &[]);
    // Settled (≈ 2.1 s after the epoch), then frozen for 2 s of the master's run time (the
    // sides go on stepping without it).
    master.wait_for_run_time("master", 3.5, LIMIT);
    emulator.signal("STOP");
    let frozen = master.progress("master").map_or(3.5, |l| l.t_s);
    master.wait_for_run_time("master", frozen + 2.0, LIMIT);
    emulator.signal("CONT");
    for p in [&mut emulator, &mut master, &mut slave] {
        p.expect_success(LIMIT);
    }
    assert_no_panic(&[&emulator, &master, &slave]);
    for side in ["master", "slave"] {
        teleop_tests::assert_safe_and_resumed(&dir, side, 8000, "frozen for 2 s");
    }
    let (end, _) = teleop_tests::last_rows_synchronised(&dir);
    println!("sync error at the end after the freeze: {end:.4}°");
    assert!(end < 1.0, "the arms did not come back together: {end}°");
}

/// A host stall of the master shorter than the channel's delay: its catch-up (the late
/// steps run back to back) travels as `States` batches, so none of it is superseded at its
/// sender, the emulator takes every one and delays it from its stamp, and the slave gets
/// them on time (bounds: a 0.2 s stop at ≥ 1 s of a 6 s run with 0.5 s each way; the
/// stall's own length is the one fixed time here).
#[test]
fn a_stalled_sides_catch_up_reaches_the_other_side_whole_and_on_time() {
    let _slot = realtime_slot();
    let dir = out_dir("fault-stall-burst");
    let run = RunArgs::new("paper-free", &["duration_s=6"], "realtime", &dir);
    let mut emulator = run.emulator("emulator");
    let mut master = run.side("master", &[]);
    let mut slave = run.side("slave", &[]);
    master.wait_for_run_time("master", 1.0, LIMIT);
    master.signal("STOP");
    std::thread::sleep(Duration::from_millis(200));
    master.signal("CONT");
    for p in [&mut emulator, &mut master, &mut slave] {
        p.expect_success(LIMIT);
    }
    assert_no_panic(&[&emulator, &master, &slave]);
    let m = json(&dir.join("master.json"));
    let link = &m["link"];
    println!("master link: {link}");
    let missed = m["loop_stats"]["missed_deadlines"].as_u64().unwrap_or(0);
    assert!(
        missed >= 150,
        "the stop did not stall the master's loop ({missed} missed)"
    );
    assert_eq!(
        link["send_superseded"], 0,
        "samples superseded at the sender: {link}"
    );
    assert!(
        link["send_batched"].as_u64().unwrap_or(0) >= 100,
        "the catch-up did not travel in batches: {link}"
    );
    let c = json(&dir.join("channel.json"));
    let rx = &c["rx_from_master"];
    let got = rx["accepted"].as_u64().unwrap_or(0) + rx["after_end"].as_u64().unwrap_or(0);
    println!("the emulator took {got} of the master's 6000 samples: {rx}");
    // Rejections would mean a batch was misread; what is neither taken nor rejected went
    // missing between the put and the emulator (not this change's subject; printed).
    for k in [
        "stale",
        "non_finite",
        "undecodable",
        "inconsistent",
        "from_the_future",
        "wrong_layout",
    ] {
        assert_eq!(rx[k], 0, "{k}: {rx}");
    }
    assert_eq!(
        c["link"]["wrong_kind"].as_u64().unwrap_or(0),
        0,
        "{}",
        c["link"]
    );
    // The delay runs from each sample's stamp: the stall's samples reach the slave on
    // time, none late, and the slave's remote sample is never the stall's 0.2 s older than
    // the delay (0.705 s at worst in 11 runs when the delay ran from arrival; 0.511 s at
    // worst in 3 runs since: the bound leaves room for the host's own stalls).
    let to_slave = &c["channel_to_slave"];
    assert_eq!(to_slave["late"], 0, "{to_slave}");
    // Sample for sample what a run without the stall gets (the stall, 0.2 s, is shorter
    // than the delay, 0.5 s): the channel delivers every sample due by the end (all 6000
    // but the last 0.5 s in flight), each exactly 500 ms after its stamp, and each of them
    // reaches the slave (taken, or superseded by a newer one in its inlet; the last may
    // come after the slave's last step).
    assert_eq!(to_slave["delivered"], 5500, "{to_slave}");
    let d = &to_slave["delay_ms"];
    assert_eq!(
        (d["min"].as_f64(), d["max"].as_f64()),
        (Some(500.0), Some(500.0)),
        "{d}"
    );
    let srx = &json(&dir.join("slave.json"))["rx"];
    let reached = ["accepted", "superseded", "after_end"]
        .iter()
        .map(|k| srx[k].as_u64().unwrap_or(0))
        .sum::<u64>();
    println!("the slave's inlet took {reached} of the 5500 delivered: {srx}");
    assert!((5499..=5500).contains(&reached), "{srx}");
    let text = std::fs::read_to_string(dir.join("slave.csv")).expect("slave.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (it, itr) = (col("t"), col("tr"));
    let oldest = lines
        .map(|l| l.split(',').collect::<Vec<&str>>())
        .filter_map(|r| Some((r[it].parse::<f64>().ok()?, r[itr].parse::<f64>().ok()?)))
        .filter(|(t, tr)| *t >= 0.6 && tr.is_finite())
        .map(|(t, tr)| t - tr)
        .fold(0.0, f64::max);
    println!("the slave's remote sample at most {oldest:.3} s old");
    assert!(
        oldest < 0.6,
        "the stall reached the slave: a remote sample {oldest:.3} s old"
    );
}

#[test]
fn a_killed_side_is_named_by_the_survivors_which_end_on_time() {
    let _slot = realtime_slot();
    let dir = out_dir("fault-sigkill-side");
    let run = RunArgs::new("paper-free", &["duration_s=6"], "realtime", &dir);
    let mut emulator = run.emulator("emulator");
    let mut master = run.side("master", &[]);
    let mut slave = run.side("slave", &[]);
    slave.wait_for_run_time("slave", 3.0, LIMIT);
    slave.kill();
    let killed = Instant::now();
    for p in [&mut emulator, &mut master] {
        p.expect_success(LIMIT);
    }
    let ended = killed.elapsed().as_secs_f64();
    assert_no_panic(&[&emulator, &master]);
    // Both end at duration_s (≈ 3 s after the kill), not at a timeout.
    assert!(
        ended < 15.0,
        "the survivors took {ended:.1} s after the kill"
    );
    let m = json(&dir.join("master.json"));
    assert_eq!(m["steps"], 6000);
    // In peer mode the sides are not linked to each other and see only the emulator's
    // presence: the master knows its peer's loss by its samples stopping.
    assert!(
        m["safe"]["in_safe_at_end_since_s"].as_f64().is_some(),
        "the master did not end in the safe behaviour: {}",
        m["safe"]
    );
    let c = json(&dir.join("channel.json"));
    let lost = c["lost"].as_array().cloned().unwrap_or_default();
    assert!(
        lost.iter()
            .any(|d| d["who"] == "slave"
                && d["at_s"].as_f64().is_some_and(|t| (0.0..6.0).contains(&t))),
        "channel.json does not name the lost slave: {}",
        c["lost"]
    );
}

#[test]
fn the_children_of_a_killed_teleop_up_exit_within_a_second() {
    let _slot = realtime_slot();
    let dir = out_dir("fault-sigkill-up");
    let out = dir.join("up");
    let args: Vec<String> = ["up", "--set", "duration_s=60", "--out"]
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect();
    let mut up = Proc::spawn("up", "teleop", &args, &dir);
    // Wait for the run to be under way: `up` shows its three processes' progress.
    up.wait_for_stdout("| slave t=", Duration::from_secs(60));
    let kids = children_of(up.id());
    assert_eq!(kids.len(), 3, "teleop up did not start three processes");
    up.kill();
    let killed = Instant::now();
    within(Duration::from_secs(10), || {
        !kids.iter().any(|p| is_running(*p))
    });
    let took = killed.elapsed().as_secs_f64();
    let left: Vec<u32> = kids.iter().copied().filter(|p| is_running(*p)).collect();
    for p in &left {
        let _ = std::process::Command::new("kill")
            .args(["-KILL", &p.to_string()])
            .status();
    }
    println!("children of the killed teleop up gone after {took:.3} s");
    assert!(left.is_empty(), "still running 10 s after: {left:?}");
    // Generous bound (the figure is in the note): the contract is 1 s.
    assert!(took < 3.0, "children took {took:.3} s to exit");
    // A killed run never committed: nothing of it in the run directory.
    assert!(!out.join("summary.json").exists());
}

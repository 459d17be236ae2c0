//! The paper's claims, run in-process on the shipped scenarios (issue: control core).
//! Each test runs a whole scenario (≈10⁴ steps) and checks a measured figure.

#![allow(clippy::unwrap_used)]

use std::path::PathBuf;
use teleop_common::control::ControllerKind;
use teleop_common::log::Log;
use teleop_common::metrics::Metrics;
use teleop_common::model::{RobotModel, TwoLink};
use teleop_common::scenario::Scenario;
use teleop_common::sim;

fn scenario(name: &str, sets: &[&str]) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../deploy/scenarios/{name}.toml"));
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::load(Some(&p), &sets).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn metrics(name: &str, sets: &[&str]) -> Metrics {
    let out = sim::run(&scenario(name, sets)).expect("run");
    assert!(
        out.summary.diverged_at_s.is_none(),
        "{name} {sets:?} diverged"
    );
    out.summary.metrics
}

#[test]
fn acgt_ideal_meets_the_paper_free_motion_targets() {
    let m = metrics("paper-free", &["controller.regressor=ideal"]);
    assert!(m.settle_2deg_s.unwrap() <= 1.5, "{m:?}");
    assert!(m.settle_0_2deg_s.unwrap() <= 2.5, "{m:?}");
    assert!(m.param_error_master_at_2s.unwrap() <= 0.01, "{m:?}");
    assert!(m.param_error_slave_at_2s.unwrap() <= 0.01, "{m:?}");
}

#[test]
fn acgt_filtered_meets_the_paper_free_motion_targets() {
    let m = metrics("paper-free", &["controller.regressor=filtered"]);
    assert!(m.settle_0_2deg_s.unwrap() <= 2.5, "{m:?}");
    assert!(m.param_error_master_at_2s.unwrap() <= 0.02, "{m:?}");
    assert!(m.param_error_slave_at_2s.unwrap() <= 0.02, "{m:?}");
}

#[test]
fn filtered_estimates_reach_the_true_theta() {
    // The filtered regressor must not bias θ̂: the exact torque filter and first-order-hold
    // regressor filters make y_f = Wθ hold at the samples.
    let m = metrics("paper-free", &["controller.regressor=filtered"]);
    assert!(m.param_error_master_end.unwrap() < 1e-3, "{m:?}");
    assert!(m.param_error_slave_end.unwrap() < 1e-3, "{m:?}");
}

#[test]
fn ac_stays_biased_and_settles_later_than_acgt() {
    let acgt = metrics("paper-free", &[]);
    let ac = metrics("paper-free", &["controller.kind=ac"]);
    assert!(ac.param_error_master_end.unwrap() >= 0.10, "{ac:?}");
    assert!(ac.param_error_slave_end.unwrap() >= 0.10, "{ac:?}");
    assert!(
        ac.settle_0_2deg_s.unwrap() > acgt.settle_0_2deg_s.unwrap(),
        "{ac:?} vs {acgt:?}"
    );
}

#[test]
fn cac_settles_without_delay_and_not_with_it() {
    let no_delay = metrics(
        "paper-free",
        &[
            "controller.kind=cac",
            "channel.to_slave.delay_ms=0",
            "channel.to_master.delay_ms=0",
        ],
    );
    assert!(no_delay.settle_0_2deg_s.is_some(), "{no_delay:?}");
    let out = sim::run(&scenario("paper-free", &["controller.kind=cac"])).expect("run");
    assert!(
        out.summary.metrics.settle_2deg_s.is_none(),
        "{:?}",
        out.summary.metrics
    );
}

#[test]
fn pd_keeps_theta_fixed() {
    let out = sim::run(&scenario("paper-free", &["controller.kind=pd"])).expect("run");
    let th = out.slave.log.column("theta1").unwrap();
    assert!(th.iter().all(|v| *v == 4.1));
}

#[test]
fn contact_force_bounded_and_estimates_accurate_during_contact() {
    let m = metrics("paper-contact", &[]);
    assert!(m.contact_time_s > 1.0, "{m:?}");
    assert!(
        m.peak_contact_force_n > 1.0 && m.peak_contact_force_n < 500.0,
        "{m:?}"
    );
    assert!(m.param_error_slave_max_in_contact.unwrap() <= 0.02, "{m:?}");
    let d = metrics("paper-contact-delay", &[]);
    assert!(d.contact_time_s > 1.0, "{d:?}");
    assert!(d.peak_contact_force_n < 1000.0, "{d:?}");
    assert!(d.sync_error_end_deg.unwrap() < 1.0, "{d:?}");
}

#[test]
fn acgt_converges_over_the_space_link() {
    for seed in ["seed=1", "seed=2", "seed=3"] {
        let m = metrics("space-link", &[seed]);
        assert!(m.settle_0_2deg_s.is_some(), "{seed}: {m:?}");
    }
}

/// M(q)·ddq + C(q, dq)·dq + D·dq = tau + tau_ext for every logged row, read back from CSV.
fn assert_rows_satisfy_dynamics(log: &Log, arm: &TwoLink) {
    let back = Log::parse_csv(std::str::from_utf8(&log.to_csv()).unwrap(), "mem").unwrap();
    let col = |n: &str| back.index(n).unwrap();
    let (q1, dq1, ddq1, tau1, ext1) = (
        col("q1"),
        col("dq1"),
        col("ddq1"),
        col("tau1"),
        col("tau_ext1"),
    );
    let mut worst: f64 = 0.0;
    for i in 0..back.rows() {
        let r = back.row(i);
        let v = |j: usize| nalgebra::Vector2::new(r[j], r[j + 1]);
        let (q, dq, ddq) = (v(q1), v(dq1), v(ddq1));
        let lhs = arm.inertia(&q) * ddq + arm.coriolis(&q, &dq) * dq + arm.friction() * dq;
        let rhs = v(tau1) + v(ext1);
        worst = worst.max((lhs - rhs).abs().max());
    }
    assert!(worst <= 1e-9, "worst residual {worst}");
}

#[test]
fn every_logged_row_satisfies_the_dynamics() {
    for (name, sets) in [
        ("paper-free", vec![]),
        ("paper-contact", vec![]),
        (
            "paper-free",
            vec![
                "robot.friction_nms_per_rad=[0.4, 0.2]",
                "controller.kind=ac",
            ],
        ),
    ] {
        let scn = scenario(name, &sets);
        let arm = TwoLink::new(scn.robot.two_link());
        let out = sim::run(&scn).expect("run");
        assert_rows_satisfy_dynamics(&out.master.log, &arm);
        assert_rows_satisfy_dynamics(&out.slave.log, &arm);
    }
}

#[test]
fn same_seed_same_bytes_other_seed_differs() {
    let run = |sets: &[&str]| {
        let out = sim::run(&scenario("space-link", sets)).expect("run");
        (out.master.log.to_csv(), out.slave.log.to_csv())
    };
    let a = run(&["duration_s=3"]);
    let b = run(&["duration_s=3"]);
    assert!(a == b, "same seed must give identical bytes");
    let c = run(&["duration_s=3", "seed=99"]);
    assert!(
        a.0 != c.0 && a.1 != c.1,
        "another seed with jitter and loss must differ"
    );
    // Jitter alone (no loss, no rate limit) also depends on the seed.
    let j = [
        "duration_s=3",
        "channel.to_slave.jitter.kind=uniform",
        "channel.to_slave.jitter.ms=30",
        "channel.to_slave.order=reorder",
    ];
    let d = run(&[&j[..], &["seed=5"]].concat());
    let e = run(&[&j[..], &["seed=6"]].concat());
    assert!(d.1 != e.1);
}

#[test]
fn controller_kind_names_are_the_documented_ones() {
    for (k, want) in [
        ("acgt", ControllerKind::Acgt),
        ("ac", ControllerKind::Ac),
        ("cac", ControllerKind::Cac),
        ("pd", ControllerKind::Pd),
        ("wave", ControllerKind::Wave),
        ("tdpa", ControllerKind::Tdpa),
        ("mmt", ControllerKind::Mmt),
    ] {
        assert_eq!(want.name(), k);
        assert_eq!(
            scenario("paper-free", &[&format!("controller.kind={k}")])
                .controller
                .kind,
            want
        );
    }
}

#[test]
fn the_passivity_based_channels_generate_no_energy_and_bare_tdpa_runs_away() {
    // Free motion at 0.5 s each way, the shipped gains. The passivity observer of the
    // channel's ports (`channel_energy_j`): the position coupling of ACGT is active
    // (+170 J measured), wave variables and TDPA are not (−0.08 J and −0.26 J measured).
    let acgt = metrics("paper-free", &[]);
    let wave = metrics("paper-free", &["controller.kind=\"wave\""]);
    let tdpa = metrics("paper-free", &["controller.kind=\"tdpa\""]);
    assert!(acgt.channel_energy_j.unwrap() > 100.0, "{acgt:?}");
    for m in [&wave, &tdpa] {
        assert!(m.channel_energy_j.unwrap() < 0.05, "{m:?}");
    }
    // Wave integrals close the initial offset (settle(0.2°) 5.28 s measured); plain waves
    // carry no position and never move: the 60° offset stays.
    assert!(wave.settle_0_2deg_s.unwrap() < 8.0, "{wave:?}");
    let plain = metrics(
        "paper-free",
        &["controller.kind=\"wave\"", "controller.wave.drift=\"none\""],
    );
    assert!(plain.drift_end_deg.unwrap() > 50.0, "{plain:?}");
    // TDPA's passivity controllers do the work (65.6 J dissipated measured); without them
    // the same coupling runs away (4.8e6 J generated, tracking RMS 1086° measured).
    assert!(tdpa.pc_dissipated_j.unwrap() > 10.0, "{tdpa:?}");
    assert_eq!(wave.pc_dissipated_j, Some(0.0));
    let bare = sim::run(&scenario(
        "paper-free",
        &[
            "controller.kind=\"tdpa\"",
            "controller.tdpa.passivity_control=false",
        ],
    ))
    .expect("run")
    .summary
    .metrics;
    assert!(bare.channel_energy_j.unwrap() > 1e4, "{bare:?}");
    assert!(bare.tracking_rms_deg.unwrap() > 100.0, "{bare:?}");
    assert_eq!(bare.pc_dissipated_j, Some(0.0));
}

#[test]
fn mmt_estimates_the_wall_and_its_slave_follows_the_master_unpulled() {
    // Model-mediated teleoperation on the paper's contact task. Nothing pulls the master
    // back before the model arrives, so the slave's approach is the master's motion a
    // delay later: it reaches the wall about the delay later and hits it as hard at every
    // delay (88.1 N at 0, 0.5 and 2 s measured; ACGT 56, 89 and 102 N). The slave's
    // estimate of the frictionless wall is exact (the simulator's force sensor is).
    let sets = |d: &'static str| ["controller.kind=mmt", d];
    let at = |d| metrics("paper-contact-delay", &sets(d));
    let (m0, m2) = (at("channel.delay_ms=0"), at("channel.delay_ms=2000"));
    for m in [&m0, &m2] {
        assert!(m.model_at_s.is_some(), "{m:?}");
        assert!(m.model_position_error_m.unwrap() < 1e-6, "{m:?}");
        assert!(m.model_stiffness_error.unwrap() < 1e-4, "{m:?}");
    }
    let (p0, p2) = (m0.peak_contact_force_n, m2.peak_contact_force_n);
    assert!(p0 > 20.0, "{m0:?}");
    assert!(
        (p2 - p0).abs() < 1e-6 * p0,
        "peak {p0} N without delay, {p2} N at 2 s"
    );
    let (w0, w2) = (m0.wall_reached_s.unwrap(), m2.wall_reached_s.unwrap());
    assert!(
        (w2 - w0 - 2.0).abs() < 1e-9,
        "wall reached at {w0} s and {w2} s"
    );
    let acgt = |d| metrics("paper-contact-delay", &[d]).peak_contact_force_n;
    assert!(acgt("channel.delay_ms=500") > 1.3 * acgt("channel.delay_ms=0"));
}

#[test]
fn mmt_lets_the_operator_feel_the_wall_at_once_on_the_second_press() {
    // contact-twice.toml, 2 s each way: the second press comes after the model of the
    // first has reached the master. The hand feels the model at once (63–64 N over
    // 8–10 s measured) and the slave presses with that force 2 s later (62–64 N over
    // 10–12 s); ACGT's master fights its delayed coupling (hand forces of 100–400 N).
    let run = |k: &str| {
        let out = sim::run(&scenario(
            "contact-twice",
            &[&format!("controller.kind={k}")],
        ))
        .expect("run");
        assert!(out.summary.diverged_at_s.is_none());
        out
    };
    let force = |log: &Log, t: f64| {
        let row = log.row((t / 1e-3).round() as usize);
        let i = log.index("fx").unwrap();
        row[i].hypot(row[i + 1])
    };
    let mmt = run("mmt");
    for t in [8.5, 9.0, 9.5] {
        let hand = force(&mmt.master.log, t);
        let wall = force(&mmt.slave.log, t + 2.0);
        assert!(hand > 50.0, "hand {hand} N at {t} s");
        assert!(
            (wall - hand).abs() < 0.1 * hand,
            "wall {wall} N at {t} + 2 s, hand {hand} N"
        );
    }
    let m = &mmt.summary.metrics;
    let acgt = run("acgt").summary.metrics;
    assert!(
        m.force_tracking_rms_n.unwrap() < 0.1 * acgt.force_tracking_rms_n.unwrap(),
        "{m:?} {acgt:?}"
    );
}

#[test]
fn mmt_free_motion_is_position_tracking_and_meets_the_gain_rule() {
    // No wall, no model: the slave tracks the master, which nobody pulls back (shipped
    // gains kp = 200, kd = 80: settle(2°) 1.364 s, settle(0.2°) 2.049 s measured).
    let m = metrics("paper-free", &["controller.kind=mmt"]);
    assert!(m.settle_2deg_s.unwrap() <= 1.5, "{m:?}");
    assert!(m.settle_0_2deg_s.unwrap() <= 2.5, "{m:?}");
    assert_eq!(m.model_at_s, None);
    assert_eq!(m.wall_reached_s, None);
    // The master's log shows no model: wall_k is 0 on every row.
    let out = sim::run(&scenario("paper-free", &["controller.kind=mmt"])).expect("run");
    let k = out
        .master
        .log
        .column("wall_k")
        .expect("an mmt log has wall_k");
    assert!(k.iter().all(|v| *v == 0.0));
}

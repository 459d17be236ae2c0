//! The Franka Panda (`deploy/robots/panda/panda.urdf`) and the made-up mixed chain
//! (`tests/data/mixed_chain.urdf`) at 1,000 seeded random states each: the chain's own
//! consistency checks always run; with `TELEOP_PIN_DUMP=FILE` the states and every result
//! are also written to FILE (JSON) for `deploy/robots/check_pinocchio.py`, which recomputes
//! them with Pinocchio (see `deploy/robots/README.md`).

use nalgebra::DVector;
use serde_json::json;
use teleop_common::rng::Rng;
use teleop_common::robot::check::{case_json, random_state, state_json};
use teleop_common::robot::{Chain, JointKind};

const STATES: usize = 1000;

struct Case {
    name: &'static str,
    urdf: String,
    base: &'static str,
    tip: &'static str,
}

fn cases() -> Vec<Case> {
    let dir = env!("CARGO_MANIFEST_DIR");
    vec![
        Case {
            name: "panda",
            urdf: format!("{dir}/../../deploy/robots/panda/panda.urdf"),
            base: "panda_link0",
            tip: "panda_hand_tcp",
        },
        Case {
            name: "mixed_chain",
            urdf: format!("{dir}/tests/data/mixed_chain.urdf"),
            base: "base",
            tip: "tool",
        },
    ]
}

fn load(c: &Case) -> Chain {
    Chain::from_urdf_file(&c.urdf, Some(c.base), c.tip).expect("loads")
}

fn relv(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).amax() / b.amax().max(1e-12)
}

#[test]
fn panda_is_seven_revolute_joints_with_the_hand() {
    let chain = load(&cases()[0]);
    let names: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
    assert_eq!(chain.joint_names(), names);
    assert!(chain.joints().iter().all(|j| j.kind == JointKind::Revolute));
    assert_eq!(
        chain.locked_joints(),
        ["panda_finger_joint1", "panda_finger_joint2"]
    );
    assert!(chain.damping().iter().all(|&d| d == 0.003));
    let l = chain.joints()[3].limits;
    assert_eq!(
        (l.lower, l.upper, l.effort, l.velocity),
        (-3.0718, -0.0698, 87.0, 2.175)
    );
    // Body 7 carries link 7, link 8, the hand, its TCP frame and both fingers.
    let m7 = chain.joints()[6].inertial.mass;
    assert!((m7 - (0.735522 + 0.73 + 2.0 * 0.015)).abs() < 1e-12, "{m7}");
    // The TCP is 0.107 + 0.1034 m along link 7's z.
    let tcp = chain.tip_pose(&DVector::zeros(7));
    let p = tcp.translation;
    assert!(
        (p - nalgebra::Vector3::new(0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107 - 0.1034)).norm()
            < 1e-12,
        "{p}"
    );
    let bp = chain.base_parameters();
    let d = bp.r_diagonal();
    eprintln!(
        "panda: {} base parameters of 70; |R_kk|/|R_00| last kept {:e}, first dropped {:e}",
        bp.rank(),
        d[bp.rank() - 1] / d[0],
        d[bp.rank()] / d[0]
    );
    assert!(d[bp.rank() - 1] / d[0] > 1e-6 && d[bp.rank()] / d[0] < 1e-11);
}

#[test]
fn random_states_checked_and_dumped_for_pinocchio() {
    let dump = std::env::var_os("TELEOP_PIN_DUMP");
    let mut out = Vec::new();
    for case in cases() {
        let chain = load(&case);
        let (th, thb) = (chain.theta(), chain.theta_base());
        let mut rng = Rng::new(0x9140_c410);
        let mut states = Vec::new();
        for _ in 0..STATES {
            let s = random_state(&chain, &mut rng);
            let (q, dq, ddq) = (&s.q, &s.dq, &s.ddq);
            let tau = chain.inverse_dynamics(q, dq, ddq);
            let (m, c, g) = (
                chain.mass_matrix(q),
                chain.coriolis(q, dq),
                chain.gravity_torque(q),
            );
            let y = chain.regressor(q, dq, dq, ddq);
            let fd = chain.forward_dynamics(q, dq, &s.tau_in).expect("M > 0");
            // The chain's own checks.
            assert!(relv(&(&y * &th), &tau) < 1e-12);
            assert!(relv(&(&m * ddq + &c * dq + &g), &tau) < 1e-12);
            assert!(relv(&(chain.base_regressor(q, dq, dq, ddq) * &thb), &tau) < 1e-9);
            let back = chain.inverse_dynamics(q, dq, &fd) + chain.damping().component_mul(dq);
            assert!(relv(&back, &s.tau_in) < 1e-9);
            if dump.is_some() {
                states.push(state_json(&chain, &s).expect("M > 0"));
            }
        }
        if dump.is_some() {
            let urdf = std::fs::canonicalize(&case.urdf).expect("path");
            let urdf = urdf.display().to_string();
            out.push(case_json(
                case.name, &urdf, case.base, case.tip, &chain, states,
            ));
        }
    }
    if let Some(path) = dump {
        let text = serde_json::to_string(&json!({ "cases": out })).expect("json");
        std::fs::write(&path, text).expect("write the dump");
        eprintln!("wrote {}", path.to_string_lossy());
    }
}

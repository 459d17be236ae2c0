//! Properties of the chain's dynamics, checked on a made-up chain that has every feature
//! (`tests/data/mixed_chain.urdf`) and on the two-link arm against [`crate::model`].

use nalgebra::{DMatrix, DVector, Matrix3, SVector, Vector3};

use super::*;
use crate::model::{RobotModel, TwoLink};
use crate::rng::Rng;

const MIXED: &str = include_str!("../../tests/data/mixed_chain.urdf");
const TWO_LINK: &str = include_str!("../../../../deploy/robots/two-link/two_link.urdf");

fn mixed() -> Chain {
    Chain::from_urdf_str(MIXED, Some("base"), "tool").expect("mixed chain loads")
}

fn rvec(rng: &mut Rng, n: usize, scale: f64) -> DVector<f64> {
    DVector::from_fn(n, |_, _| scale * (2.0 * rng.uniform() - 1.0))
}

/// `(q, q̇, v, a)`.
fn state(rng: &mut Rng, n: usize) -> (DVector<f64>, DVector<f64>, DVector<f64>, DVector<f64>) {
    (
        rvec(rng, n, std::f64::consts::PI),
        rvec(rng, n, 2.0),
        rvec(rng, n, 2.0),
        rvec(rng, n, 5.0),
    )
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / b.amax().max(1e-12)
}

fn relv(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).amax() / b.amax().max(1e-12)
}

/// `Ṁ` by central difference along `q̇`.
fn mdot(c: &Chain, q: &DVector<f64>, dq: &DVector<f64>) -> DMatrix<f64> {
    let h = 1e-6;
    (c.mass_matrix(&(q + dq * h)) - c.mass_matrix(&(q - dq * h))) / (2.0 * h)
}

#[test]
fn mixed_chain_structure() {
    let c = mixed();
    assert_eq!(c.dof(), 4);
    assert_eq!(c.joint_names(), ["j1", "j2", "j3", "j4"]);
    assert_eq!(c.locked_joints(), ["sidearm_joint"]);
    assert_eq!(c.base_link(), "base");
    assert_eq!(c.tip_link(), "tool");
    let kinds: Vec<_> = c.joints().iter().map(|j| j.kind).collect();
    use JointKind::*;
    assert_eq!(kinds, [Revolute, Continuous, Prismatic, Revolute]);
    assert_eq!(c.damping().as_slice(), [0.2, 0.15, 3.0, 0.05]);
    let l = c.joints()[2].limits;
    assert_eq!(
        (l.lower, l.upper, l.effort, l.velocity),
        (-0.2, 0.3, 100.0, 0.5)
    );
    assert_eq!(c.joints()[1].limits.upper, f64::INFINITY);
    // Masses: l2 carries l2_ext and the locked side arm; l4 carries tool and payload.
    let masses: Vec<f64> = c.joints().iter().map(|j| j.inertial.mass).collect();
    let want = [2.5, 1.8 + 0.7 + 0.4, 1.1, 0.6 + 0.3 + 0.25];
    for (m, w) in masses.iter().zip(want) {
        assert!((m - w).abs() < 1e-12, "{masses:?}");
    }
    assert!((c.joints()[1].axis - Vector3::new(0.0, 0.6, 0.8)).norm() < 1e-15);
    assert_eq!(c.theta().len(), 40);
}

#[test]
fn fixed_joint_merge_is_the_parallel_axis_sum() {
    // A body of mass 1 at its origin (inertia diag(a)) and, 1 m along x through a fixed
    // joint turned 90° about z, a body of mass 2 whose inertial frame is turned back.
    let text = r#"<robot name="r">
      <link name="b"/>
      <link name="l"><inertial><mass value="1"/>
        <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial></link>
      <link name="e"><inertial><origin xyz="0 0.5 0" rpy="0 0 -1.5707963267948966"/>
        <mass value="2"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial></link>
      <joint name="j" type="revolute"><parent link="b"/><child link="l"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="f" type="fixed"><origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/>
        <parent link="l"/><child link="e"/></joint>
    </robot>"#;
    let c = Chain::from_urdf_str(text, None, "e").expect("loads");
    assert_eq!(c.base_link(), "b");
    let b = c.joints()[0].inertial;
    // e's centre of mass: 0.5 along e's y, which is l's −x... e's y is l's −x: (1 − 0.5, 0, 0).
    let com = Vector3::new(0.5, 0.0, 0.0);
    assert!((b.mass - 3.0).abs() < 1e-15);
    assert!((b.first_moment - com * 2.0).norm() < 1e-12);
    // e's inertial axes are l's axes (the two rotations cancel).
    let want = Matrix3::from_diagonal(&Vector3::new(0.11, 0.22, 0.33))
        + Matrix3::from_diagonal(&Vector3::new(0.0, 0.25, 0.25)) * 2.0;
    assert!((b.inertia - want).norm() < 1e-12, "{}", b.inertia);
    // And the tip frame is e's frame: 1 m along x, turned 90°.
    let tip = c.tip_pose(&DVector::zeros(1));
    assert!((tip.translation - Vector3::x()).norm() < 1e-15);
    assert!((tip.rotation * Vector3::x() - Vector3::y()).norm() < 1e-15);
}

#[test]
fn inertia_matrix_is_symmetric_positive_definite() {
    let c = mixed();
    let mut rng = Rng::new(21);
    for _ in 0..500 {
        let (q, ..) = state(&mut rng, 4);
        let m = c.mass_matrix(&q);
        assert!((&m - m.transpose()).amax() == 0.0);
        let eig = m.clone().symmetric_eigenvalues();
        assert!(eig.min() > 1e-6, "λmin = {} at {q}", eig.min());
    }
}

#[test]
fn newton_euler_is_m_c_g() {
    let c = mixed();
    let mut rng = Rng::new(22);
    for _ in 0..500 {
        let (q, dq, _, ddq) = state(&mut rng, 4);
        let tau = c.inverse_dynamics(&q, &dq, &ddq);
        let g = c.gravity_torque(&q);
        let cm = c.coriolis(&q, &dq);
        assert!(relv(&(&cm * &dq), &c.bias(&q, &dq)) < 1e-12);
        let split = c.mass_matrix(&q) * &ddq + &cm * &dq + &g;
        assert!(relv(&split, &tau) < 1e-12, "{}", relv(&split, &tau));
    }
}

#[test]
fn mdot_minus_two_c_is_skew_and_c_is_christoffel() {
    let c = mixed();
    let n = c.dof();
    let mut rng = Rng::new(23);
    let h = 1e-6;
    for _ in 0..200 {
        let (q, dq, ..) = state(&mut rng, n);
        let cm = c.coriolis(&q, &dq);
        let s = mdot(&c, &q, &dq) - &cm * 2.0;
        assert!((&s + s.transpose()).amax() < 1e-7 * (1.0 + cm.amax()));
        // C_ij = Σ_k ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk) q̇_k, ∂ by central differences.
        let dm: Vec<DMatrix<f64>> = (0..n)
            .map(|k| {
                let mut e = DVector::zeros(n);
                e[k] = h;
                (c.mass_matrix(&(&q + &e)) - c.mass_matrix(&(&q - &e))) / (2.0 * h)
            })
            .collect();
        let christoffel = DMatrix::from_fn(n, n, |i, j| {
            (0..n)
                .map(|k| 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * dq[k])
                .sum()
        });
        assert!(rel(&cm, &christoffel) < 1e-7, "{}", rel(&cm, &christoffel));
    }
}

#[test]
fn gravity_is_the_potential_gradient_and_power_balances() {
    let c = mixed().with_gravity(Vector3::new(0.3, -1.0, -9.81));
    let n = c.dof();
    let mut rng = Rng::new(24);
    let h = 1e-6;
    for _ in 0..200 {
        let (q, dq, tau, _) = state(&mut rng, n);
        let grad = DVector::from_fn(n, |k, _| {
            let mut e = DVector::zeros(n);
            e[k] = h;
            (c.potential_energy(&(&q + &e)) - c.potential_energy(&(&q - &e))) / (2.0 * h)
        });
        assert!(relv(&grad, &c.gravity_torque(&q)) < 1e-7);
        // d/dt(T + U) = q̇ᵀ M q̈ + ½ q̇ᵀ Ṁ q̇ + gᵀ q̇ = q̇ᵀ (τ − D q̇) under the forward dynamics.
        let ddq = c.forward_dynamics(&q, &dq, &tau).expect("M > 0");
        let power = dq.dot(&(c.mass_matrix(&q) * &ddq))
            + 0.5 * dq.dot(&(mdot(&c, &q, &dq) * &dq))
            + c.gravity_torque(&q).dot(&dq);
        let want = dq.dot(&(&tau - c.damping().component_mul(&dq)));
        assert!(
            (power - want).abs() < 1e-6 * (1.0 + want.abs()),
            "{power} vs {want}"
        );
        // And the forward dynamics inverts the inverse dynamics (+ friction).
        let back = c.inverse_dynamics(&q, &dq, &ddq) + c.damping().component_mul(&dq);
        assert!(relv(&back, &tau) < 1e-10);
    }
}

#[test]
fn regressors_reproduce_the_dynamics() {
    let c = mixed();
    let n = c.dof();
    let th = c.theta();
    let mut rng = Rng::new(25);
    for _ in 0..500 {
        let (q, dq, v, a) = state(&mut rng, n);
        let tau = c.inverse_dynamics(&q, &dq, &a);
        assert!(relv(&(c.regressor(&q, &dq, &dq, &a) * &th), &tau) < 1e-12);
        let (m, cm, g) = (c.mass_matrix(&q), c.coriolis(&q, &dq), c.gravity_torque(&q));
        let want = &m * &a + &cm * &v + &g;
        assert!(relv(&(c.regressor(&q, &dq, &v, &a) * &th), &want) < 1e-12);
        assert!(relv(&(c.momentum_regressor(&q, &v) * &th), &(&m * &v)) < 1e-12);
        let ct = cm.transpose() * &v;
        assert!(relv(&(c.coriolis_t_regressor(&q, &dq, &v) * &th), &ct) < 1e-12);
        assert!(relv(&(c.gravity_regressor(&q) * &th), &g) < 1e-12);
    }
}

#[test]
fn filtered_regressor_identity_needs_no_acceleration() {
    // τ = d/dt[Y_p(q, q̇) θ] − Y_c(q, q̇, q̇) θ + Y_g(q) θ along q(t) = q + t q̇ + ½ t² q̈.
    let c = mixed();
    let n = c.dof();
    let th = c.theta();
    let mut rng = Rng::new(26);
    let h = 1e-5;
    for _ in 0..200 {
        let (q, dq, _, ddq) = state(&mut rng, n);
        let at = |t: f64| {
            let qt = &q + &dq * t + &ddq * (0.5 * t * t);
            let dqt = &dq + &ddq * t;
            c.momentum_regressor(&qt, &dqt) * &th
        };
        let dp = (at(h) - at(-h)) / (2.0 * h);
        let rhs = dp - c.coriolis_t_regressor(&q, &dq, &dq) * &th + c.gravity_regressor(&q) * &th;
        let tau = c.inverse_dynamics(&q, &dq, &ddq);
        assert!(relv(&rhs, &tau) < 1e-7, "{}", relv(&rhs, &tau));
    }
}

#[test]
fn base_parameters_reproduce_the_regressor() {
    for c in [mixed(), mixed().with_gravity(Vector3::zeros())] {
        let bp = c.base_parameters();
        let (n, th) = (c.dof(), c.theta());
        let thb = c.theta_base();
        assert_eq!(thb.len(), bp.rank());
        assert!(bp.rank() < 10 * n && bp.rank() > n);
        // A clear gap between the kept and the dropped pivots.
        let d = bp.r_diagonal();
        let r0 = d[0];
        assert!(d[bp.rank() - 1] > 1e-5 * r0, "{d:?}");
        assert!(d[bp.rank()..].iter().all(|&x| x < 1e-11 * r0), "{d:?}");
        let mut rng = Rng::new(27);
        for _ in 0..300 {
            let (q, dq, v, a) = state(&mut rng, n);
            let y = c.regressor(&q, &dq, &v, &a);
            let yb = c.base_regressor(&q, &dq, &v, &a);
            assert!(relv(&(&yb * &thb), &(&y * &th)) < 1e-9);
            // Any θ, not only the URDF's: Y_b K θ' = Y θ'.
            let th2 = rvec(&mut rng, 10 * n, 1.0);
            assert!(relv(&(&yb * bp.theta_base(&th2)), &(&y * &th2)) < 1e-8);
        }
    }
}

#[test]
fn jacobian_matches_finite_differences_of_the_pose() {
    let c = mixed();
    let n = c.dof();
    let mut rng = Rng::new(28);
    let h = 1e-6;
    for _ in 0..200 {
        let (q, dq, ..) = state(&mut rng, n);
        let (p1, p0) = (c.tip_pose(&(&q + &dq * h)), c.tip_pose(&(&q - &dq * h)));
        let j = c.tip_jacobian(&q);
        let v = &j * &dq;
        let fd = (p1.translation - p0.translation) / (2.0 * h);
        assert!((Vector3::new(v[0], v[1], v[2]) - fd).norm() < 1e-6 * (1.0 + fd.norm()));
        // ω from Ṙ Rᵀ.
        let rdot = (p1.rotation - p0.rotation) / (2.0 * h);
        let w = rdot * c.tip_pose(&q).rotation.transpose();
        let fdw = Vector3::new(
            w[(2, 1)] - w[(1, 2)],
            w[(0, 2)] - w[(2, 0)],
            w[(1, 0)] - w[(0, 1)],
        ) * 0.5;
        assert!((Vector3::new(v[3], v[4], v[5]) - fdw).norm() < 1e-6 * (1.0 + fdw.norm()));
    }
}

#[test]
fn inertial_frame_rotation_is_applied() {
    // A tensor diag(1, 2, 3) in a frame turned 90° about z is diag(2, 1, 3) in the link's.
    let link = |rpy: &str, d: [f64; 3]| {
        format!(
            r#"<robot name="r"><link name="b"/><link name="l"><inertial>
               <origin xyz="0.1 0.2 0.3" rpy="{rpy}"/><mass value="2"/>
               <inertia ixx="{}" ixy="0" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial></link>
               <joint name="j" type="continuous"><parent link="b"/><child link="l"/>
               <axis xyz="1 0 0"/></joint></robot>"#,
            d[0], d[1], d[2]
        )
    };
    let a = Chain::from_urdf_str(&link("0 0 1.5707963267948966", [1.0, 2.0, 3.0]), None, "l")
        .expect("a");
    let b = Chain::from_urdf_str(&link("0 0 0", [2.0, 1.0, 3.0]), None, "l").expect("b");
    assert!((a.theta() - b.theta()).amax() < 1e-15);
}

/// The general chain on `two_link.urdf` is the hand-written [`TwoLink`].
#[test]
fn two_link_urdf_matches_the_hand_written_model() {
    let c = Chain::from_urdf_str(TWO_LINK, Some("base"), "ee").expect("two-link loads");
    assert_eq!(c.joint_names(), ["joint1", "joint2"]);
    let arm = TwoLink::paper();
    let th = c.theta();
    let mut rng = Rng::new(29);
    type V2 = SVector<f64, 2>;
    let to2 = |x: &DVector<f64>| V2::new(x[0], x[1]);
    for _ in 0..2000 {
        let (q, dq, v, a) = state(&mut rng, 2);
        let m = c.mass_matrix(&q);
        let cm = c.coriolis(&q, &dq);
        let m2 = arm.inertia(&to2(&q));
        let c2 = arm.coriolis(&to2(&q), &to2(&dq));
        let m2d = DMatrix::from_fn(2, 2, |i, j| m2[(i, j)]);
        let c2d = DMatrix::from_fn(2, 2, |i, j| c2[(i, j)]);
        assert!(rel(&m, &m2d) < 1e-12, "M {m} vs {m2d}");
        assert!(rel(&cm, &c2d) < 1e-12, "C {cm} vs {c2d}");
        assert!(c.gravity_torque(&q).amax() < 1e-12);
        let y = c.regressor(&q, &dq, &v, &a) * &th;
        let y2 = arm.regressor(&to2(&q), &to2(&dq), &to2(&v), &to2(&a)) * arm.theta();
        assert!(relv(&y, &DVector::from_column_slice(y2.as_slice())) < 1e-12);
        let (p, j) = arm.kinematics(&to2(&q));
        let (pc, jc) = (c.tip_pose(&q).translation, c.tip_jacobian(&q));
        assert!((pc - Vector3::new(p[0], p[1], 0.0)).norm() < 1e-12);
        for (r, cc) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            assert!((jc[(r, cc)] - j[(r, cc)]).abs() < 1e-12);
        }
    }
    // α, β, ε, plus the structurally identifiable m_e·c_y (η, zero here).
    assert_eq!(c.base_parameters().rank(), 4);
}

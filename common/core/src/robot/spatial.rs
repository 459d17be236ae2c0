//! Spatial algebra: rigid transforms, 6D motion and force vectors, inertial parameters.
//!
//! Conventions (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, angular part first):
//!
//! - A [`Transform`] `(R, p)` places a child frame in its parent: a point with child
//!   coordinates `x` has parent coordinates `R x + p`.
//! - A motion vector is `[ω; v]` (a [`Vector6`]): the angular velocity and the velocity of
//!   the body point that is at the origin of the frame it is expressed in.
//! - A force vector is `[n; f]`: the moment about the frame's origin and the force.
//! - `v ×ₘ m = [ω×ω₂; ω×v₂ + v×ω₂]`, `v ×* f = [ω×n + v×f; ω×f]`, and power is `mᵀf`.
//! - [`Inertial`] holds the ten standard parameters about the frame origin:
//!   `[m, m·c_x, m·c_y, m·c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz]`, with `c` the centre of
//!   mass and `I` the rotational inertia tensor about the **origin** (not the centre of
//!   mass), products of inertia with the tensor's sign (`I_xy = −∫ x y dm`, as in URDF).

use nalgebra::{Matrix3, Matrix6, Rotation3, SMatrix, Vector3, Vector6};

/// A rigid transform: `x_parent = rotation · x_child + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Orientation of the child frame's axes in the parent frame.
    pub rotation: Matrix3<f64>,
    /// Position of the child frame's origin in the parent frame.
    pub translation: Vector3<f64>,
}

impl Transform {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// URDF `<origin xyz rpy>`: `R = Rz(yaw) Ry(pitch) Rx(roll)` (fixed axes x, y, z).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self {
            rotation: Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).into_inner(),
            translation: Vector3::from(xyz),
        }
    }

    /// `self ∘ child`: places `child`'s frame (given in `self`'s child frame) in `self`'s parent.
    pub fn compose(&self, child: &Transform) -> Transform {
        Transform {
            rotation: self.rotation * child.rotation,
            translation: self.rotation * child.translation + self.translation,
        }
    }

    /// A motion vector given in the child frame, expressed in the parent frame.
    pub fn motion_to_parent(&self, m: &Vector6<f64>) -> Vector6<f64> {
        let w = self.rotation * ang(m);
        let v = self.rotation * lin(m) + self.translation.cross(&w);
        join(&w, &v)
    }

    /// A motion vector given in the parent frame, expressed in the child frame.
    pub fn motion_to_child(&self, m: &Vector6<f64>) -> Vector6<f64> {
        let w = ang(m);
        let v = lin(m) + w.cross(&self.translation);
        let rt = self.rotation.transpose();
        join(&(rt * w), &(rt * v))
    }

    /// A force vector given in the child frame, expressed in the parent frame.
    pub fn force_to_parent(&self, f: &Vector6<f64>) -> Vector6<f64> {
        let force = self.rotation * lin(f);
        let n = self.rotation * ang(f) + self.translation.cross(&force);
        join(&n, &force)
    }
}

/// The angular (first) half of a spatial vector.
pub fn ang(x: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}

/// The linear (second) half of a spatial vector.
pub fn lin(x: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(x[3], x[4], x[5])
}

/// `[a; b]`.
pub fn join(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a[0], a[1], a[2], b[0], b[1], b[2])
}

/// `v ×ₘ m`, the motion cross product.
pub fn cross_motion(v: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let (w, vl) = (ang(v), lin(v));
    let (w2, v2) = (ang(m), lin(m));
    join(&w.cross(&w2), &(w.cross(&v2) + vl.cross(&w2)))
}

/// `v ×* f`, the force cross product.
pub fn cross_force(v: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (w, vl) = (ang(v), lin(v));
    let (n, fl) = (ang(f), lin(f));
    join(&(w.cross(&n) + vl.cross(&fl)), &w.cross(&fl))
}

/// The 6×6 matrix of `f ↦ v ×* f`.
pub fn cross_force_matrix(v: &Vector6<f64>) -> Matrix6<f64> {
    let (w, vl) = (skew(&ang(v)), skew(&lin(v)));
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    x.fixed_view_mut::<3, 3>(0, 3).copy_from(&vl);
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    x
}

/// `[a]×`, so that `skew(a) b = a × b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)
}

/// The ten standard inertial parameters of a rigid body about a frame's origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass `m`, kg.
    pub mass: f64,
    /// First moment `h = m·c`, kg·m (`c` the centre of mass).
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the frame's origin (symmetric), kg·m².
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// No mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// A body of mass `mass` with centre of mass `com` and rotational inertia `i_com` about
    /// its centre of mass, all in this frame's axes (parallel-axis theorem).
    pub fn from_com(mass: f64, com: Vector3<f64>, i_com: Matrix3<f64>) -> Self {
        Self {
            mass,
            first_moment: com * mass,
            inertia: i_com + steiner(mass, &com),
        }
    }

    /// The parameters as `[m, h_x, h_y, h_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz]`.
    pub fn to_theta(&self) -> [f64; 10] {
        let (h, i) = (&self.first_moment, &self.inertia);
        [
            self.mass,
            h[0],
            h[1],
            h[2],
            i[(0, 0)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 1)],
            i[(1, 2)],
            i[(2, 2)],
        ]
    }

    /// The inverse of [`Self::to_theta`].
    pub fn from_theta(t: &[f64; 10]) -> Self {
        Self {
            mass: t[0],
            first_moment: Vector3::new(t[1], t[2], t[3]),
            inertia: Matrix3::new(t[4], t[5], t[6], t[5], t[7], t[8], t[6], t[8], t[9]),
        }
    }

    /// Centre of mass (`None` without mass).
    pub fn com(&self) -> Option<Vector3<f64>> {
        (self.mass > 0.0).then(|| self.first_moment / self.mass)
    }

    /// Rotational inertia about the centre of mass (`None` without mass).
    pub fn inertia_about_com(&self) -> Option<Matrix3<f64>> {
        let c = self.com()?;
        Some(self.inertia - steiner(self.mass, &c))
    }

    /// The same body's parameters about the parent frame's origin, in the parent's axes,
    /// when this frame is placed by `x` in the parent (linear in the parameters).
    pub fn transformed(&self, x: &Transform) -> Inertial {
        let (r, p) = (&x.rotation, &x.translation);
        let h = r * self.first_moment;
        let i_rot = r * self.inertia * r.transpose();
        // Σ m (|x'|² 1 − x' x'ᵀ) with x' = R x + p.
        let cross = Matrix3::identity() * (2.0 * p.dot(&h)) - h * p.transpose() - p * h.transpose();
        Inertial {
            mass: self.mass,
            first_moment: h + p * self.mass,
            inertia: i_rot + cross + steiner(self.mass, p),
        }
    }

    /// The sum of two bodies (both about the same origin, in the same axes).
    pub fn add(&self, o: &Inertial) -> Inertial {
        Inertial {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            inertia: self.inertia + o.inertia,
        }
    }

    /// The 6×6 spatial inertia `[[I, [h]×], [[h]×ᵀ, m·1]]` acting on `[ω; v]`.
    pub fn matrix(&self) -> Matrix6<f64> {
        let s = skew(&self.first_moment);
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.inertia);
        x.fixed_view_mut::<3, 3>(0, 3).copy_from(&s);
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&s.transpose());
        x.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.mass));
        x
    }
}

/// `m (|c|² 1 − c cᵀ)`, the parallel-axis term.
fn steiner(m: f64, c: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m
}

/// `K(u)` with `I·u = K(u)·θ` for the spatial inertia `I` of parameters
/// `θ = [m, h, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz]` ([`Inertial::to_theta`]).
pub fn inertia_regressor(u: &Vector6<f64>) -> SMatrix<f64, 6, 10> {
    let (w, v) = (ang(u), lin(u));
    let mut k = SMatrix::<f64, 6, 10>::zeros();
    // n = I ω + h × v = I ω − [v]× h.
    k.fixed_view_mut::<3, 3>(0, 1).copy_from(&(-skew(&v)));
    k[(0, 4)] = w[0];
    k[(0, 5)] = w[1];
    k[(0, 6)] = w[2];
    k[(1, 5)] = w[0];
    k[(1, 7)] = w[1];
    k[(1, 8)] = w[2];
    k[(2, 6)] = w[0];
    k[(2, 8)] = w[1];
    k[(2, 9)] = w[2];
    // f = m v + ω × h.
    k[(3, 0)] = v[0];
    k[(4, 0)] = v[1];
    k[(5, 0)] = v[2];
    k.fixed_view_mut::<3, 3>(3, 1).copy_from(&skew(&w));
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn rv(rng: &mut Rng) -> Vector6<f64> {
        Vector6::from_fn(|_, _| rng.normal())
    }

    fn random_body(rng: &mut Rng) -> Inertial {
        let a = Matrix3::from_fn(|_, _| rng.normal());
        let i_com = a * a.transpose() + Matrix3::identity() * 0.1;
        Inertial::from_com(
            1.0 + rng.uniform(),
            Vector3::from_fn(|_, _| rng.normal()),
            i_com,
        )
    }

    fn random_transform(rng: &mut Rng) -> Transform {
        Transform::from_xyz_rpy(
            [rng.normal(), rng.normal(), rng.normal()],
            [rng.normal(), rng.normal(), rng.normal()],
        )
    }

    #[test]
    fn inertia_regressor_matches_the_matrix() {
        let mut rng = Rng::new(1);
        for _ in 0..100 {
            let b = random_body(&mut rng);
            let u = rv(&mut rng);
            let th = nalgebra::SVector::<f64, 10>::from(b.to_theta());
            assert!(
                (inertia_regressor(&u) * th - b.matrix() * u).norm() < 1e-12 * (1.0 + u.norm())
            );
            assert_eq!(Inertial::from_theta(&b.to_theta()), b);
        }
    }

    #[test]
    fn transforms_preserve_power_and_kinetic_energy() {
        let mut rng = Rng::new(2);
        for _ in 0..100 {
            let x = random_transform(&mut rng);
            let (m, f) = (rv(&mut rng), rv(&mut rng));
            // Power is frame independent.
            let p0 = m.dot(&f);
            let p1 = x.motion_to_parent(&m).dot(&x.force_to_parent(&f));
            assert!((p0 - p1).abs() < 1e-12 * (1.0 + m.norm() * f.norm()));
            assert!(
                (x.motion_to_child(&x.motion_to_parent(&m)) - m).norm() < 1e-12 * (1.0 + m.norm())
            );
            // Kinetic energy and the inertia's transform.
            let b = random_body(&mut rng);
            let e0 = m.dot(&(b.matrix() * m));
            let mp = x.motion_to_parent(&m);
            let e1 = mp.dot(&(b.transformed(&x).matrix() * mp));
            assert!((e0 - e1).abs() < 1e-10 * (1.0 + e0.abs()));
            // The momentum transforms as a force.
            let h0 = x.force_to_parent(&(b.matrix() * m));
            let h1 = b.transformed(&x).matrix() * mp;
            assert!((h0 - h1).norm() < 1e-10 * (1.0 + h0.norm()));
            // v ×* f is the dual of v ×ₘ: (v ×ₘ m)·f = −m·(v ×* f).
            let v = rv(&mut rng);
            let lhs = cross_motion(&v, &m).dot(&f);
            assert!((lhs + m.dot(&cross_force(&v, &f))).abs() < 1e-12 * (1.0 + lhs.abs()));
            assert!((cross_force_matrix(&v) * f - cross_force(&v, &f)).norm() < 1e-12);
        }
    }

    #[test]
    fn com_round_trip() {
        let mut rng = Rng::new(3);
        let b = random_body(&mut rng);
        let back = Inertial::from_com(
            b.mass,
            b.com().expect("mass"),
            b.inertia_about_com().expect("mass"),
        );
        assert!((back.inertia - b.inertia).norm() < 1e-12);
        assert!(Inertial::zero().com().is_none());
    }
}

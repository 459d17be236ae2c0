//! The 3D scene's geometry: the arms' link strips, their paths, the wall, in the `world`
//! frame, and the Foxglove types they are drawn with.

use super::*;

/// The frame every entity is in: the arms' common base at the origin (the paper's arm: x
/// right, y up; an arm from URDF: its base link's axes).
pub const FRAME: &str = "world";

pub(super) const LINK_THICKNESS: f64 = 0.06;

pub(super) const PATH_THICKNESS: f64 = 0.02;

pub(super) const JOINT_SIZE: f64 = 0.12;

pub(super) const WALL_DEPTH: f64 = 0.2;

pub(super) const MASTER: Color = Color {
    r: 0.12,
    g: 0.47,
    b: 0.71,
    a: 1.0,
};

pub(super) const SLAVE: Color = Color {
    r: 0.84,
    g: 0.15,
    b: 0.16,
    a: 1.0,
};

pub(super) const WALL: Color = Color {
    r: 0.5,
    g: 0.5,
    b: 0.5,
    a: 0.8,
};

/// Side of the square of plane drawn for a wall in space, m, and its thickness behind
/// the surface.
pub(super) const PLANE_SIZE: f64 = 1.0;

pub(super) const PLANE_DEPTH: f64 = 0.02;

/// A wall in space: a square slab [`PLANE_SIZE`] wide centred on `at` (a point of the
/// plane), its material [`PLANE_DEPTH`] deep behind the surface (against the `normal`,
/// which points to free space); the cube's z axis along the normal.
pub(super) fn plane_slab(at: [f64; 3], normal: [f64; 3]) -> CubePrimitive {
    let n = nalgebra::Vector3::from(normal).normalize();
    let r = nalgebra::UnitQuaternion::rotation_between(&nalgebra::Vector3::z(), &n).unwrap_or_else(
        || {
            nalgebra::UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::x_axis(),
                std::f64::consts::PI,
            )
        },
    );
    let c = nalgebra::Vector3::from(at) - n * (0.5 * PLANE_DEPTH);
    CubePrimitive {
        pose: Some(Pose {
            position: Some(v3(c.x, c.y, c.z)),
            orientation: Some(Quaternion {
                x: r.i,
                y: r.j,
                z: r.k,
                w: r.w,
            }),
        }),
        size: Some(v3(PLANE_SIZE, PLANE_SIZE, PLANE_DEPTH)),
        color: Some(WALL),
    }
}

/// A line through `points`, `thickness` m wide.
pub(super) fn line_strip(points: Vec<Point3>, thickness: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(identity()),
        thickness,
        scale_invariant: false,
        points,
        color: Some(color),
        colors: vec![],
        indices: vec![],
    }
}

pub(super) fn v3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

pub(super) fn identity() -> Pose {
    at_point(&Point3 {
        x: 0.0,
        y: 0.0,
        z: 0.0,
    })
}

pub(super) fn at_point(p: &Point3) -> Pose {
    Pose {
        position: Some(v3(p.x, p.y, p.z)),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

pub(super) fn stamp(unix_ns: u64) -> Timestamp {
    Timestamp::new(
        (unix_ns / 1_000_000_000) as u32,
        (unix_ns % 1_000_000_000) as u32,
    )
}

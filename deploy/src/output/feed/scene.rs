//! The 3D scene's geometry: the arms' link strips, their paths, the wall, in the `world`
//! frame, and the Foxglove types they are drawn with.

use super::*;

/// The frame every entity is in: the arms' common base at the origin, x right, y up.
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

/// Base, elbow and end effector of a two-link arm at `q`.
pub(super) fn arm_points((l1, le): (f64, f64), q: [f64; 2]) -> [Point3; 3] {
    let elbow = (l1 * q[0].cos(), l1 * q[0].sin());
    let tip = (
        elbow.0 + le * (q[0] + q[1]).cos(),
        elbow.1 + le * (q[0] + q[1]).sin(),
    );
    [
        Point3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        Point3 {
            x: elbow.0,
            y: elbow.1,
            z: 0.0,
        },
        Point3 {
            x: tip.0,
            y: tip.1,
            z: 0.0,
        },
    ]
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

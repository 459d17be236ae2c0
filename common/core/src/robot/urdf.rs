//! Loading a [`Chain`] from URDF (parsed by `urdf-rs`).
//!
//! What is read, and how:
//!
//! - The path from `base` to `tip` (each link has at most one parent joint). Its
//!   `revolute`, `continuous` and `prismatic` joints are the chain's joints, in order;
//!   `floating` and `planar` (and `spherical`) joints on it are refused.
//! - Fixed joints on the path are folded into the next moving joint's origin (before the
//!   first moving joint) or merged into the body they hang from (after it), with the tip's
//!   frame kept as [`Chain::tip_link`]'s placement in the last body.
//! - Everything rigidly attached to a moving body is merged into it: its own link, the
//!   links after it on the path up to the next moving joint (the tip and what hangs below
//!   the tip included), and side branches. A side branch through a *moving* joint (a
//!   gripper's fingers) is locked at that joint's position 0 and merged too
//!   ([`Chain::locked_joints`]), whatever the joint's type; mimic relations are not applied.
//! - Merging sums the ten parameters about the body frame (mass, first moment, and the
//!   rotational inertia moved by the parallel-axis theorem after rotating the URDF tensor by
//!   the `<inertial><origin rpy>`).
//! - `<dynamics damping>` is the joint's known viscous friction; Coulomb `friction` is not
//!   read. `<limit>` is read, not enforced. Geometry (meshes included) is ignored.
//!
//! Checks (each a [`UrdfError`] naming the element): the text parses; link and joint names
//! are unique; joints name existing links; no link has two parents; base and tip exist and
//! the tip descends from the base through at least one moving joint; axes are non-zero;
//! every number used is finite (limits may be infinite); damping is non-negative; every
//! merged link has a non-negative mass and a positive semi-definite inertia about its
//! centre of mass; and the subtree each moving joint carries (at `q = 0`) has a positive
//! mass and a positive-definite rotational inertia about its centre of mass. The last is
//! conservative (a point mass on a prismatic last joint is refused) but guarantees that
//! no joint moves a massless or inertia-free load.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use super::base::BaseParameters;
use super::chain::{Chain, Joint, JointKind, JointLimits, STANDARD_GRAVITY};
use super::regressor::base_parameters;
use super::spatial::{Inertial, Transform};

/// Why a URDF could not be loaded as a chain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("reading {path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The system's message.
        message: String,
    },
    /// The text is not URDF `urdf-rs` can parse.
    #[error("URDF does not parse: {0}")]
    Parse(String),
    /// Two `<link>` elements share a name.
    #[error("two links are named {0:?}")]
    DuplicateLink(String),
    /// Two `<joint>` elements share a name.
    #[error("two joints are named {0:?}")]
    DuplicateJoint(String),
    /// A joint names a link that does not exist.
    #[error("joint {joint:?} names link {link:?}, which does not exist")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints.
    #[error("link {link:?} has two parents (joints {first:?} and {second:?})")]
    TwoParents {
        /// The link.
        link: String,
        /// One parent joint.
        first: String,
        /// The other.
        second: String,
    },
    /// The tip link is not in the URDF.
    #[error("tip link {0:?} is not in the URDF")]
    TipNotFound(String),
    /// The base link is not in the URDF.
    #[error("base link {0:?} is not in the URDF")]
    BaseNotFound(String),
    /// The tip does not descend from the base.
    #[error("no chain from base link {base:?} to tip link {tip:?}")]
    NoChain {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
    },
    /// The path from base to tip has no moving joint.
    #[error("the chain from {base:?} to {tip:?} has no moving joint")]
    NoMovingJoint {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
    },
    /// A joint on the chain is of a type the chain does not model.
    #[error("joint {joint:?} is of type {kind}, unsupported on a serial chain")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A moving joint's axis is zero.
    #[error("joint {joint:?} has a zero axis")]
    ZeroAxis {
        /// The joint.
        joint: String,
    },
    /// A number that is used is NaN or infinite.
    #[error("{element} has a non-finite number")]
    NonFinite {
        /// The element, e.g. `joint "j1" <origin>`.
        element: String,
    },
    /// A joint's damping is negative.
    #[error("joint {joint:?} has negative damping {value}")]
    NegativeDamping {
        /// The joint.
        joint: String,
        /// The damping read.
        value: f64,
    },
    /// A link's inertia is not physical.
    #[error("link {link:?}: {reason}")]
    NonPhysicalInertia {
        /// The link.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// What a moving joint carries has no mass or no inertia.
    #[error("joint {joint:?} carries {reason}")]
    DegenerateInertia {
        /// The joint.
        joint: String,
        /// What is wrong.
        reason: String,
    },
}

impl Chain {
    /// Loads the chain from `base` (or, with `None`, the root above the tip) to `tip` from
    /// URDF text, under [`STANDARD_GRAVITY`] (see [`Chain::with_gravity`]).
    pub fn from_urdf_str(text: &str, base: Option<&str>, tip: &str) -> Result<Chain, UrdfError> {
        if nesting_depth(text) > MAX_DEPTH {
            return Err(UrdfError::Parse(format!(
                "elements nested deeper than {MAX_DEPTH}"
            )));
        }
        let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse(e.to_string()))?;
        build(&robot, base, tip)
    }

    /// [`Chain::from_urdf_str`] on a file's contents (no xacro).
    pub fn from_urdf_file(
        path: impl AsRef<Path>,
        base: Option<&str>,
        tip: &str,
    ) -> Result<Chain, UrdfError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| UrdfError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_urdf_str(&text, base, tip)
    }
}

/// The deepest element nesting accepted: URDF needs 5, and the XML parser under `urdf-rs`
/// recurses per level (10,000 levels overflow a test thread's stack).
const MAX_DEPTH: usize = 64;

/// An upper bound of the element nesting depth of XML text (comments, CDATA, declarations
/// and quoted attribute values skipped), without parsing it.
fn nesting_depth(text: &str) -> usize {
    let b = text.as_bytes();
    let skip_to = |from: usize, end: &str| {
        text[from..]
            .find(end)
            .map_or(b.len(), |k| from + k + end.len())
    };
    let (mut i, mut depth, mut max) = (0, 0usize, 0);
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        // `<` is ASCII, so `i` is a character boundary.
        let rest = &text[i..];
        if rest.starts_with("<!--") {
            i = skip_to(i, "-->");
        } else if rest.starts_with("<![CDATA[") {
            i = skip_to(i, "]]>");
        } else if rest.starts_with("<?") || rest.starts_with("<!") {
            i = skip_to(i, ">");
        } else {
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (Some(q), c) if c == q => quote = None,
                    (None, c @ (b'"' | b'\'')) => quote = Some(c),
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            if rest.starts_with("</") {
                depth = depth.saturating_sub(1);
            } else if b.get(j.wrapping_sub(1)) != Some(&b'/') {
                depth += 1;
                max = max.max(depth);
            }
            i = j + 1;
        }
    }
    max
}

fn finite(values: &[f64], element: impl FnOnce() -> String) -> Result<(), UrdfError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(UrdfError::NonFinite { element: element() })
    }
}

fn joint_origin(j: &urdf_rs::Joint) -> Result<Transform, UrdfError> {
    let (xyz, rpy) = (j.origin.xyz.0, j.origin.rpy.0);
    finite(&[xyz, rpy].concat(), || {
        format!("joint {:?} <origin>", j.name)
    })?;
    Ok(Transform::from_xyz_rpy(xyz, rpy))
}

/// A link's inertial parameters about its own frame, checked.
fn link_inertial(l: &urdf_rs::Link) -> Result<Inertial, UrdfError> {
    let i = &l.inertial;
    let t = &i.inertia;
    let values = [
        i.origin.xyz.0.as_slice(),
        i.origin.rpy.0.as_slice(),
        &[i.mass.value, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz],
    ]
    .concat();
    finite(&values, || format!("link {:?} <inertial>", l.name))?;
    let bad = |reason: String| UrdfError::NonPhysicalInertia {
        link: l.name.clone(),
        reason,
    };
    let m = i.mass.value;
    if m < 0.0 {
        return Err(bad(format!("negative mass {m}")));
    }
    let tensor = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    let eig = tensor.symmetric_eigenvalues();
    let scale = eig.iter().fold(0.0_f64, |a, e| a.max(e.abs()));
    if eig.min() < -1e-12 * scale.max(f64::MIN_POSITIVE) {
        return Err(bad(format!(
            "inertia tensor is not positive semi-definite (eigenvalue {:e})",
            eig.min()
        )));
    }
    let frame = Transform::from_xyz_rpy(i.origin.xyz.0, i.origin.rpy.0);
    // The tensor is about the centre of mass in the inertial frame's axes.
    let r = frame.rotation;
    Ok(Inertial::from_com(
        m,
        frame.translation,
        r * tensor * r.transpose(),
    ))
}

struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    links: HashMap<&'a str, usize>,
    parent: HashMap<&'a str, usize>,
    children: HashMap<&'a str, Vec<usize>>,
}

impl<'a> Tree<'a> {
    fn new(robot: &'a urdf_rs::Robot) -> Result<Self, UrdfError> {
        let mut links = HashMap::new();
        for (k, l) in robot.links.iter().enumerate() {
            if links.insert(l.name.as_str(), k).is_some() {
                return Err(UrdfError::DuplicateLink(l.name.clone()));
            }
        }
        let mut names = HashSet::new();
        let mut parent: HashMap<&str, usize> = HashMap::new();
        let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
        for (k, j) in robot.joints.iter().enumerate() {
            if !names.insert(j.name.as_str()) {
                return Err(UrdfError::DuplicateJoint(j.name.clone()));
            }
            for link in [&j.parent.link, &j.child.link] {
                if !links.contains_key(link.as_str()) {
                    return Err(UrdfError::UnknownLink {
                        joint: j.name.clone(),
                        link: link.clone(),
                    });
                }
            }
            if let Some(&other) = parent.get(j.child.link.as_str()) {
                return Err(UrdfError::TwoParents {
                    link: j.child.link.clone(),
                    first: robot.joints[other].name.clone(),
                    second: j.name.clone(),
                });
            }
            parent.insert(j.child.link.as_str(), k);
            children.entry(j.parent.link.as_str()).or_default().push(k);
        }
        Ok(Self {
            robot,
            links,
            parent,
            children,
        })
    }

    fn link(&self, name: &str) -> &'a urdf_rs::Link {
        &self.robot.links[self.links[name]]
    }

    /// The joints from `base` (or the root) down to `tip`, and the base's name.
    fn path(&self, base: Option<&str>, tip: &str) -> Result<(Vec<usize>, &'a str), UrdfError> {
        let no_chain = || UrdfError::NoChain {
            base: base.unwrap_or("(root)").to_string(),
            tip: tip.to_string(),
        };
        let mut path = Vec::new();
        let mut cur: &'a str = self.robot.links[self.links[tip]].name.as_str();
        let mut seen = HashSet::new();
        loop {
            if Some(cur) == base {
                break;
            }
            if !seen.insert(cur) {
                return Err(no_chain());
            }
            match self.parent.get(cur) {
                Some(&j) => {
                    path.push(j);
                    cur = self.robot.joints[j].parent.link.as_str();
                }
                None if base.is_none() => break,
                None => return Err(no_chain()),
            }
        }
        path.reverse();
        Ok((path, cur))
    }

    /// Adds `link` and everything below it (except through `skip`) to `body`, with `at`
    /// placing `link` in the body frame; off-path moving joints are locked at 0.
    fn merge(
        &self,
        body: &mut Inertial,
        link: &'a str,
        at: Transform,
        skip: Option<usize>,
        locked: &mut Vec<String>,
    ) -> Result<(), UrdfError> {
        let mut stack = vec![(link, at, skip)];
        while let Some((name, x, skip)) = stack.pop() {
            *body = body.add(&link_inertial(self.link(name))?.transformed(&x));
            for &c in self.children.get(name).map(Vec::as_slice).unwrap_or(&[]) {
                if Some(c) == skip {
                    continue;
                }
                let j = &self.robot.joints[c];
                if j.joint_type != urdf_rs::JointType::Fixed {
                    locked.push(j.name.clone());
                }
                stack.push((j.child.link.as_str(), x.compose(&joint_origin(j)?), None));
            }
        }
        Ok(())
    }
}

fn moving_joint(j: &urdf_rs::Joint, origin: Transform) -> Result<Option<Joint>, UrdfError> {
    use urdf_rs::JointType as T;
    let kind = match j.joint_type {
        T::Fixed => return Ok(None),
        T::Revolute => JointKind::Revolute,
        T::Continuous => JointKind::Continuous,
        T::Prismatic => JointKind::Prismatic,
        ref other => {
            return Err(UrdfError::UnsupportedJoint {
                joint: j.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            })
        }
    };
    let axis = Vector3::from(j.axis.xyz.0);
    finite(axis.as_slice(), || format!("joint {:?} <axis>", j.name))?;
    let norm = axis.norm();
    if norm.is_nan() || norm <= 1e-12 {
        return Err(UrdfError::ZeroAxis {
            joint: j.name.clone(),
        });
    }
    let lim = &j.limit;
    if [lim.lower, lim.upper, lim.effort, lim.velocity]
        .iter()
        .any(|v| v.is_nan())
    {
        return Err(UrdfError::NonFinite {
            element: format!("joint {:?} <limit>", j.name),
        });
    }
    let (lower, upper) = match kind {
        JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        _ => (lim.lower, lim.upper),
    };
    let limits = JointLimits {
        lower,
        upper,
        effort: lim.effort,
        velocity: lim.velocity,
    };
    let damping = j.dynamics.as_ref().map_or(0.0, |d| d.damping);
    finite(&[damping], || format!("joint {:?} <dynamics>", j.name))?;
    if damping < 0.0 {
        return Err(UrdfError::NegativeDamping {
            joint: j.name.clone(),
            value: damping,
        });
    }
    Ok(Some(Joint {
        name: j.name.clone(),
        link: j.child.link.clone(),
        kind,
        axis: axis / norm,
        origin,
        inertial: Inertial::zero(),
        damping,
        limits,
    }))
}

fn build(robot: &urdf_rs::Robot, base: Option<&str>, tip: &str) -> Result<Chain, UrdfError> {
    let tree = Tree::new(robot)?;
    if !tree.links.contains_key(tip) {
        return Err(UrdfError::TipNotFound(tip.to_string()));
    }
    if let Some(b) = base {
        if !tree.links.contains_key(b) {
            return Err(UrdfError::BaseNotFound(b.to_string()));
        }
    }
    let (path, base_name) = tree.path(base, tip)?;
    let mut joints: Vec<Joint> = Vec::new();
    let mut locked = Vec::new();
    // The current link's placement in the last body frame (or the base frame).
    let mut pending = Transform::identity();
    for (k, &ji) in path.iter().enumerate() {
        let j = &robot.joints[ji];
        let origin = pending.compose(&joint_origin(j)?);
        match moving_joint(j, origin)? {
            Some(mj) => {
                joints.push(mj);
                pending = Transform::identity();
            }
            None => pending = origin,
        }
        // The child link (and what hangs from it off the path) belongs to the last body.
        if let Some(body) = joints.last_mut() {
            let next = path.get(k + 1).copied();
            tree.merge(
                &mut body.inertial,
                &j.child.link,
                pending,
                next,
                &mut locked,
            )?;
        }
    }
    if joints.is_empty() {
        return Err(UrdfError::NoMovingJoint {
            base: base_name.to_string(),
            tip: tip.to_string(),
        });
    }
    check_subtrees(&joints)?;
    let mut chain = Chain {
        joints,
        base_link: base_name.to_string(),
        tip_link: tip.to_string(),
        tip: pending,
        gravity: Vector3::from(STANDARD_GRAVITY),
        locked,
        base_params: BaseParameters::empty(),
    };
    chain.base_params = base_parameters(&chain);
    Ok(chain)
}

/// Each moving joint's subtree (at `q = 0`) has mass and a positive-definite inertia.
fn check_subtrees(joints: &[Joint]) -> Result<(), UrdfError> {
    let mut carried = Inertial::zero();
    for (i, j) in joints.iter().enumerate().rev() {
        if let Some(next) = joints.get(i + 1) {
            carried = carried.transformed(&next.placement(0.0));
        }
        carried = carried.add(&j.inertial);
        let bad = |reason: String| UrdfError::DegenerateInertia {
            joint: j.name.clone(),
            reason,
        };
        if carried.mass.is_nan() || carried.mass <= 0.0 {
            return Err(bad(format!("no mass (link {:?} and beyond)", j.link)));
        }
        let ic = carried.inertia_about_com().unwrap_or_else(Matrix3::zeros);
        let eig = ic.symmetric_eigenvalues();
        if !eig.iter().all(|e| e.is_finite()) || eig.min() <= 1e-12 * eig.max() {
            return Err(bad(format!(
                "an inertia about its centre of mass that is not positive definite (link {:?} \
                 and beyond; eigenvalues {:e}, {:e}, {:e})",
                j.link, eig[0], eig[1], eig[2]
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! Bad input: each malformed URDF is a clear error naming the element, and no input
    //! panics (proptests over mutated text and odd numbers).

    use super::super::{Chain, UrdfError};
    use nalgebra::DVector;

    const MIXED: &str = include_str!("../../tests/data/mixed_chain.urdf");

    fn load_err(text: &str, base: Option<&str>, tip: &str) -> UrdfError {
        match Chain::from_urdf_str(text, base, tip) {
            Ok(_) => panic!("loaded, expected an error:\n{text}"),
            Err(e) => e,
        }
    }

    const LIMIT: &str = r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#;
    const INERTIAL: &str = r#"<inertial><mass value="1"/>
        <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#;

    fn one_joint(kind: &str, extra: &str, inertial: &str) -> String {
        format!(
            r#"<robot name="r"><link name="b"/><link name="l">{inertial}</link>
               <joint name="j" type="{kind}"><parent link="b"/><child link="l"/>
               <axis xyz="0 0 1"/>{LIMIT}{extra}</joint></robot>"#
        )
    }

    #[test]
    fn malformed_urdf_gives_errors_that_name_the_element() {
        use UrdfError as E;
        let ok = one_joint("revolute", "", INERTIAL);
        assert!(Chain::from_urdf_str(&ok, None, "l").is_ok());
        type Case<'a> = (
            String,
            Option<&'a str>,
            &'a str,
            fn(&UrdfError) -> bool,
            &'a str,
        );
        let cases: Vec<Case> = vec![
            (
                "<robot".into(),
                None,
                "l",
                |e| matches!(e, E::Parse(_)),
                "does not parse",
            ),
            (
                "not xml at all".into(),
                None,
                "l",
                |e| matches!(e, E::Parse(_)),
                "parse",
            ),
            (
                ok.clone(),
                None,
                "nope",
                |e| matches!(e, E::TipNotFound(_)),
                "\"nope\"",
            ),
            (
                ok.clone(),
                Some("nope"),
                "l",
                |e| matches!(e, E::BaseNotFound(_)),
                "\"nope\"",
            ),
            (
                ok.clone(),
                Some("l"),
                "b",
                |e| matches!(e, E::NoChain { .. }),
                "\"l\"",
            ),
            (
                ok.clone(),
                Some("l"),
                "l",
                |e| matches!(e, E::NoMovingJoint { .. }),
                "moving",
            ),
            (
                one_joint("floating", "", INERTIAL),
                None,
                "l",
                |e| matches!(e, E::UnsupportedJoint { .. }),
                "floating",
            ),
            (
                one_joint("planar", "", INERTIAL),
                None,
                "l",
                |e| matches!(e, E::UnsupportedJoint { .. }),
                "planar",
            ),
            (
                one_joint("fixed", "", INERTIAL),
                None,
                "l",
                |e| matches!(e, E::NoMovingJoint { .. }),
                "no moving joint",
            ),
            (
                one_joint("revolute", "", ""),
                None,
                "l",
                |e| matches!(e, E::DegenerateInertia { .. }),
                "\"j\"",
            ),
            (
                one_joint(
                    "revolute",
                    "",
                    r#"<inertial><mass value="-1"/>
                <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#,
                ),
                None,
                "l",
                |e| matches!(e, E::NonPhysicalInertia { .. }),
                "\"l\"",
            ),
            (
                one_joint(
                    "revolute",
                    "",
                    r#"<inertial><mass value="1"/>
                <inertia ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#,
                ),
                None,
                "l",
                |e| matches!(e, E::NonPhysicalInertia { .. }),
                "positive semi-definite",
            ),
            (
                one_joint(
                    "revolute",
                    "",
                    r#"<inertial><mass value="1"/>
                <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>"#,
                ),
                None,
                "l",
                |e| matches!(e, E::DegenerateInertia { .. }),
                "positive definite",
            ),
            (
                one_joint(
                    "revolute",
                    "",
                    r#"<inertial><mass value="nan"/>
                <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#,
                ),
                None,
                "l",
                |e| matches!(e, E::NonFinite { .. }),
                "link \"l\" <inertial>",
            ),
            (
                one_joint(
                    "revolute",
                    "",
                    r#"<inertial><mass value="inf"/>
                <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#,
                ),
                None,
                "l",
                |e| matches!(e, E::NonFinite { .. }),
                "<inertial>",
            ),
            (
                one_joint("revolute", r#"<origin xyz="0 nan 0"/>"#, INERTIAL),
                None,
                "l",
                |e| matches!(e, E::NonFinite { .. }),
                "joint \"j\" <origin>",
            ),
            (
                one_joint("revolute", r#"<dynamics damping="-1"/>"#, INERTIAL),
                None,
                "l",
                |e| matches!(e, E::NegativeDamping { .. }),
                "\"j\"",
            ),
            (
                one_joint("revolute", r#"<dynamics damping="inf"/>"#, INERTIAL),
                None,
                "l",
                |e| matches!(e, E::NonFinite { .. }),
                "<dynamics>",
            ),
            (
                ok.replace(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#),
                None,
                "l",
                |e| matches!(e, E::ZeroAxis { .. }),
                "\"j\"",
            ),
            (
                ok.replace(r#"<child link="l"/>"#, r#"<child link="x"/>"#),
                None,
                "l",
                |e| matches!(e, E::UnknownLink { .. }),
                "\"x\"",
            ),
            (
                ok.replace("</robot>", r#"<link name="l"/></robot>"#),
                None,
                "l",
                |e| matches!(e, E::DuplicateLink(_)),
                "\"l\"",
            ),
            (
                ok.replace(
                    "</robot>",
                    r#"<joint name="j2" type="fixed"><parent link="l"/>
                <child link="l"/></joint></robot>"#,
                ),
                None,
                "l",
                |e| matches!(e, E::TwoParents { .. }),
                "two parents",
            ),
            (
                ok.replace(
                    "</robot>",
                    r#"<link name="c"/><joint name="j" type="fixed">
                <parent link="l"/><child link="c"/></joint></robot>"#,
                ),
                None,
                "l",
                |e| matches!(e, E::DuplicateJoint(_)),
                "\"j\"",
            ),
            // A cycle not reachable from a root: a ⇄ c.
            (
                ok.replace(
                    "</robot>",
                    r#"<link name="a"/><link name="c"/>
                <joint name="x" type="revolute"><parent link="a"/><child link="c"/>
                <axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>
                <joint name="y" type="fixed"><parent link="c"/><child link="a"/></joint></robot>"#,
                ),
                None,
                "c",
                |e| matches!(e, E::NoChain { .. }),
                "no chain",
            ),
        ];
        for (text, base, tip, is, needle) in cases {
            let e = load_err(&text, base, tip);
            assert!(is(&e), "unexpected {e:?} for\n{text}");
            let shown = e.to_string();
            assert!(shown.contains(needle), "{shown:?} lacks {needle:?}");
        }
        // Deep nesting is refused before the (recursive) XML parser sees it.
        for depth in [100usize, 100_000] {
            let text = format!(
                "<robot name=\"r\">{}{}</robot>",
                "<link name=\"a\">".repeat(depth),
                "</link>".repeat(depth)
            );
            let e = load_err(&text, None, "a");
            assert!(e.to_string().contains("nested deeper than 64"), "{e}");
        }
        // A missing file.
        let e = Chain::from_urdf_file("/nonexistent/x.urdf", None, "l").expect_err("no file");
        assert!(e.to_string().contains("/nonexistent/x.urdf"), "{e}");
    }

    mod no_panic {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

            /// Random cuts, insertions and substitutions in a valid URDF never panic.
            #[test]
            fn mutated_urdf_never_panics(
                edits in prop::collection::vec((0usize..6000, 0usize..40, "[ -~]{0,12}"), 1..6),
                tip in prop::sample::select(vec!["tool", "l2", "base", "payload", "sidearm", "zz"]),
            ) {
                let mut text: Vec<char> = MIXED.chars().collect();
                for (at, cut, insert) in edits {
                    let at = at % (text.len() + 1);
                    let end = (at + cut).min(text.len());
                    text.splice(at..end, insert.chars());
                }
                let text: String = text.into_iter().collect();
                let _ = Chain::from_urdf_str(&text, None, tip);
            }

            /// Numbers of any kind in every numeric attribute never panic.
            #[test]
            fn odd_numbers_never_panic(
                vals in prop::collection::vec(
                    prop::sample::select(vec!["0", "-1", "1e308", "-1e308", "nan", "inf", "-inf",
                        "1e-320", "3", "", "x", "1 2", "0.5"]),
                    12,
                ),
            ) {
                let text = format!(
                    r#"<robot name="r"><link name="b"/><link name="l"><inertial>
                    <origin xyz="{} 0 {}" rpy="0 {} 0"/><mass value="{}"/>
                    <inertia ixx="{}" ixy="{}" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial></link>
                    <joint name="j" type="prismatic"><parent link="b"/><child link="l"/>
                    <origin xyz="0 {} 0"/><axis xyz="{} 0 1"/>
                    <limit lower="{}" upper="1" effort="1" velocity="1"/>
                    <dynamics damping="{}"/></joint></robot>"#,
                    vals[0], vals[1], vals[2], vals[3], vals[4], vals[5], vals[6], vals[7],
                    vals[8], vals[9], vals[10], vals[11]
                );
                if let Ok(c) = Chain::from_urdf_str(&text, None, "l") {
                    let q = DVector::from_element(1, 0.1);
                    let _ = c.forward_dynamics(&q, &q, &q);
                }
            }
        }
    }
}

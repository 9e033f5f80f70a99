//! Hand models: links with convex collision shapes, a kinematic tree of revolute and
//! prismatic joints, degrees of freedom that drive the joints through couplings, and
//! forward kinematics in the palm frame.
//!
//! A hand is data (thesis 5.1: "geometrically correct and consistent models of
//! commercially available hands"), read from a description file ([`description`]) or
//! a URDF ([`urdf`]). Two hands are built in and loaded through the same path as a
//! user's file: the Barrett BH8-280 ([`Hand::barrett_bh8_280`]) and a parallel-jaw
//! gripper ([`Hand::parallel_jaw`]).
//!
//! Conventions. SI units (metres, radians). The palm frame has its origin at the
//! centre of the palm face, the face at z = 0 and +z the approach direction (as in
//! GraspIt!). The root link (index 0) is the palm; its frame is the palm frame.
//!
//! Joint model. The pose of a joint's child link in its parent link's frame is
//! `origin * motion(value) * post`, where `motion` rotates about (revolute) or
//! translates along (prismatic) the joint axis. URDF joints have `post` = identity;
//! a Denavit-Hartenberg row `Rz(theta) Tz(d) Tx(a) Rx(alpha)` has `Rz(offset)` in
//! `origin`, the motion about z, and `Tz(d) Tx(a) Rx(alpha)` as `post`, so link frames
//! are exactly those of the DH chain (GraspIt!'s convention: the link frame sits at
//! the distal end of its DH segment).
//!
//! Couplings. A joint driven by DoF `q` has the value `ratio * q + offset`, clamped to
//! the joint's limits; a DoF's range is the intersection of the ranges its joints
//! allow (as GraspIt!'s `DOF::updateMinMax`) and of any range the description states.

pub mod description;
pub mod urdf;

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};

use crate::mesh::ParseError;

/// The Barrett BH8-280 description file, embedded (mm and degrees, see its header).
pub const BARRETT_BH8_280_TOML: &str = include_str!("../../hands/barrett_bh8_280.toml");

/// The parallel-jaw gripper description file, embedded (mm and degrees).
pub const PARALLEL_JAW_TOML: &str = include_str!("../../hands/parallel_jaw.toml");

/// The names of the built-in hands, as accepted by [`Hand::builtin`].
pub const BUILTIN_HANDS: [&str; 2] = ["barrett", "parallel_jaw"];

/// A failure to load a hand or to evaluate its kinematics.
#[derive(Debug, thiserror::Error)]
pub enum HandError {
    /// The description or URDF text is not well-formed TOML / XML, or a key has the wrong type.
    #[error("hand description syntax: {0}")]
    Syntax(ParseError),
    /// The description is well-formed but not a valid hand; `key` names the offending item.
    #[error("hand description: {key}: {message}")]
    Invalid {
        /// Where in the description (e.g. `joint 'f1_j0'.parent` or `<joint name="j1">`).
        key: String,
        /// What is wrong.
        message: String,
    },
    /// No built-in hand has this name.
    #[error("unknown built-in hand '{name}' (expected one of: {})", BUILTIN_HANDS.join(", "))]
    UnknownBuiltin {
        /// The name asked for.
        name: String,
    },
    /// A DoF or joint vector of the wrong length.
    #[error("expected {expected} {what} values, got {got}")]
    WrongCount {
        /// "DoF" or "joint".
        what: &'static str,
        /// How many the hand has.
        expected: usize,
        /// How many were given.
        got: usize,
    },
    /// A DoF or joint value that is NaN or infinite.
    #[error("{what} '{name}' has the non-finite value {value}")]
    NonFinite {
        /// "DoF" or "joint".
        what: &'static str,
        /// Its name.
        name: String,
        /// The value given.
        value: f64,
    },
}

impl HandError {
    /// An [`HandError::Invalid`] for `key`.
    pub(crate) fn invalid(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            key: key.into(),
            message: message.into(),
        }
    }
}

/// A convex collision geometry, in the frame of its [`Shape`].
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A box centred at the shape frame's origin.
    Box {
        /// Half the side lengths along x, y, z.
        half_extents: Vector3<f64>,
    },
    /// A sphere centred at the shape frame's origin.
    Sphere {
        /// Its radius.
        radius: f64,
    },
    /// A cylinder along the shape frame's z axis, centred at its origin (URDF convention).
    Cylinder {
        /// Its radius.
        radius: f64,
        /// Half its length along z.
        half_length: f64,
    },
    /// The points within `radius` of the segment from `a` to `b`.
    Capsule {
        /// One end of the segment.
        a: Point3<f64>,
        /// The other end.
        b: Point3<f64>,
        /// Its radius.
        radius: f64,
    },
    /// The convex hull of these points (at least four, not coplanar).
    ConvexHull {
        /// The points; interior ones are allowed.
        points: Vec<Point3<f64>>,
    },
}

/// One convex collision shape of a link: a geometry placed in the link frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// The shape frame in the link frame.
    pub pose: Isometry3<f64>,
    /// The geometry, in the shape frame.
    pub geometry: Geometry,
}

impl Shape {
    /// The axis-aligned bounding box `(min, max)` of this shape when its link is at `link_pose`.
    pub fn aabb(&self, link_pose: &Isometry3<f64>) -> (Point3<f64>, Point3<f64>) {
        let to_frame = link_pose * self.pose;
        let from_points = |pts: &mut dyn Iterator<Item = Point3<f64>>, pad: Vector3<f64>| {
            let mut lo = Point3::from(Vector3::repeat(f64::INFINITY));
            let mut hi = Point3::from(Vector3::repeat(f64::NEG_INFINITY));
            for p in pts {
                let q = to_frame * p;
                lo = lo.inf(&q);
                hi = hi.sup(&q);
            }
            (lo - pad, hi + pad)
        };
        match &self.geometry {
            Geometry::Box { half_extents: h } => {
                let mut corners = (0..8).map(|i| {
                    let s = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
                    Point3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z)
                });
                from_points(&mut corners, Vector3::zeros())
            }
            Geometry::Sphere { radius } => from_points(
                &mut std::iter::once(Point3::origin()),
                Vector3::repeat(*radius),
            ),
            Geometry::Capsule { a, b, radius } => {
                from_points(&mut [*a, *b].into_iter(), Vector3::repeat(*radius))
            }
            Geometry::Cylinder {
                radius,
                half_length,
            } => {
                // A disc of radius r with unit normal u spans r * sqrt(1 - u_i^2) along axis i.
                let u = to_frame.rotation * Vector3::z();
                let centre = Point3::from(to_frame.translation.vector);
                let ext = Vector3::from_fn(|i, _| {
                    half_length * u[i].abs() + radius * (1.0 - u[i] * u[i]).max(0.0).sqrt()
                });
                (centre - ext, centre + ext)
            }
            Geometry::ConvexHull { points } => {
                from_points(&mut points.iter().copied(), Vector3::zeros())
            }
        }
    }
}

/// A rigid body of the hand.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// Its unique name.
    pub name: String,
    /// Its convex collision shapes, in the link frame (possibly none).
    pub shapes: Vec<Shape>,
    /// The contact material name (e.g. "metal"), looked up in a friction table by the grasp code.
    pub material: String,
    /// The joint whose child this link is; `None` for the palm (link 0).
    pub parent_joint: Option<usize>,
}

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis by the joint value (radians).
    Revolute,
    /// Translation along the axis by the joint value (metres).
    Prismatic,
    /// No motion; the value is always 0.
    Fixed,
}

/// How a DoF drives a joint: joint value = `ratio * q + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coupling {
    /// The index of the driving DoF.
    pub dof: usize,
    /// The non-zero ratio.
    pub ratio: f64,
    /// The offset, in the joint's unit.
    pub offset: f64,
}

/// A joint of the kinematic tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Its unique name.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// The parent link's index.
    pub parent: usize,
    /// The child link's index.
    pub child: usize,
    /// The joint frame in the parent link frame at value 0.
    pub origin: Isometry3<f64>,
    /// The unit axis of motion in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// The child link frame in the moved joint frame (identity except for DH rows).
    pub post: Isometry3<f64>,
    /// The lowest joint value.
    pub lower: f64,
    /// The highest joint value.
    pub upper: f64,
    /// The DoF that drives it; `None` for a fixed joint.
    pub coupling: Option<Coupling>,
}

impl Joint {
    /// The child link frame in the parent link frame at joint value `value` (not clamped).
    pub fn transform(&self, value: f64) -> Isometry3<f64> {
        let motion = match self.kind {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, value),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * value),
                UnitQuaternion::identity(),
            ),
            JointKind::Fixed => Isometry3::identity(),
        };
        self.origin * motion * self.post
    }

    /// `value` clamped to the joint limits.
    pub fn clamp(&self, value: f64) -> f64 {
        value.clamp(self.lower, self.upper)
    }
}

/// A joint's transform `origin * motion(value) * post` precomposed when the hand is
/// built, so that each evaluation is a few products instead of two isometry products and
/// a quaternion from an axis and angle: for a turn by `v` about the unit axis `a` the
/// rotation is `cos(v/2) A + sin(v/2) B` with `A = q_o q_p`, `B = q_o (0, a) q_p`, and the
/// translation is `u + cos(v) c + sin(v) d` by Rodrigues' formula applied to the post
/// translation; a slide by `v` moves the translation along `R_o a`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Turn {
        a: Quaternion<f64>,
        b: Quaternion<f64>,
        u: Vector3<f64>,
        c: Vector3<f64>,
        d: Vector3<f64>,
    },
    Slide {
        rotation: UnitQuaternion<f64>,
        u: Vector3<f64>,
        c: Vector3<f64>,
    },
    Fixed(Isometry3<f64>),
}

impl Motion {
    /// The precomposed form of `joint`'s transform.
    fn of(joint: &Joint) -> Self {
        let (qo, to) = (joint.origin.rotation, joint.origin.translation.vector);
        let (qp, tp) = (joint.post.rotation, joint.post.translation.vector);
        let axis = joint.axis.into_inner();
        match joint.kind {
            JointKind::Revolute => {
                let along = axis * axis.dot(&tp);
                Self::Turn {
                    a: (qo * qp).into_inner(),
                    b: qo.into_inner() * Quaternion::from_imag(axis) * qp.into_inner(),
                    u: to + qo * along,
                    c: qo * (tp - along),
                    d: qo * axis.cross(&tp),
                }
            }
            JointKind::Prismatic => Self::Slide {
                rotation: qo * qp,
                u: to + qo * tp,
                c: qo * axis,
            },
            JointKind::Fixed => Self::Fixed(joint.origin * joint.post),
        }
    }

    /// The transform at joint value `value` (not clamped).
    fn at(&self, value: f64) -> Isometry3<f64> {
        match *self {
            Self::Turn { a, b, u, c, d } => {
                let (sh, ch) = (0.5 * value).sin_cos();
                let (cos, sin) = (ch * ch - sh * sh, 2.0 * sh * ch);
                Isometry3::from_parts(
                    Translation3::from(u + c * cos + d * sin),
                    UnitQuaternion::new_unchecked(a * ch + b * sh),
                )
            }
            Self::Slide { rotation, u, c } => {
                Isometry3::from_parts(Translation3::from(u + c * value), rotation)
            }
            Self::Fixed(iso) => iso,
        }
    }
}

/// Which way a DoF closes the hand, for the grasp policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Closing {
    /// A posture DoF that the close phase holds (e.g. the Barrett spread).
    None,
    /// Closing increases the DoF (Barrett flexion).
    Increase,
    /// Closing decreases the DoF (a parallel jaw's opening width).
    Decrease,
}

/// A degree of freedom: one actuator value that drives one or more joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Dof {
    /// Its unique name.
    pub name: String,
    /// The lowest value (the intersection of its joints' ranges and any stated range).
    pub lower: f64,
    /// The highest value.
    pub upper: f64,
    /// Which way it closes.
    pub closing: Closing,
    /// Barrett-style breakaway: a contact on a link stops only the joints from that link
    /// back to the root, the DoF's other joints keep moving (sheet 1.5).
    pub breakaway: bool,
    /// The indices of the joints it drives.
    pub joints: Vec<usize>,
}

impl Dof {
    /// `value` clamped to the DoF range.
    pub fn clamp(&self, value: f64) -> f64 {
        value.clamp(self.lower, self.upper)
    }

    /// The value of a fully open hand: the end of the range opposite to closing, or
    /// 0 clamped into the range for a posture DoF.
    pub fn open_value(&self) -> f64 {
        match self.closing {
            Closing::Increase => self.lower,
            Closing::Decrease => self.upper,
            Closing::None => self.clamp(0.0),
        }
    }
}

/// The approach axis of the palm: the hand advances along `direction` (palm frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    /// A point of the axis, on the palm face.
    pub origin: Point3<f64>,
    /// The unit approach direction.
    pub direction: Unit<Vector3<f64>>,
}

impl Default for Approach {
    fn default() -> Self {
        Self {
            origin: Point3::origin(),
            direction: Vector3::z_axis(),
        }
    }
}

/// The pose of one link in the palm frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPose {
    /// The link's index.
    pub link: usize,
    /// Link frame to palm frame.
    pub pose: Isometry3<f64>,
}

/// A validated hand model.
#[derive(Debug, Clone, PartialEq)]
pub struct Hand {
    name: String,
    links: Vec<Link>,
    /// In topological order: a joint's parent link is the palm or the child of an earlier joint.
    joints: Vec<Joint>,
    dofs: Vec<Dof>,
    approach: Approach,
    /// Sorted pairs (low, high) of link indices whose collisions are ignored.
    excluded: Vec<(usize, usize)>,
    /// Per joint, its transform precomposed (derived from `joints`, which nothing can
    /// change once the hand is built).
    motions: Vec<Motion>,
}

impl Hand {
    /// Loads a built-in hand by name: `barrett` (BH8-280) or `parallel_jaw`.
    pub fn builtin(name: &str) -> Result<Self, HandError> {
        match name {
            "barrett" | "barrett_bh8_280" => Self::barrett_bh8_280(),
            "parallel_jaw" | "parallel-jaw" => Self::parallel_jaw(),
            _ => Err(HandError::UnknownBuiltin {
                name: name.to_string(),
            }),
        }
    }

    /// The Barrett BH8-280, from the embedded description (reference sheet, sections 1-2).
    pub fn barrett_bh8_280() -> Result<Self, HandError> {
        Self::from_toml_str(BARRETT_BH8_280_TOML)
    }

    /// The built-in parallel-jaw gripper (two coupled prismatic fingers, 0..80 mm opening).
    pub fn parallel_jaw() -> Result<Self, HandError> {
        Self::from_toml_str(PARALLEL_JAW_TOML)
    }

    /// Parses and validates a TOML hand description (format in [`description`]).
    pub fn from_toml_str(text: &str) -> Result<Self, HandError> {
        description::parse(text)
    }

    /// Parses a URDF, with an optional TOML sidecar for what URDF lacks (see [`urdf`]).
    pub fn from_urdf_str(urdf: &str, sidecar: Option<&str>) -> Result<Self, HandError> {
        urdf::parse(urdf, sidecar)
    }

    /// The same hand with every link made of `material` (a friction-table name).
    pub fn with_material(mut self, material: &str) -> Self {
        for link in &mut self.links {
            link.material = material.to_string();
        }
        self
    }

    /// The hand's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// All links; index 0 is the palm.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// All joints, parents before children.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Joint `j`'s transform at `value` (not clamped), as [`Joint::transform`] up to
    /// round-off, from its precomposed form: what the forward kinematics use.
    pub fn joint_transform(&self, j: usize, value: f64) -> Isometry3<f64> {
        match (self.motions.get(j), self.joints.get(j)) {
            (Some(m), _) => m.at(value),
            (None, Some(joint)) => joint.transform(value),
            (None, None) => Isometry3::identity(),
        }
    }

    /// All DoFs, in description order.
    pub fn dofs(&self) -> &[Dof] {
        &self.dofs
    }

    /// The palm's approach axis.
    pub fn approach(&self) -> &Approach {
        &self.approach
    }

    /// The index of the link with this name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// The index of the joint with this name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The index of the DoF with this name.
    pub fn dof_index(&self, name: &str) -> Option<usize> {
        self.dofs.iter().position(|d| d.name == name)
    }

    /// The DoF vector of the fully open hand (each DoF at [`Dof::open_value`]).
    pub fn open_dofs(&self) -> Vec<f64> {
        self.dofs.iter().map(Dof::open_value).collect()
    }

    /// The DoF values clamped to their ranges; errors on a wrong length or a non-finite value.
    pub fn clamp_dofs(&self, dofs: &[f64]) -> Result<Vec<f64>, HandError> {
        check_values("DoF", dofs, self.dofs.iter().map(|d| d.name.as_str()))?;
        Ok(self
            .dofs
            .iter()
            .zip(dofs)
            .map(|(d, &q)| d.clamp(q))
            .collect())
    }

    /// The joint values that the DoF values give: DoFs clamped to their ranges, then
    /// `ratio * q + offset` clamped to each joint's limits; fixed joints are 0.
    pub fn joint_values(&self, dofs: &[f64]) -> Result<Vec<f64>, HandError> {
        let dofs = self.clamp_dofs(dofs)?;
        Ok(self
            .joints
            .iter()
            .map(|j| match j.coupling {
                Some(c) => dofs
                    .get(c.dof)
                    .map_or(0.0, |&q| j.clamp(c.ratio * q + c.offset)),
                None => 0.0,
            })
            .collect())
    }

    /// Every link's pose in the palm frame for these DoF values (clamped as in [`Hand::joint_values`]).
    pub fn forward(&self, dofs: &[f64]) -> Result<Vec<LinkPose>, HandError> {
        let joints = self.joint_values(dofs)?;
        self.forward_joints(&joints)
    }

    /// Every link's pose in the palm frame for these joint values (clamped to the joint
    /// limits), as the grasp policy needs when breakaway decouples a DoF's joints.
    pub fn forward_joints(&self, joint_values: &[f64]) -> Result<Vec<LinkPose>, HandError> {
        check_values(
            "joint",
            joint_values,
            self.joints.iter().map(|j| j.name.as_str()),
        )?;
        let mut poses = vec![Isometry3::identity(); self.links.len()];
        for (j, (joint, &value)) in self.joints.iter().zip(joint_values).enumerate() {
            // Topological order guarantees the parent's pose is final here.
            let parent = poses
                .get(joint.parent)
                .copied()
                .unwrap_or_else(Isometry3::identity);
            let value = match joint.kind {
                JointKind::Fixed => 0.0,
                _ => joint.clamp(value),
            };
            if let Some(child) = poses.get_mut(joint.child) {
                *child = parent * self.joint_transform(j, value);
            }
        }
        Ok(poses
            .into_iter()
            .enumerate()
            .map(|(link, pose)| LinkPose { link, pose })
            .collect())
    }

    /// The joints from the palm down to `link`, root first (empty for the palm or an unknown index).
    pub fn joint_path(&self, link: usize) -> Vec<usize> {
        let mut path = Vec::new();
        let mut current = self.links.get(link).and_then(|l| l.parent_joint);
        while let Some(j) = current {
            path.push(j);
            current = self
                .joints
                .get(j)
                .and_then(|joint| self.links.get(joint.parent))
                .and_then(|l| l.parent_joint);
        }
        path.reverse();
        path
    }

    /// Whether collisions between links `a` and `b` are checked (false for a == b and excluded pairs).
    pub fn collision_enabled(&self, a: usize, b: usize) -> bool {
        if a == b || a >= self.links.len() || b >= self.links.len() {
            return false;
        }
        self.excluded.binary_search(&(a.min(b), a.max(b))).is_err()
    }

    /// The link pairs `(a, b)`, a < b, whose collisions are checked.
    pub fn self_collision_pairs(&self) -> Vec<(usize, usize)> {
        let n = self.links.len();
        (0..n)
            .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
            .filter(|&(a, b)| self.collision_enabled(a, b))
            .collect()
    }

    /// The excluded link pairs `(a, b)`, a < b, sorted.
    pub fn excluded_pairs(&self) -> &[(usize, usize)] {
        &self.excluded
    }
}

/// Checks the length and finiteness of a value vector.
fn check_values<'a>(
    what: &'static str,
    values: &[f64],
    names: impl ExactSizeIterator<Item = &'a str>,
) -> Result<(), HandError> {
    if values.len() != names.len() {
        return Err(HandError::WrongCount {
            what,
            expected: names.len(),
            got: values.len(),
        });
    }
    for (name, &value) in names.zip(values) {
        if !value.is_finite() {
            return Err(HandError::NonFinite {
                what,
                name: name.to_string(),
                value,
            });
        }
    }
    Ok(())
}

/// A link before validation, named, with `key` locating it in its source for messages.
#[derive(Debug, Clone)]
pub(crate) struct LinkSpec {
    pub key: String,
    pub name: String,
    pub shapes: Vec<Shape>,
    pub material: String,
}

/// A joint before validation; links and DoF are referred to by name.
#[derive(Debug, Clone)]
pub(crate) struct JointSpec {
    pub key: String,
    pub name: String,
    pub kind: JointKind,
    pub parent: String,
    pub child: String,
    pub origin: Isometry3<f64>,
    pub axis: Vector3<f64>,
    pub post: Isometry3<f64>,
    pub lower: f64,
    pub upper: f64,
    /// (DoF name, ratio, offset).
    pub drive: Option<(String, f64, f64)>,
}

/// A DoF before validation.
#[derive(Debug, Clone)]
pub(crate) struct DofSpec {
    pub key: String,
    pub name: String,
    pub lower: f64,
    pub upper: f64,
    pub closing: Closing,
    pub breakaway: bool,
}

/// A whole hand before validation.
#[derive(Debug, Clone)]
pub(crate) struct HandSpec {
    pub name: String,
    pub links: Vec<LinkSpec>,
    pub joints: Vec<JointSpec>,
    pub dofs: Vec<DofSpec>,
    pub approach: Approach,
    /// (key, link a, link b).
    pub exclude: Vec<(String, String, String)>,
}

/// Validates a shape's numbers (positive finite sizes, a non-degenerate hull).
fn check_shape(key: &str, shape: &Shape) -> Result<(), HandError> {
    let bad = |m: String| Err(HandError::invalid(key, m));
    let positive = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(HandError::invalid(
                key,
                format!("{what} must be positive and finite, got {v}"),
            ))
        }
    };
    let finite_point = |p: &Point3<f64>| p.iter().all(|c| c.is_finite());
    if !is_finite_iso(&shape.pose) {
        return bad("pose is not finite".into());
    }
    match &shape.geometry {
        Geometry::Box { half_extents } => {
            for (axis, v) in ["x", "y", "z"].iter().zip(half_extents.iter()) {
                positive(&format!("box size along {axis}"), 2.0 * v)?;
            }
        }
        Geometry::Sphere { radius } => positive("sphere radius", *radius)?,
        Geometry::Cylinder {
            radius,
            half_length,
        } => {
            positive("cylinder radius", *radius)?;
            positive("cylinder length", 2.0 * half_length)?;
        }
        Geometry::Capsule { a, b, radius } => {
            positive("capsule radius", *radius)?;
            if !(finite_point(a) && finite_point(b)) {
                return bad("capsule end points must be finite".into());
            }
        }
        Geometry::ConvexHull { points } => {
            if points.len() < 4 {
                return bad(format!(
                    "a convex hull needs at least 4 points, got {}",
                    points.len()
                ));
            }
            if !points.iter().all(finite_point) {
                return bad("convex hull points must be finite".into());
            }
            if !spans_volume(points) {
                return bad("convex hull points are coplanar (no volume)".into());
            }
        }
    }
    Ok(())
}

/// Whether an isometry has only finite numbers.
fn is_finite_iso(iso: &Isometry3<f64>) -> bool {
    iso.translation.vector.iter().all(|c| c.is_finite())
        && iso.rotation.coords.iter().all(|c| c.is_finite())
}

/// Whether the points span a volume: some four of them form a tetrahedron whose volume
/// is not negligible against the points' extent.
fn spans_volume(points: &[Point3<f64>]) -> bool {
    let Some(&p0) = points.first() else {
        return false;
    };
    // Greedy: the farthest point from p0, then from the line, then from the plane.
    let far = |score: &dyn Fn(&Point3<f64>) -> f64| {
        points
            .iter()
            .map(|p| (score(p), *p))
            .fold(
                (0.0, p0),
                |best, cur| if cur.0 > best.0 { cur } else { best },
            )
    };
    let (d1, p1) = far(&|p| (p - p0).norm());
    if d1 <= 0.0 {
        return false;
    }
    let u = (p1 - p0) / d1;
    let (d2, p2) = far(&|p| (p - p0).cross(&u).norm());
    if d2 <= 1e-9 * d1 {
        return false;
    }
    let n = (p1 - p0).cross(&(p2 - p0)).normalize();
    let (d3, _) = far(&|p| (p - p0).dot(&n).abs());
    d3 > 1e-9 * d1
}

/// Validates a [`HandSpec`] into a [`Hand`]: unique names, one tree rooted at the
/// first link, DoF ranges from the couplings, shapes, exclusions.
pub(crate) fn assemble(spec: HandSpec) -> Result<Hand, HandError> {
    let HandSpec {
        name,
        links: link_specs,
        joints: joint_specs,
        dofs: dof_specs,
        approach,
        exclude,
    } = spec;
    if link_specs.is_empty() {
        return Err(HandError::invalid(
            "link",
            "a hand needs at least one link (the palm)",
        ));
    }
    unique_names(link_specs.iter().map(|l| (&l.key, &l.name)), "link")?;
    unique_names(joint_specs.iter().map(|j| (&j.key, &j.name)), "joint")?;
    unique_names(dof_specs.iter().map(|d| (&d.key, &d.name)), "DoF")?;

    let link_of = |key: &str, field: &str, name: &str| {
        link_specs
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| {
                HandError::invalid(format!("{key}.{field}"), format!("no link named '{name}'"))
            })
    };

    for l in &link_specs {
        for (i, s) in l.shapes.iter().enumerate() {
            check_shape(&format!("{}.shape[{}]", l.key, i), s)?;
        }
    }

    // Resolve names and check each joint on its own.
    let mut resolved: Vec<(Joint, &JointSpec)> = Vec::with_capacity(joint_specs.len());
    for js in &joint_specs {
        let parent = link_of(&js.key, "parent", &js.parent)?;
        let child = link_of(&js.key, "child", &js.child)?;
        if parent == child {
            return Err(HandError::invalid(
                &js.key,
                "a joint's parent and child must differ",
            ));
        }
        if !(is_finite_iso(&js.origin) && is_finite_iso(&js.post)) {
            return Err(HandError::invalid(
                format!("{}.origin", js.key),
                "not finite",
            ));
        }
        let axis = Unit::try_new(js.axis, 1e-12)
            .filter(|_| js.axis.iter().all(|c| c.is_finite()))
            .ok_or_else(|| {
                HandError::invalid(
                    format!("{}.axis", js.key),
                    "must be a finite non-zero vector",
                )
            })?;
        let (lower, upper, coupling) = match js.kind {
            JointKind::Fixed => {
                if js.drive.is_some() {
                    return Err(HandError::invalid(
                        &js.key,
                        "a fixed joint cannot be driven by a DoF",
                    ));
                }
                (0.0, 0.0, None)
            }
            JointKind::Revolute | JointKind::Prismatic => {
                if js.lower.is_nan() || js.upper.is_nan() || js.lower > js.upper {
                    return Err(HandError::invalid(
                        format!("{}.lower", js.key),
                        format!("limits [{}, {}] are not an interval", js.lower, js.upper),
                    ));
                }
                let Some((dof_name, ratio, offset)) = &js.drive else {
                    return Err(HandError::invalid(
                        format!("{}.dof", js.key),
                        "a moving joint must name the DoF that drives it",
                    ));
                };
                let dof = dof_specs
                    .iter()
                    .position(|d| &d.name == dof_name)
                    .ok_or_else(|| {
                        HandError::invalid(
                            format!("{}.dof", js.key),
                            format!("no DoF named '{dof_name}'"),
                        )
                    })?;
                if !(ratio.is_finite() && *ratio != 0.0) {
                    return Err(HandError::invalid(
                        format!("{}.ratio", js.key),
                        format!("must be finite and non-zero, got {ratio}"),
                    ));
                }
                if !offset.is_finite() {
                    return Err(HandError::invalid(
                        format!("{}.offset", js.key),
                        "must be finite",
                    ));
                }
                (
                    js.lower,
                    js.upper,
                    Some(Coupling {
                        dof,
                        ratio: *ratio,
                        offset: *offset,
                    }),
                )
            }
        };
        let joint = Joint {
            name: js.name.clone(),
            kind: js.kind,
            parent,
            child,
            origin: js.origin,
            axis,
            post: js.post,
            lower,
            upper,
            coupling,
        };
        resolved.push((joint, js));
    }

    // Tree: every link but the root is the child of exactly one joint, and all are reachable.
    let mut parent_joint_spec: Vec<Option<usize>> = vec![None; link_specs.len()];
    for (i, (j, js)) in resolved.iter().enumerate() {
        match parent_joint_spec.get_mut(j.child) {
            Some(slot @ None) => *slot = Some(i),
            Some(Some(_)) => {
                return Err(HandError::invalid(
                    format!("{}.child", js.key),
                    format!("link '{}' is already the child of another joint", js.child),
                ));
            }
            None => {}
        }
    }
    if let Some(Some(i)) = parent_joint_spec.first() {
        let key = resolved.get(*i).map_or("joint", |(_, js)| js.key.as_str());
        return Err(HandError::invalid(
            format!("{key}.child"),
            "the first link is the palm (the root) and cannot be a joint's child",
        ));
    }
    // Breadth-first from the root gives the topological joint order.
    let mut order: Vec<usize> = Vec::with_capacity(resolved.len());
    let mut reached = vec![false; link_specs.len()];
    if let Some(r) = reached.first_mut() {
        *r = true;
    }
    let mut frontier = vec![0usize];
    while !frontier.is_empty() {
        let mut next = Vec::new();
        for (i, (j, _)) in resolved.iter().enumerate() {
            if frontier.contains(&j.parent) && !reached.get(j.child).copied().unwrap_or(true) {
                if let Some(r) = reached.get_mut(j.child) {
                    *r = true;
                }
                order.push(i);
                next.push(j.child);
            }
        }
        frontier = next;
    }
    if let Some(l) = reached.iter().position(|r| !r) {
        let key = link_specs.get(l).map_or("link", |s| s.key.as_str());
        return Err(HandError::invalid(
            key,
            "link is not connected to the palm (the first link) by joints",
        ));
    }

    // Reorder joints, remapping indices.
    let mut new_index = vec![0usize; resolved.len()];
    for (new, &old) in order.iter().enumerate() {
        if let Some(slot) = new_index.get_mut(old) {
            *slot = new;
        }
    }
    let mut joints: Vec<Joint> = Vec::with_capacity(order.len());
    for &old in &order {
        if let Some((j, _)) = resolved.get(old) {
            joints.push(j.clone());
        }
    }

    let mut links: Vec<Link> = link_specs
        .iter()
        .map(|l| Link {
            name: l.name.clone(),
            shapes: l.shapes.clone(),
            material: l.material.clone(),
            parent_joint: None,
        })
        .collect();
    for (i, j) in joints.iter().enumerate() {
        if let Some(l) = links.get_mut(j.child) {
            l.parent_joint = Some(i);
        }
    }

    // DoF ranges: the stated range intersected with every driven joint's allowed range.
    let mut dofs = Vec::with_capacity(dof_specs.len());
    for (d, ds) in dof_specs.iter().enumerate() {
        if ds.lower.is_nan() || ds.upper.is_nan() || ds.lower > ds.upper {
            return Err(HandError::invalid(
                format!("{}.lower", ds.key),
                format!("range [{}, {}] is not an interval", ds.lower, ds.upper),
            ));
        }
        let (mut lower, mut upper) = (ds.lower, ds.upper);
        let mut driven = Vec::new();
        let mut kind = None;
        for (i, j) in joints.iter().enumerate() {
            let Some(c) = j.coupling.filter(|c| c.dof == d) else {
                continue;
            };
            if kind.is_some_and(|k| k != j.kind) {
                return Err(HandError::invalid(
                    &ds.key,
                    "a DoF must drive joints of one kind (all revolute or all prismatic)",
                ));
            }
            kind = Some(j.kind);
            let a = (j.lower - c.offset) / c.ratio;
            let b = (j.upper - c.offset) / c.ratio;
            lower = lower.max(a.min(b));
            upper = upper.min(a.max(b));
            driven.push(i);
        }
        if driven.is_empty() {
            return Err(HandError::invalid(&ds.key, "drives no joint"));
        }
        if lower > upper || !lower.is_finite() || !upper.is_finite() {
            return Err(HandError::invalid(
                &ds.key,
                format!("the joints it drives leave no finite range (got [{lower}, {upper}])"),
            ));
        }
        dofs.push(Dof {
            name: ds.name.clone(),
            lower,
            upper,
            closing: ds.closing,
            breakaway: ds.breakaway,
            joints: driven,
        });
    }

    let direction = Unit::try_new(approach.direction.into_inner(), 1e-12)
        .filter(|_| approach.origin.iter().all(|c| c.is_finite()))
        .ok_or_else(|| HandError::invalid("approach", "direction must be non-zero and finite"))?;
    let approach = Approach {
        origin: approach.origin,
        direction,
    };

    let mut excluded = Vec::with_capacity(exclude.len());
    for (key, a, b) in &exclude {
        let ia = link_specs.iter().position(|l| &l.name == a);
        let ib = link_specs.iter().position(|l| &l.name == b);
        match (ia, ib) {
            (Some(ia), Some(ib)) if ia != ib => excluded.push((ia.min(ib), ia.max(ib))),
            (Some(_), Some(_)) => {
                return Err(HandError::invalid(
                    key,
                    format!("pair ('{a}', '{b}') names one link twice"),
                ));
            }
            (None, _) => return Err(HandError::invalid(key, format!("no link named '{a}'"))),
            (_, None) => return Err(HandError::invalid(key, format!("no link named '{b}'"))),
        }
    }
    excluded.sort_unstable();
    excluded.dedup();

    let motions = joints.iter().map(Motion::of).collect();
    Ok(Hand {
        name,
        links,
        joints,
        dofs,
        approach,
        excluded,
        motions,
    })
}

/// Errors on the first repeated name.
fn unique_names<'a>(
    items: impl Iterator<Item = (&'a String, &'a String)>,
    what: &str,
) -> Result<(), HandError> {
    let mut seen: Vec<&String> = Vec::new();
    for (key, name) in items {
        if name.is_empty() {
            return Err(HandError::invalid(key, format!("{what} name is empty")));
        }
        if seen.contains(&name) {
            return Err(HandError::invalid(
                key,
                format!("{what} name '{name}' is used twice"),
            ));
        }
        seen.push(name);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    const MM: f64 = 1e-3;
    const DEG: f64 = PI / 180.0;

    fn barrett() -> Hand {
        Hand::barrett_bh8_280().unwrap()
    }

    /// A slide, a turn and a weld, each with a tilted origin and the first two with
    /// oblique axes: every kind of precomposed joint transform away from the axes.
    const TILTED_HAND: &str = r#"
name = "tilted"
units = { length = "mm", angle = "deg" }
[[dof]]
name = "slide"
closing = "increase"
[[dof]]
name = "close"
closing = "increase"
[[link]]
name = "palm"
material = "metal"
[[link.shape]]
type = "box"
min = [-20, -20, -10]
max = [20, 20, 0]
[[link]]
name = "carriage"
material = "metal"
[[link.shape]]
type = "box"
min = [-5, -5, 0]
max = [5, 5, 10]
[[link]]
name = "finger"
material = "metal"
[[link.shape]]
type = "box"
min = [0, -5, 0]
max = [40, 5, 10]
[[link]]
name = "tip"
material = "metal"
[[link.shape]]
type = "box"
min = [0, -5, 0]
max = [20, 5, 10]
[[joint]]
name = "rail"
type = "prismatic"
parent = "palm"
child = "carriage"
origin = { xyz = [3, -7, 11], rpy = [10, 20, 30] }
axis = [1, 1, 0.5]
lower = -10
upper = 30
dof = "slide"
[[joint]]
name = "hinge"
type = "revolute"
parent = "carriage"
child = "finger"
origin = { xyz = [5, 2, 3], rpy = [0, -40, 15] }
axis = [0.3, 1, 0.2]
lower = -45
upper = 120
dof = "close"
[[joint]]
name = "weld"
type = "fixed"
parent = "finger"
child = "tip"
origin = { xyz = [40, 0, 0], rpy = [0, 30, 0] }
"#;

    fn pose_of(hand: &Hand, poses: &[LinkPose], link: &str) -> Isometry3<f64> {
        poses[hand.link_index(link).unwrap()].pose
    }

    /// Fingertip point of the BH8-280 distal link: link3 frame (59, 0, 0) mm (sheet 1.4).
    fn tips(hand: &Hand, dofs: &[f64]) -> [Point3<f64>; 3] {
        let poses = hand.forward(dofs).unwrap();
        let tip = Point3::new(59.0 * MM, 0.0, 0.0);
        ["f1_distal", "f2_distal", "f3_distal"].map(|l| pose_of(hand, &poses, l) * tip)
    }

    #[test]
    fn barrett_fingertips_match_the_fact_sheet_table() {
        // Sheet 1.4: DoF vector (rad) and the F1, F2, F3 tips in the palm frame (mm).
        let full = 2.4435;
        let table: [([f64; 4], [[f64; 3]; 3]); 5] = [
            (
                [0.0, 0.0, 0.0, 0.0],
                [
                    [24.4, 163.5, 36.5],
                    [-25.6, 163.5, 36.5],
                    [0.6, -163.5, 36.8],
                ],
            ),
            (
                [0.0, 1.5, 1.5, 1.5],
                [[24.4, 0.6, 89.5], [-25.6, 0.6, 89.5], [0.6, -0.6, 89.8]],
            ),
            (
                [1.13, 0.79, 0.79, 0.79],
                [
                    [102.7, 37.3, 103.9],
                    [-103.2, 36.2, 103.9],
                    [0.6, -86.2, 104.2],
                ],
            ),
            (
                [PI / 2.0, 0.0, 0.0, 0.0],
                [
                    [188.5, 0.6, 36.5],
                    [-188.5, -0.6, 36.5],
                    [0.6, -163.5, 36.8],
                ],
            ),
            (
                [0.0, full, full, full],
                [[24.4, -42.2, -2.9], [-25.6, -42.2, -2.9], [0.6, 42.2, -2.7]],
            ),
        ];
        let hand = barrett();
        let mut worst = 0.0f64;
        for (dofs, expected) in table {
            for (got, want) in tips(&hand, &dofs).iter().zip(expected) {
                let err = (got - Point3::from(Vector3::from(want) * MM)).norm();
                worst = worst.max(err);
                assert!(
                    err < 0.5 * MM,
                    "dofs {dofs:?}: tip {:?} mm, sheet {want:?} mm, error {:.3} mm",
                    got.coords / MM,
                    err / MM
                );
            }
        }
        // The table is rounded to 0.1 mm, so an exact model is within ~0.09 mm of it.
        assert!(worst < 0.1 * MM, "worst tip error {:.3} mm", worst / MM);
    }

    #[test]
    fn barrett_joint_axes_at_rest_match_the_fact_sheet() {
        // Sheet 1.4 "Joint axes at q=0": (joint, point on the axis in mm, direction).
        let hand = barrett();
        let poses = hand.forward(&[0.0; 4]).unwrap();
        let cases: [(&str, [f64; 3], [f64; 3]); 8] = [
            ("f1_j0", [25.0, 0.0, -3.32], [0.0, 0.0, -1.0]),
            ("f2_j0", [-25.0, 0.0, -3.32], [0.0, 0.0, 1.0]),
            ("f1_j1", [25.0, 50.0, -3.32], [1.0, 0.0, 0.0]),
            ("f2_j1", [-25.0, 50.0, -3.32], [1.0, 0.0, 0.0]),
            ("f3_j0", [0.8, -50.0, -3.05], [-1.0, 0.0, 0.0]),
            ("f1_j2", [24.2, 120.0, -3.32], [1.0, 0.0, 0.0]),
            ("f2_j2", [-25.8, 120.0, -3.32], [1.0, 0.0, 0.0]),
            ("f3_j1", [0.8, -120.0, -3.05], [-1.0, 0.0, 0.0]),
        ];
        for (name, point, dir) in cases {
            let j = &hand.joints()[hand.joint_index(name).unwrap()];
            let frame = poses[j.parent].pose * j.origin;
            let axis = frame.rotation * j.axis.into_inner();
            let p = Point3::from(frame.translation.vector);
            let want = Point3::from(Vector3::from(point) * MM);
            // The joint frame may sit anywhere on the axis line.
            let off = p - want;
            let dist = (off - axis * off.dot(&axis)).norm();
            assert!(
                dist < 1e-3 * MM,
                "{name}: axis passes {:.4} mm from the sheet's point",
                dist / MM
            );
            assert!(
                (axis - Vector3::from(dir)).norm() < 1e-9,
                "{name}: axis {axis:?}"
            );
        }
    }

    #[test]
    fn barrett_spread_directions_match_the_fact_sheet() {
        // Sheet 1.4 spread table: the direction each knuckle points in (its link x axis).
        let hand = barrett();
        let s3 = 3f64.sqrt() / 2.0;
        let cases = [
            (0.0, [0.0, 1.0], [0.0, 1.0]),
            (60.0, [s3, 0.5], [-s3, 0.5]),
            (90.0, [1.0, 0.0], [-1.0, 0.0]),
            (180.0, [0.0, -1.0], [0.0, -1.0]),
        ];
        for (spread, f1, f2) in cases {
            let poses = hand.forward(&[spread * DEG, 0.0, 0.0, 0.0]).unwrap();
            for (link, want) in [("f1_knuckle", f1), ("f2_knuckle", f2)] {
                let x = pose_of(&hand, &poses, link).rotation * Vector3::x();
                let want = Vector3::new(want[0], want[1], 0.0);
                assert!(
                    (x - want).norm() < 1e-9,
                    "spread {spread}: {link} points {x:?}"
                );
            }
        }
    }

    #[test]
    fn barrett_knuckle_box_fills_the_sheet_region() {
        // Sheet 2: at spread 0 the F1 knuckle fills x 12.7..37.3, y -12.3..65.0, z -42.2..11.7.
        let hand = barrett();
        let poses = hand.forward(&[0.0; 4]).unwrap();
        let link = hand.link_index("f1_knuckle").unwrap();
        let (lo, hi) = hand.links()[link].shapes[0].aabb(&poses[link].pose);
        let want_lo = Vector3::new(12.7, -12.3, -42.2) * MM;
        let want_hi = Vector3::new(37.3, 65.0, 11.7) * MM;
        assert!(
            (lo.coords - want_lo).amax() < 0.05 * MM,
            "min {:?}",
            lo.coords / MM
        );
        assert!(
            (hi.coords - want_hi).amax() < 0.05 * MM,
            "max {:?}",
            hi.coords / MM
        );
    }

    #[test]
    fn barrett_palm_face_is_at_z_zero_and_approach_is_plus_z() {
        let hand = barrett();
        let palm = &hand.links()[0];
        assert_eq!(palm.name, "palm");
        let (_, hi) = palm.shapes[0].aabb(&Isometry3::identity());
        assert!(hi.z.abs() < 1e-12, "palm body top at {} m", hi.z);
        assert_eq!(hand.approach().direction.into_inner(), Vector3::z());
        assert_eq!(hand.approach().origin, Point3::origin());
    }

    #[test]
    fn barrett_dof_ranges_and_kinds() {
        let hand = barrett();
        let names: Vec<_> = hand.dofs().iter().map(|d| d.name.as_str()).collect();
        assert_eq!(names, ["spread", "f1", "f2", "f3"]);
        let spread = &hand.dofs()[0];
        assert_eq!((spread.lower, spread.upper), (0.0, PI));
        assert_eq!(spread.closing, Closing::None);
        assert!(!spread.breakaway);
        assert_eq!(spread.joints.len(), 2);
        for d in &hand.dofs()[1..] {
            assert!(d.lower.abs() < 1e-15);
            assert!(
                (d.upper - 140.0 * DEG).abs() < 1e-12,
                "{}: {}",
                d.name,
                d.upper
            );
            assert_eq!(d.closing, Closing::Increase);
            assert!(d.breakaway);
            assert_eq!(d.joints.len(), 2);
        }
        assert_eq!(hand.open_dofs(), vec![0.0; 4]);
    }

    #[test]
    fn barrett_self_collision_follows_the_fact_sheet_rules() {
        let hand = barrett();
        let id = |n: &str| hand.link_index(n).unwrap();
        // Disabled: one chain's links, and each chain's link 0 with the palm (sheet 1.6).
        for (a, b) in [
            ("f1_knuckle", "f1_distal"),
            ("f2_proximal", "f2_distal"),
            ("f3_proximal", "f3_distal"),
            ("palm", "f1_knuckle"),
            ("palm", "f3_proximal"),
            // Disabled by the at-load rule for these shapes (see the description file).
            ("palm", "f1_proximal"),
        ] {
            assert!(!hand.collision_enabled(id(a), id(b)), "{a}-{b}");
            assert!(!hand.collision_enabled(id(b), id(a)), "{b}-{a}");
        }
        // Enabled: finger vs finger, the distal links vs the palm.
        for (a, b) in [
            ("f1_distal", "f3_distal"),
            ("f1_knuckle", "f2_knuckle"),
            ("palm", "f2_distal"),
            ("palm", "f3_distal"),
        ] {
            assert!(hand.collision_enabled(id(a), id(b)), "{a}-{b}");
        }
        assert!(!hand.collision_enabled(3, 3));
        assert!(!hand.collision_enabled(0, 99));
        let n = hand.links().len();
        assert_eq!(hand.self_collision_pairs().len(), n * (n - 1) / 2 - 12);
    }

    /// A lower bound on the distance between two boxes (separating-axis test; > 0 means disjoint).
    fn box_separation(a: &Shape, pa: &Isometry3<f64>, b: &Shape, pb: &Isometry3<f64>) -> f64 {
        let frame = |s: &Shape, p: &Isometry3<f64>| {
            let Geometry::Box { half_extents } = s.geometry else {
                panic!("not a box: {s:?}");
            };
            let f = p * s.pose;
            let axes = [Vector3::x(), Vector3::y(), Vector3::z()].map(|v| f.rotation * v);
            let h = half_extents;
            (f.translation.vector, axes, [h.x, h.y, h.z])
        };
        crate::testing::box_axis_gap(&frame(a, pa), &frame(b, pb), 1e-9)
    }

    #[test]
    fn barrett_open_hand_is_free_of_self_collision_at_every_spread() {
        // GraspIt! disables pairs that touch at load (sheet 1.6); the description lists
        // those for its shapes, so no enabled pair may touch with the hand open.
        let hand = barrett();
        for degrees in 0..=180 {
            let poses = hand
                .forward(&[f64::from(degrees) * DEG, 0.0, 0.0, 0.0])
                .unwrap();
            for (a, b) in hand.self_collision_pairs() {
                let (la, lb) = (&hand.links()[a], &hand.links()[b]);
                for sa in &la.shapes {
                    for sb in &lb.shapes {
                        let (pa, pb) = (&poses[a].pose, &poses[b].pose);
                        let ((lo_a, hi_a), (lo_b, hi_b)) = (sa.aabb(pa), sb.aabb(pb));
                        let gap = (0..3)
                            .map(|i| (lo_b[i] - hi_a[i]).max(lo_a[i] - hi_b[i]))
                            .fold(f64::NEG_INFINITY, f64::max);
                        if gap > 0.2 * MM {
                            continue;
                        }
                        // Overlapping bounds: only two boxes can be told apart here.
                        let sep = box_separation(sa, pa, sb, pb);
                        assert!(
                            sep > 0.2 * MM,
                            "spread {degrees}: {} and {} within {:.3} mm",
                            la.name,
                            lb.name,
                            sep / MM
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn barrett_joint_paths_run_from_the_palm() {
        let hand = barrett();
        let path: Vec<_> = hand
            .joint_path(hand.link_index("f1_distal").unwrap())
            .into_iter()
            .map(|j| hand.joints()[j].name.clone())
            .collect();
        assert_eq!(path, ["f1_j0", "f1_j1", "f1_j2"]);
        assert!(hand.joint_path(0).is_empty());
        assert!(hand.joint_path(1000).is_empty());
    }

    #[test]
    fn dofs_and_joints_clamp_to_their_limits() {
        let hand = barrett();
        let wild = [-1.0, 7.0, -0.3, 2.5];
        let clamped = hand.clamp_dofs(&wild).unwrap();
        assert_eq!(clamped, vec![0.0, 140.0 * DEG, 0.0, 140.0 * DEG]);
        assert_eq!(
            hand.forward(&wild).unwrap(),
            hand.forward(&clamped).unwrap()
        );
        let joints = hand.joint_values(&wild).unwrap();
        for (j, v) in hand.joints().iter().zip(&joints) {
            assert!(j.lower <= *v && *v <= j.upper, "{}: {v}", j.name);
        }
        // Joint values beyond their limits clamp in forward_joints too.
        let mut over = joints.clone();
        let prox = hand.joint_index("f2_j1").unwrap();
        over[prox] = 10.0;
        let mut at_limit = joints.clone();
        at_limit[prox] = 140.0 * DEG;
        assert_eq!(
            hand.forward_joints(&over).unwrap(),
            hand.forward_joints(&at_limit).unwrap()
        );
    }

    #[test]
    fn bad_value_vectors_are_errors() {
        let hand = barrett();
        assert!(matches!(
            hand.forward(&[0.0; 3]),
            Err(HandError::WrongCount {
                what: "DoF",
                expected: 4,
                got: 3
            })
        ));
        assert!(matches!(
            hand.forward_joints(&[0.0; 2]),
            Err(HandError::WrongCount {
                what: "joint",
                expected: 8,
                got: 2
            })
        ));
        match hand.forward(&[0.0, f64::NAN, 0.0, 0.0]) {
            Err(HandError::NonFinite { name, .. }) => assert_eq!(name, "f1"),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            Hand::builtin("shadow"),
            Err(HandError::UnknownBuiltin { .. })
        ));
    }

    /// Rotation of `child` relative to `parent` as an angle about the parent's z axis.
    fn angle_about_z(parent: &Isometry3<f64>, child: &Isometry3<f64>) -> f64 {
        let rel = (parent.inverse() * child).rotation;
        let x = rel * Vector3::x();
        assert!(
            (rel * Vector3::z() - Vector3::z()).norm() < 1e-9,
            "not a z rotation"
        );
        x.y.atan2(x.x)
    }

    proptest! {
        #[test]
        // Flexion strictly below the 140 degree limit (2.44346 rad), where clamping starts.
        fn barrett_couplings_hold(spread in 0.0..PI, q in [0.0..2.4434f64, 0.0..2.4434, 0.0..2.4434]) {
            let hand = barrett();
            let poses = hand.forward(&[spread, q[0], q[1], q[2]]).unwrap();
            let p = |n: &str| pose_of(&hand, &poses, n);
            for (i, f) in ["f1", "f2", "f3"].iter().enumerate() {
                // The distal link frame turns q/3 + 42.46 deg from the proximal one (sheet 1.4).
                let distal = angle_about_z(&p(&format!("{f}_proximal")), &p(&format!("{f}_distal")));
                prop_assert!((distal - (q[i] / 3.0 + 42.46 * DEG)).abs() < 1e-9, "{f}: {distal}");
            }
            for f in ["f1", "f2"] {
                // The proximal joint turns by q: the proximal x axis leaves the knuckle's by q.
                let k = p(&format!("{f}_knuckle"));
                let prox = p(&format!("{f}_proximal"));
                let i = if f == "f1" { 0 } else { 1 };
                let cos = (k.rotation * Vector3::x()).dot(&(prox.rotation * Vector3::x()));
                prop_assert!((cos - q[i].cos()).abs() < 1e-9);
            }
            // With equal flexion, F1 and F2 are mirror images about the palm's yz plane in
            // orientation (not in position: d = -0.8 mm shifts both towards -x).
            let same = hand.forward(&[spread, q[0], q[0], q[2]]).unwrap();
            let mirror = |v: Vector3<f64>| Vector3::new(-v.x, v.y, v.z);
            for part in ["knuckle", "proximal", "distal"] {
                let xa = pose_of(&hand, &same, &format!("f1_{part}")).rotation * Vector3::x();
                let xb = pose_of(&hand, &same, &format!("f2_{part}")).rotation * Vector3::x();
                prop_assert!((mirror(xa) - xb).norm() < 1e-9, "{part}: {xa:?} {xb:?}");
            }
            // Both spread joints take the same value.
            let joints = hand.joint_values(&[spread, q[0], q[1], q[2]]).unwrap();
            prop_assert_eq!(joints[hand.joint_index("f1_j0").unwrap()], spread);
            prop_assert_eq!(joints[hand.joint_index("f2_j0").unwrap()], spread);
        }

        #[test]
        fn any_dofs_give_joints_within_limits(d in proptest::array::uniform4(-10.0..10.0f64)) {
            let hand = barrett();
            let clamped = hand.clamp_dofs(&d).unwrap();
            for (dof, q) in hand.dofs().iter().zip(&clamped) {
                prop_assert!(dof.lower <= *q && *q <= dof.upper);
            }
            let joints = hand.joint_values(&d).unwrap();
            for (j, v) in hand.joints().iter().zip(&joints) {
                prop_assert!(j.lower <= *v && *v <= j.upper, "{}: {}", j.name, v);
            }
            prop_assert_eq!(hand.forward(&d).unwrap(), hand.forward(&clamped).unwrap());
            prop_assert_eq!(hand.forward(&d).unwrap(), hand.forward_joints(&joints).unwrap());
        }

        #[test]
        fn precomposed_joint_transforms_match_the_joints(t in -1.0..1.0f64) {
            // Every joint of both built-in hands (revolute with DH post rows, prismatic)
            // and of a hand with tilted origins and axes and a fixed joint, across and
            // beyond its range.
            let jaw = Hand::parallel_jaw().map_err(|e| TestCaseError::fail(e.to_string()))?;
            let tilted = Hand::from_toml_str(TILTED_HAND)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            for hand in [barrett(), jaw, tilted] {
                for (j, joint) in hand.joints().iter().enumerate() {
                    let v = joint.lower + (joint.upper - joint.lower) * (0.5 + t);
                    let (fast, slow) = (hand.joint_transform(j, v), joint.transform(v));
                    let moved = (fast.translation.vector - slow.translation.vector).norm();
                    prop_assert!(moved < 1e-15, "{}: {moved} m at {v}", joint.name);
                    let turned = fast.rotation.angle_to(&slow.rotation);
                    prop_assert!(turned < 1e-14, "{}: {turned} rad at {v}", joint.name);
                }
            }
        }

        #[test]
        fn parallel_jaw_opening_equals_the_dof(w in -0.02..0.1f64) {
            let hand = Hand::parallel_jaw().unwrap();
            let poses = hand.forward(&[w]).unwrap();
            let f1 = pose_of(&hand, &poses, "finger_1");
            let f2 = pose_of(&hand, &poses, "finger_2");
            // The pad faces are the finger frames' x = 0 planes, facing each other.
            let n1 = f1.rotation * Vector3::x();
            let n2 = f2.rotation * Vector3::x();
            prop_assert!((n1 + n2).norm() < 1e-12);
            let gap = (f1.translation.vector - f2.translation.vector).dot(&n1);
            prop_assert!((gap - w.clamp(0.0, 0.08)).abs() < 1e-12, "gap {gap} for {w}");
        }
    }

    #[test]
    fn parallel_jaw_ranges_and_shapes() {
        let hand = Hand::parallel_jaw().unwrap();
        let d = &hand.dofs()[0];
        assert_eq!(d.name, "opening");
        assert!(
            (d.lower, d.upper) == (0.0, 0.08),
            "{:?}",
            (d.lower, d.upper)
        );
        assert_eq!(d.closing, Closing::Decrease);
        assert_eq!(hand.open_dofs(), vec![0.08]);
        for j in hand.joints() {
            assert_eq!(j.kind, JointKind::Prismatic);
            assert!((j.upper - 0.04).abs() < 1e-15);
        }
        // Fully open, the inner pad faces are 80 mm apart and the fingers stand on the face.
        let poses = hand.forward(&hand.open_dofs()).unwrap();
        let f2 = hand.link_index("finger_2").unwrap();
        let (lo, hi) = hand.links()[f2].shapes[0].aabb(&poses[f2].pose);
        assert!(
            (hi.x + 0.04).abs() < 1e-12 && (lo.x + 0.058).abs() < 1e-12,
            "{lo:?} {hi:?}"
        );
        assert!(lo.z.abs() < 1e-12 && (hi.z - 0.054).abs() < 1e-12);
        assert!(hand.collision_enabled(1, 2) && !hand.collision_enabled(0, 1));
    }

    #[test]
    fn builtin_names_resolve() {
        for name in BUILTIN_HANDS {
            let hand = Hand::builtin(name).unwrap();
            assert!(!hand.name().is_empty());
        }
        assert_eq!(Hand::builtin("barrett").unwrap(), barrett());
    }

    #[test]
    fn aabb_of_each_geometry() {
        let pose = Isometry3::new(Vector3::new(1.0, 2.0, 3.0), Vector3::y() * (PI / 2.0));
        let at = |geometry: Geometry| {
            Shape {
                pose: Isometry3::identity(),
                geometry,
            }
            .aabb(&pose)
        };
        let close = |(lo, hi): (Point3<f64>, Point3<f64>), l: [f64; 3], h: [f64; 3]| {
            (lo.coords - Vector3::from(l)).amax() < 1e-12
                && (hi.coords - Vector3::from(h)).amax() < 1e-12
        };
        // Rotating 90 deg about y maps local z to world x and local x to world -z.
        assert!(close(
            at(Geometry::Box {
                half_extents: Vector3::new(0.1, 0.2, 0.3)
            }),
            [0.7, 1.8, 2.9],
            [1.3, 2.2, 3.1]
        ));
        assert!(close(
            at(Geometry::Sphere { radius: 0.5 }),
            [0.5, 1.5, 2.5],
            [1.5, 2.5, 3.5]
        ));
        assert!(close(
            at(Geometry::Cylinder {
                radius: 0.1,
                half_length: 0.3
            }),
            [0.7, 1.9, 2.9],
            [1.3, 2.1, 3.1]
        ));
        assert!(close(
            at(Geometry::Capsule {
                a: Point3::origin(),
                b: Point3::new(0.0, 0.0, 1.0),
                radius: 0.1
            }),
            [0.9, 1.9, 2.9],
            [2.1, 2.1, 3.1]
        ));
        let pts = vec![
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, 0.0, 1.0),
        ];
        assert!(close(
            at(Geometry::ConvexHull { points: pts }),
            [1.0, 2.0, 2.0],
            [2.0, 3.0, 3.0]
        ));
    }
}

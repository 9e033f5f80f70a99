//! The TOML hand description format.
//!
//! A description states its units once, then lists DoFs, links with convex shapes,
//! joints and self-collision exclusions. Every table rejects unknown keys, so a
//! misspelt key is an error that names it. Lengths are in `units.length` (`"m"` or
//! `"mm"`), angles in `units.angle` (`"rad"` or `"deg"`); everything is converted to
//! metres and radians at load.
//!
//! ```toml
//! name = "two_finger"
//! units = { length = "mm", angle = "deg" }
//! approach = { origin = [0, 0, 0], direction = [0, 0, 1] }   # optional; this is the default
//!
//! [[dof]]
//! name = "opening"
//! closing = "decrease"        # "increase", "decrease" or "none" (a posture DoF)
//! breakaway = false           # optional, default false
//! # lower = 0, upper = 80     # optional: narrows the range its joints allow
//!
//! [[link]]                    # the first link is the palm (the root of the tree)
//! name = "palm"
//! material = "metal"
//! [[link.shape]]
//! type = "box"                # box: `size` (+ `xyz`, `rpy`) or `min` and `max` corners
//! min = [-100, -30, -66]
//! max = [100, 30, 0]
//! # type = "sphere"   radius, xyz
//! # type = "cylinder" radius, length (along the shape's z), xyz, rpy
//! # type = "capsule"  radius, a, b (the segment's ends)
//! # type = "convex"   points = [[x, y, z], ...] (their convex hull)
//!
//! [[joint]]
//! name = "finger_1"
//! type = "prismatic"          # "revolute", "prismatic" or "fixed"
//! parent = "palm"
//! child = "finger_1"
//! origin = { xyz = [0, 0, 0], rpy = [0, 0, 0] }   # joint frame in the parent frame
//! axis = [1, 0, 0]            # in the joint frame; not allowed with `dh`
//! # dh = { theta = 90, d = 0, a = 50, alpha = -90 }
//! lower = 0                   # joint value limits (length or angle)
//! upper = 40
//! dof = "opening"             # joint value = ratio * dof + offset
//! ratio = 0.5                 # optional, default 1
//! offset = 0                  # optional, default 0
//!
//! [self_collision]
//! exclude = [["palm", "finger_1"]]
//! ```
//!
//! `rpy` is roll, pitch, yaw about the fixed x, y, z axes (R = Rz(yaw) Ry(pitch) Rx(roll),
//! as URDF). A `dh` row is standard Denavit-Hartenberg: the child frame is
//! `origin * Rz(theta + value) * Tz(d) * Tx(a) * Rx(alpha)` for a revolute joint and
//! `origin * Rz(theta) * Tz(value) * Tz(d) * Tx(a) * Rx(alpha)` for a prismatic one, so
//! link shapes are written in the DH link frames (GraspIt!'s convention, sheet 0).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use super::{
    Approach, Closing, DofSpec, Geometry, Hand, HandError, HandSpec, JointKind, JointSpec,
    LinkSpec, Shape, assemble,
};
use crate::mesh::{Location, ParseError};

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    name: String,
    units: UnitsToml,
    approach: Option<ApproachToml>,
    #[serde(default, rename = "dof")]
    dofs: Vec<DofToml>,
    #[serde(default, rename = "link")]
    links: Vec<LinkToml>,
    #[serde(default, rename = "joint")]
    joints: Vec<JointToml>,
    self_collision: Option<SelfCollisionToml>,
}

/// The units every number of the file is written in.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct UnitsToml {
    length: LengthUnit,
    angle: AngleUnit,
}

/// A length unit.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
enum LengthUnit {
    M,
    Mm,
}

/// An angle unit.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
enum AngleUnit {
    Rad,
    Deg,
}

impl UnitsToml {
    /// Metres and radians (the URDF sidecar's units).
    pub(crate) fn si() -> Self {
        Self {
            length: LengthUnit::M,
            angle: AngleUnit::Rad,
        }
    }

    /// Metres per file length unit.
    fn length(self) -> f64 {
        match self.length {
            LengthUnit::M => 1.0,
            LengthUnit::Mm => 1e-3,
        }
    }

    /// Radians per file angle unit.
    fn angle(self) -> f64 {
        match self.angle {
            AngleUnit::Rad => 1.0,
            AngleUnit::Deg => std::f64::consts::PI / 180.0,
        }
    }

    /// Metres from a file-unit vector.
    fn point(self, v: [f64; 3]) -> Point3<f64> {
        Point3::from(Vector3::from(v) * self.length())
    }

    /// The pose `Trans(xyz) * Rz(yaw) Ry(pitch) Rx(roll)` in SI units.
    fn pose(self, xyz: Option<[f64; 3]>, rpy: Option<[f64; 3]>) -> Isometry3<f64> {
        let t = self.point(xyz.unwrap_or_default());
        let [r, p, y] = rpy.unwrap_or_default().map(|a| a * self.angle());
        Isometry3::from_parts(
            Translation3::from(t.coords),
            UnitQuaternion::from_euler_angles(r, p, y),
        )
    }
}

/// The palm's approach axis.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ApproachToml {
    origin: Option<[f64; 3]>,
    direction: [f64; 3],
}

impl ApproachToml {
    /// In SI units; the direction is normalised by [`assemble`].
    pub(crate) fn to_approach(&self, units: UnitsToml) -> Approach {
        Approach {
            origin: units.point(self.origin.unwrap_or_default()),
            direction: nalgebra::Unit::new_unchecked(Vector3::from(self.direction)),
        }
    }
}

/// Which way a DoF closes.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum ClosingToml {
    None,
    Increase,
    Decrease,
}

impl From<ClosingToml> for Closing {
    fn from(c: ClosingToml) -> Self {
        match c {
            ClosingToml::None => Closing::None,
            ClosingToml::Increase => Closing::Increase,
            ClosingToml::Decrease => Closing::Decrease,
        }
    }
}

/// One DoF.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DofToml {
    name: String,
    closing: ClosingToml,
    #[serde(default)]
    breakaway: bool,
    lower: Option<f64>,
    upper: Option<f64>,
}

/// One link.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LinkToml {
    name: String,
    material: String,
    #[serde(default, rename = "shape")]
    shapes: Vec<ShapeToml>,
}

/// One convex shape, tagged by `type`.
#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub(crate) enum ShapeToml {
    Box(BoxToml),
    Sphere(SphereToml),
    Cylinder(CylinderToml),
    Capsule(CapsuleToml),
    Convex(ConvexToml),
}

/// A box by `size` and pose, or by `min` and `max` corners in the link frame.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct BoxToml {
    size: Option<[f64; 3]>,
    min: Option<[f64; 3]>,
    max: Option<[f64; 3]>,
    xyz: Option<[f64; 3]>,
    rpy: Option<[f64; 3]>,
}

/// A sphere.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SphereToml {
    radius: f64,
    xyz: Option<[f64; 3]>,
}

/// A cylinder along its frame's z axis.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CylinderToml {
    radius: f64,
    length: f64,
    xyz: Option<[f64; 3]>,
    rpy: Option<[f64; 3]>,
}

/// A capsule around the segment `a`-`b`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CapsuleToml {
    radius: f64,
    a: [f64; 3],
    b: [f64; 3],
}

/// The convex hull of points in the link frame.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ConvexToml {
    points: Vec<[f64; 3]>,
}

impl ShapeToml {
    /// The shape in SI units, or an error naming `key`.
    pub(crate) fn to_shape(&self, key: &str, units: UnitsToml) -> Result<Shape, HandError> {
        let l = units.length();
        Ok(match self {
            ShapeToml::Box(b) => match (b.size, b.min, b.max) {
                (Some(size), None, None) => Shape {
                    pose: units.pose(b.xyz, b.rpy),
                    geometry: Geometry::Box {
                        half_extents: Vector3::from(size) * (0.5 * l),
                    },
                },
                (None, Some(lo), Some(hi)) => {
                    if b.xyz.is_some() || b.rpy.is_some() {
                        return Err(HandError::invalid(
                            key,
                            "a box given by `min`/`max` is axis-aligned in the link frame: drop `xyz`/`rpy`",
                        ));
                    }
                    let (lo, hi) = (Vector3::from(lo), Vector3::from(hi));
                    Shape {
                        pose: Isometry3::translation(
                            0.5 * l * (lo.x + hi.x),
                            0.5 * l * (lo.y + hi.y),
                            0.5 * l * (lo.z + hi.z),
                        ),
                        geometry: Geometry::Box {
                            half_extents: (hi - lo) * (0.5 * l),
                        },
                    }
                }
                _ => {
                    return Err(HandError::invalid(
                        key,
                        "a box needs either `size` or both `min` and `max`",
                    ));
                }
            },
            ShapeToml::Sphere(s) => Shape {
                pose: units.pose(s.xyz, None),
                geometry: Geometry::Sphere {
                    radius: s.radius * l,
                },
            },
            ShapeToml::Cylinder(c) => Shape {
                pose: units.pose(c.xyz, c.rpy),
                geometry: Geometry::Cylinder {
                    radius: c.radius * l,
                    half_length: 0.5 * c.length * l,
                },
            },
            ShapeToml::Capsule(c) => Shape {
                pose: Isometry3::identity(),
                geometry: Geometry::Capsule {
                    a: units.point(c.a),
                    b: units.point(c.b),
                    radius: c.radius * l,
                },
            },
            ShapeToml::Convex(c) => Shape {
                pose: Isometry3::identity(),
                geometry: Geometry::ConvexHull {
                    points: c.points.iter().map(|&p| units.point(p)).collect(),
                },
            },
        })
    }
}

/// How a joint moves.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
enum JointKindToml {
    Revolute,
    Prismatic,
    Fixed,
}

/// A joint frame in its parent frame.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct OriginToml {
    xyz: Option<[f64; 3]>,
    rpy: Option<[f64; 3]>,
}

/// A standard Denavit-Hartenberg row; `theta` is the constant offset added to the joint angle.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DhToml {
    theta: f64,
    d: f64,
    a: f64,
    alpha: f64,
}

/// One joint.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointToml {
    name: String,
    #[serde(rename = "type")]
    kind: JointKindToml,
    parent: String,
    child: String,
    origin: Option<OriginToml>,
    axis: Option<[f64; 3]>,
    dh: Option<DhToml>,
    lower: Option<f64>,
    upper: Option<f64>,
    dof: Option<String>,
    ratio: Option<f64>,
    offset: Option<f64>,
}

/// Link pairs whose collisions are not checked.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SelfCollisionToml {
    pub(crate) exclude: Vec<[String; 2]>,
}

/// Parses TOML into `T`, mapping a syntax or type error to [`HandError::Syntax`] with its line.
pub(crate) fn from_toml<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, HandError> {
    toml::from_str(text).map_err(|e| {
        let location = e
            .span()
            .map_or(Location::File, |s| Location::Line(line_of(text, s.start)));
        let context = e
            .span()
            .and_then(|s| text.get(line_start(text, s.start)..))
            .and_then(|rest| rest.lines().next())
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(|l| format!(" (at `{l}`)"))
            .unwrap_or_default();
        HandError::Syntax(ParseError::new(
            location,
            format!("{}{context}", e.message().trim_end()),
        ))
    })
}

/// The 1-based line of byte `offset`.
fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    1 + text
        .as_bytes()
        .iter()
        .take(end)
        .filter(|&&b| b == b'\n')
        .count()
}

/// The byte offset where the line containing `offset` starts.
fn line_start(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()
        .iter()
        .take(end)
        .rposition(|&b| b == b'\n')
        .map_or(0, |p| p + 1)
}

/// Parses and validates a TOML hand description.
pub(crate) fn parse(text: &str) -> Result<Hand, HandError> {
    let file: FileToml = from_toml(text)?;
    let units = file.units;
    let (l, a) = (units.length(), units.angle());

    let mut links = Vec::with_capacity(file.links.len());
    for (i, lt) in file.links.iter().enumerate() {
        let key = format!("link[{i}] '{}'", lt.name);
        let shapes = lt
            .shapes
            .iter()
            .enumerate()
            .map(|(k, s)| s.to_shape(&format!("{key}.shape[{k}]"), units))
            .collect::<Result<Vec<_>, _>>()?;
        links.push(LinkSpec {
            key,
            name: lt.name.clone(),
            shapes,
            material: lt.material.clone(),
        });
    }

    let mut joints = Vec::with_capacity(file.joints.len());
    for (i, jt) in file.joints.iter().enumerate() {
        let key = format!("joint[{i}] '{}'", jt.name);
        let kind = match jt.kind {
            JointKindToml::Revolute => JointKind::Revolute,
            JointKindToml::Prismatic => JointKind::Prismatic,
            JointKindToml::Fixed => JointKind::Fixed,
        };
        // Joint values, limits and offsets are angles for revolute joints and lengths otherwise.
        let value_unit = if kind == JointKind::Revolute { a } else { l };
        let mut origin = jt
            .origin
            .as_ref()
            .map_or_else(Isometry3::identity, |o| units.pose(o.xyz, o.rpy));
        let mut post = Isometry3::identity();
        let axis = match (&jt.dh, jt.axis) {
            (Some(_), Some(_)) => {
                return Err(HandError::invalid(
                    format!("{key}.axis"),
                    "a `dh` joint moves about (or along) z: drop `axis`",
                ));
            }
            (Some(dh), None) => {
                origin *= UnitQuaternion::from_axis_angle(&Vector3::z_axis(), dh.theta * a);
                post = Isometry3::from_parts(
                    Translation3::new(dh.a * l, 0.0, dh.d * l),
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), dh.alpha * a),
                );
                Vector3::z()
            }
            (None, Some(axis)) => Vector3::from(axis),
            (None, None) if kind == JointKind::Fixed => Vector3::z(),
            (None, None) => {
                return Err(HandError::invalid(
                    key,
                    "a moving joint needs `axis` or a `dh` row",
                ));
            }
        };
        let (lower, upper, drive) = if kind == JointKind::Fixed {
            let stray = [
                ("lower", jt.lower.is_some()),
                ("upper", jt.upper.is_some()),
                ("dof", jt.dof.is_some()),
                ("ratio", jt.ratio.is_some()),
                ("offset", jt.offset.is_some()),
            ];
            if let Some((field, _)) = stray.iter().find(|(_, present)| *present) {
                return Err(HandError::invalid(
                    format!("{key}.{field}"),
                    "a fixed joint has no value, limits or DoF",
                ));
            }
            (0.0, 0.0, None)
        } else {
            let lower = jt.lower.ok_or_else(|| {
                HandError::invalid(format!("{key}.lower"), "a moving joint needs `lower`")
            })?;
            let upper = jt.upper.ok_or_else(|| {
                HandError::invalid(format!("{key}.upper"), "a moving joint needs `upper`")
            })?;
            let drive = jt.dof.as_ref().map(|d| {
                (
                    d.clone(),
                    jt.ratio.unwrap_or(1.0),
                    jt.offset.unwrap_or(0.0) * value_unit,
                )
            });
            (lower * value_unit, upper * value_unit, drive)
        };
        joints.push(JointSpec {
            key,
            name: jt.name.clone(),
            kind,
            parent: jt.parent.clone(),
            child: jt.child.clone(),
            origin,
            axis,
            post,
            lower,
            upper,
            drive,
        });
    }

    // A DoF's unit is that of the joints it drives; the first one decides (assemble
    // rejects mixed kinds).
    let dofs = file
        .dofs
        .iter()
        .enumerate()
        .map(|(i, dt)| {
            let unit = file
                .joints
                .iter()
                .find(|j| j.dof.as_deref() == Some(dt.name.as_str()))
                .map_or(1.0, |j| match j.kind {
                    JointKindToml::Revolute => a,
                    _ => l,
                });
            DofSpec {
                key: format!("dof[{i}] '{}'", dt.name),
                name: dt.name.clone(),
                lower: dt.lower.map_or(f64::NEG_INFINITY, |v| v * unit),
                upper: dt.upper.map_or(f64::INFINITY, |v| v * unit),
                closing: dt.closing.into(),
                breakaway: dt.breakaway,
            }
        })
        .collect();

    let exclude = file
        .self_collision
        .as_ref()
        .map(|s| {
            s.exclude
                .iter()
                .enumerate()
                .map(|(i, [x, y])| (format!("self_collision.exclude[{i}]"), x.clone(), y.clone()))
                .collect()
        })
        .unwrap_or_default();

    assemble(HandSpec {
        name: file.name,
        links,
        joints,
        dofs,
        approach: file
            .approach
            .as_ref()
            .map_or_else(Approach::default, |ap| ap.to_approach(units)),
        exclude,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::Closing;

    /// A one-finger hand; `{units}`, `{joint}` and `{extra}` are replaced by the tests.
    const TEMPLATE: &str = r#"
name = "finger"
units = { length = "mm", angle = "deg" }

[[dof]]
name = "flex"
closing = "increase"

[[link]]
name = "palm"
material = "metal"
[[link.shape]]
type = "box"
size = [40, 40, 10]
xyz = [0, 0, -5]

[[link]]
name = "finger"
material = "rubber"
[[link.shape]]
type = "capsule"
radius = 8
a = [-50, 0, 0]
b = [0, 0, 0]

[[joint]]
name = "j"
type = "revolute"
parent = "palm"
child = "finger"
origin = { xyz = [10, 0, 0], rpy = [0, -90, 0] }
dh = { theta = 0, d = 0, a = 50, alpha = 0 }
lower = 0
upper = 90
dof = "flex"
"#;

    fn load(text: &str) -> Result<Hand, HandError> {
        parse(text)
    }

    fn invalid_key(text: &str) -> (String, String) {
        match load(text) {
            Err(HandError::Invalid { key, message }) => (key, message),
            other => panic!("expected Invalid, got {other:?}"),
        }
    }

    fn syntax(text: &str) -> ParseError {
        match load(text) {
            Err(HandError::Syntax(e)) => e,
            other => panic!("expected Syntax, got {other:?}"),
        }
    }

    #[test]
    fn template_loads_in_si_units() {
        let hand = load(TEMPLATE).unwrap();
        assert_eq!(hand.name(), "finger");
        assert_eq!(hand.links()[1].material, "rubber");
        let d = &hand.dofs()[0];
        assert_eq!((d.lower, d.upper.to_degrees().round()), (0.0, 90.0));
        assert_eq!(d.closing, Closing::Increase);
        match &hand.links()[1].shapes[0].geometry {
            Geometry::Capsule { a, radius, .. } => {
                assert!((a.x + 0.05).abs() < 1e-15 && (radius - 0.008).abs() < 1e-15);
            }
            g => panic!("{g:?}"),
        }
        // Origin rotated -90 deg about y puts the joint's z along +x; after 90 deg the
        // 50 mm DH link points from (10, 0, 0) mm along the rotated x.
        let poses = hand.forward(&[std::f64::consts::FRAC_PI_2]).unwrap();
        let tip = poses[1].pose.translation.vector * 1e3;
        assert!(
            (tip - Vector3::new(10.0, 50.0, 0.0)).norm() < 1e-9,
            "{tip:?}"
        );
    }

    #[test]
    fn metre_radian_file_gives_the_same_hand() {
        let si = TEMPLATE
            .replace(
                r#"length = "mm", angle = "deg""#,
                r#"length = "m", angle = "rad""#,
            )
            .replace("size = [40, 40, 10]", "size = [0.04, 0.04, 0.01]")
            .replace("xyz = [0, 0, -5]", "xyz = [0, 0, -0.005]")
            .replace("radius = 8", "radius = 0.008")
            .replace("a = [-50, 0, 0]", "a = [-0.05, 0, 0]")
            .replace(
                "xyz = [10, 0, 0], rpy = [0, -90, 0]",
                "xyz = [0.01, 0, 0], rpy = [0, -1.5707963267948966, 0]",
            )
            .replace("a = 50,", "a = 0.05,")
            .replace("upper = 90", "upper = 1.5707963267948966");
        let (a, b) = (load(TEMPLATE).unwrap(), load(&si).unwrap());
        for q in [0.0, 0.3, 1.2] {
            let (pa, pb) = (a.forward(&[q]).unwrap(), b.forward(&[q]).unwrap());
            for (x, y) in pa.iter().zip(&pb) {
                assert!((x.pose.translation.vector - y.pose.translation.vector).norm() < 1e-15);
                assert!(x.pose.rotation.angle_to(&y.pose.rotation) < 1e-12);
            }
        }
    }

    #[test]
    fn unknown_keys_are_named_with_their_line() {
        let e = syntax(&TEMPLATE.replace("dof = \"flex\"\n", "dof = \"flex\"\naxes = [1, 0, 0]\n"));
        assert!(e.message.contains("unknown field `axes`"), "{e}");
        let line = TEMPLATE.lines().count() + 1;
        assert_eq!(e.location, Location::Line(line), "{e}");

        let e = syntax(&TEMPLATE.replace("type = \"capsule\"", "type = \"cone\""));
        assert!(e.message.contains("cone"), "{e}");
        let e = syntax(&TEMPLATE.replace("radius = 8\n", "radius = 8\nlength = 3\n"));
        assert!(e.message.contains("length"), "{e}");
        let e = syntax(&TEMPLATE.replace("closing = \"increase\"", "closing = \"inwards\""));
        assert!(e.message.contains("inwards"), "{e}");
        let e = syntax(&TEMPLATE.replace(r#"angle = "deg""#, r#"angle = "grad""#));
        assert!(e.message.contains("grad"), "{e}");
        let e = syntax(&TEMPLATE.replace("units = { length = \"mm\", angle = \"deg\" }\n", ""));
        assert!(e.message.contains("units"), "{e}");
        let e = syntax("name = \"x\"\nunits = [");
        assert!(matches!(e.location, Location::Line(2)), "{e}");
    }

    #[test]
    fn semantic_errors_name_the_item() {
        let cases: [(String, &str, &str); 12] = [
            (
                TEMPLATE.replace("parent = \"palm\"", "parent = \"base\""),
                "joint[0] 'j'.parent",
                "base",
            ),
            (
                TEMPLATE.replace("dof = \"flex\"\n", "dof = \"bend\"\n"),
                "joint[0] 'j'.dof",
                "bend",
            ),
            (
                TEMPLATE.replace("dof = \"flex\"\n", ""),
                "joint[0] 'j'.dof",
                "DoF",
            ),
            (
                TEMPLATE.replace(
                    "dh = { theta = 0, d = 0, a = 50, alpha = 0 }",
                    "dh = { theta = 0, d = 0, a = 50, alpha = 0 }\naxis = [0, 0, 1]",
                ),
                "joint[0] 'j'.axis",
                "dh",
            ),
            (
                TEMPLATE.replace("dh = { theta = 0, d = 0, a = 50, alpha = 0 }\n", ""),
                "joint[0] 'j'",
                "axis",
            ),
            (
                TEMPLATE.replace("lower = 0\n", ""),
                "joint[0] 'j'.lower",
                "lower",
            ),
            (
                TEMPLATE.replace("lower = 0\n", "lower = 100\n"),
                "joint[0] 'j'.lower",
                "interval",
            ),
            (
                TEMPLATE.replace("type = \"revolute\"", "type = \"fixed\""),
                "joint[0] 'j'.lower",
                "fixed",
            ),
            (
                TEMPLATE.replace("radius = 8", "radius = -8"),
                "link[1] 'finger'.shape[0]",
                "radius",
            ),
            (
                TEMPLATE.replace("name = \"finger\"\nmaterial", "name = \"palm\"\nmaterial"),
                "link[1] 'palm'",
                "twice",
            ),
            (
                TEMPLATE.replace("xyz = [0, 0, -5]", "min = [0, 0, 0]"),
                "link[0] 'palm'.shape[0]",
                "either",
            ),
            (
                TEMPLATE.replace("dof = \"flex\"\n", "dof = \"flex\"\nratio = 0\n"),
                "joint[0] 'j'.ratio",
                "non-zero",
            ),
        ];
        for (text, key, word) in cases {
            let (k, m) = invalid_key(&text);
            assert_eq!(k, key, "message: {m}");
            assert!(m.contains(word), "{key}: {m}");
        }
    }

    #[test]
    fn tree_errors_are_caught() {
        // A second joint onto the same child.
        let twice = format!(
            "{TEMPLATE}\n[[joint]]\nname = \"k\"\ntype = \"fixed\"\nparent = \"palm\"\nchild = \"finger\"\n"
        );
        let (k, m) = invalid_key(&twice);
        assert_eq!(k, "joint[1] 'k'.child", "{m}");
        // The palm as a child.
        let (k, _) = invalid_key(&TEMPLATE.replace(
            "parent = \"palm\"\nchild = \"finger\"",
            "parent = \"finger\"\nchild = \"palm\"",
        ));
        assert_eq!(k, "joint[0] 'j'.child");
        // A link no joint reaches.
        let orphan = format!("{TEMPLATE}\n[[link]]\nname = \"loose\"\nmaterial = \"metal\"\n");
        let (k, m) = invalid_key(&orphan);
        assert_eq!(k, "link[2] 'loose'", "{m}");
        // A DoF that drives nothing.
        let idle = TEMPLATE.replace(
            "[[link]]\nname = \"palm\"",
            "[[dof]]\nname = \"idle\"\nclosing = \"none\"\n\n[[link]]\nname = \"palm\"",
        );
        let (k, m) = invalid_key(&idle);
        assert_eq!(k, "dof[1] 'idle'", "{m}");
        // An exclusion naming an unknown link.
        let excl = format!("{TEMPLATE}\n[self_collision]\nexclude = [[\"palm\", \"thumb\"]]\n");
        let (k, m) = invalid_key(&excl);
        assert_eq!(k, "self_collision.exclude[0]");
        assert!(m.contains("thumb"));
    }

    #[test]
    fn joints_are_ordered_parents_first() {
        // The distal joint is written before the proximal one.
        let text = format!(
            "{TEMPLATE}\n[[link]]\nname = \"tip\"\nmaterial = \"metal\"\n\n\
             [[joint]]\nname = \"j2\"\ntype = \"prismatic\"\nparent = \"finger\"\nchild = \"tip\"\n\
             axis = [2, 0, 0]\nlower = -5\nupper = 5\ndof = \"flex\"\nratio = 0.1\n"
        )
        .replace("[[joint]]\nname = \"j\"\n", "[[joint]]\nname = \"j0\"\n");
        let reordered = {
            let (head, rest) = text.split_at(text.find("[[joint]]\nname = \"j0\"").unwrap());
            let split = rest.find("\n[[link]]\nname = \"tip\"").unwrap();
            let (j0, tail) = rest.split_at(split);
            format!("{head}{tail}\n{j0}")
        };
        // Mixed revolute and prismatic joints on one DoF are rejected...
        let (k, m) = invalid_key(&reordered);
        assert_eq!(k, "dof[0] 'flex'", "{m}");
        // ...so drive the prismatic one by its own DoF.
        let ok = reordered
            .replace("dof = \"flex\"\nratio = 0.1", "dof = \"slide\"")
            .replace("[[link]]\nname = \"palm\"", "[[dof]]\nname = \"slide\"\nclosing = \"none\"\nlower = -2\n\n[[link]]\nname = \"palm\"");
        let hand = load(&ok).unwrap();
        let names: Vec<_> = hand.joints().iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["j0", "j2"]);
        let slide = &hand.dofs()[hand.dof_index("slide").unwrap()];
        // The stated lower bound (-2 mm) narrows the joint's -5..5 mm; the axis is normalised.
        assert!((slide.lower + 0.002).abs() < 1e-15 && (slide.upper - 0.005).abs() < 1e-15);
        assert_eq!(hand.joints()[1].axis.into_inner(), Vector3::x());
        assert_eq!(hand.joint_path(hand.link_index("tip").unwrap()), vec![0, 1]);
    }

    #[test]
    fn degenerate_hulls_are_rejected() {
        let flat = TEMPLATE.replace(
            "type = \"capsule\"\nradius = 8\na = [-50, 0, 0]\nb = [0, 0, 0]",
            "type = \"convex\"\npoints = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 3, 0]]",
        );
        let (k, m) = invalid_key(&flat);
        assert_eq!(k, "link[1] 'finger'.shape[0]");
        assert!(m.contains("coplanar"), "{m}");
        let three = flat.replace(", [1, 1, 0], [2, 3, 0]", "");
        assert!(invalid_key(&three).1.contains("at least 4"));
        let solid = flat.replace("[2, 3, 0]", "[2, 3, 1]");
        assert!(load(&solid).is_ok());
    }
}

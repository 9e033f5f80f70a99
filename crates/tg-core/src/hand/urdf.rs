//! URDF hands: a subset of URDF read with `roxmltree`, plus a TOML sidecar for what
//! URDF does not say.
//!
//! Read from the URDF (metres, radians, as URDF defines them):
//! * `<link name>` with any number of `<collision>`: `<origin xyz rpy>` and a
//!   `<geometry>` holding one `<box size>`, `<cylinder radius length>`,
//!   `<sphere radius>` or `<capsule radius length>` (along z, a common extension).
//!   `<mesh filename scale>` collision geometry becomes the convex hull of the mesh's
//!   vertices (only the hull vertices are kept); it is read only through
//!   [`Hand::from_urdf_file`], which resolves `filename` against the URDF's folder:
//!   `package://<pkg>/rest` is taken as `rest` relative to that folder (no ROS package
//!   lookup), `file://` is stripped, relative paths are relative to the folder and
//!   absolute paths are kept. `scale` is one or three positive factors (x, y, z) applied
//!   to the file's coordinates, which are otherwise taken as metres (URDF's unit).
//!   `<visual>` and `<inertial>` are ignored.
//! * `<joint name type>` of type `revolute`, `continuous`, `prismatic` or `fixed`,
//!   with `<parent link>`, `<child link>`, `<origin>`, `<axis xyz>` (default 1 0 0),
//!   `<limit lower upper>` (required for revolute and prismatic; continuous joints
//!   have none) and `<mimic joint multiplier offset>`, which becomes a coupling to the
//!   DoF of the mimicked joint.
//!
//! The root link (the one no joint has as child) is the palm. Every moving joint that
//! is not a mimic and not claimed by a sidecar DoF becomes a DoF of its own (named
//! after it, closing "none"). Links joined by a joint are not checked for collision
//! with each other.
//!
//! The sidecar (optional, SI units, every table rejects unknown keys):
//!
//! ```toml
//! name = "my_gripper"                  # optional; default: the URDF robot name
//! approach = { origin = [0, 0, 0.1], direction = [0, 0, 1] }   # in the root link frame
//! default_material = "metal"           # optional; default "metal" (thesis 5.3.3)
//! materials = { left_pad = "rubber" }  # optional, per link
//!
//! [[dof]]
//! name = "opening"
//! closing = "decrease"                 # "increase", "decrease" or "none"
//! breakaway = false                    # optional
//! joints = [{ joint = "left", ratio = 0.5 }]   # optional; default: the joint named `name`
//! # lower = 0, upper = 0.08            # optional, narrows the range
//!
//! [self_collision]
//! exclude = [["left_pad", "right_pad"]]
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use roxmltree::{Document, Node};
use serde::Deserialize;

use super::description::{ApproachToml, ClosingToml, SelfCollisionToml, UnitsToml, from_toml};
use super::{
    Approach, DofSpec, Geometry, Hand, HandError, HandSpec, JointKind, JointSpec, LinkSpec, Shape,
    assemble,
};
use crate::mesh::{Location, Mesh, ParseError, Scale};

impl Hand {
    /// Loads a URDF file and an optional sidecar text; `<mesh>` collision files are
    /// resolved against the URDF's folder and become convex hulls (see [`crate::hand`]'s URDF notes).
    pub fn from_urdf_file(path: &Path, sidecar: Option<&str>) -> Result<Hand, HandError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            HandError::invalid(path.display().to_string(), format!("cannot read URDF: {e}"))
        })?;
        let base = path.parent().unwrap_or_else(|| Path::new(""));
        parse_with(&text, sidecar, Some(base))
    }
}

/// The material of links the sidecar does not name: metal fingers, as the thesis assumes (5.3.3).
pub const DEFAULT_MATERIAL: &str = "metal";

/// The sidecar file.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SidecarToml {
    name: Option<String>,
    approach: Option<ApproachToml>,
    default_material: Option<String>,
    #[serde(default)]
    materials: BTreeMap<String, String>,
    #[serde(default, rename = "dof")]
    dofs: Vec<SidecarDof>,
    self_collision: Option<SelfCollisionToml>,
}

/// A DoF the sidecar defines or configures.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SidecarDof {
    name: String,
    closing: ClosingToml,
    #[serde(default)]
    breakaway: bool,
    lower: Option<f64>,
    upper: Option<f64>,
    joints: Option<Vec<DriveToml>>,
}

/// One joint a sidecar DoF drives.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DriveToml {
    joint: String,
    ratio: Option<f64>,
    offset: Option<f64>,
}

/// `<tag name="...">` (line N), the way errors name an element.
fn key_of(node: Node) -> String {
    let line = node.document().text_pos_at(node.range().start).row;
    match node.attribute("name") {
        Some(name) => format!("<{} name=\"{name}\"> (line {line})", node.tag_name().name()),
        None => format!("<{}> (line {line})", node.tag_name().name()),
    }
}

/// The element children of `node` with this tag.
fn children<'a, 'i>(node: Node<'a, 'i>, tag: &'a str) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children()
        .filter(move |c| c.is_element() && c.has_tag_name(tag))
}

/// The single child with this tag, if any; two are an error.
fn only_child<'a, 'i>(node: Node<'a, 'i>, tag: &'a str) -> Result<Option<Node<'a, 'i>>, HandError> {
    let mut it = children(node, tag);
    let first = it.next();
    if let Some(second) = it.next() {
        return Err(HandError::invalid(
            key_of(second),
            format!("more than one <{tag}>"),
        ));
    }
    Ok(first)
}

/// A required attribute.
fn attr<'a>(node: Node<'a, '_>, name: &str) -> Result<&'a str, HandError> {
    node.attribute(name)
        .ok_or_else(|| HandError::invalid(key_of(node), format!("missing attribute `{name}`")))
}

/// An attribute holding `N` whitespace-separated finite numbers.
fn numbers<const N: usize>(node: Node, name: &str, text: &str) -> Result<[f64; N], HandError> {
    let bad = || {
        HandError::invalid(
            key_of(node),
            format!("attribute `{name}` = \"{text}\" is not {N} finite number(s)"),
        )
    };
    let mut out = [0.0; N];
    let mut parts = text.split_whitespace();
    for slot in &mut out {
        let v: f64 = parts.next().ok_or_else(bad)?.parse().map_err(|_| bad())?;
        if !v.is_finite() {
            return Err(bad());
        }
        *slot = v;
    }
    if parts.next().is_some() {
        return Err(bad());
    }
    Ok(out)
}

/// A required single-number attribute.
fn number(node: Node, name: &str) -> Result<f64, HandError> {
    let [v] = numbers::<1>(node, name, attr(node, name)?)?;
    Ok(v)
}

/// An optional single-number attribute with a default.
fn number_or(node: Node, name: &str, default: f64) -> Result<f64, HandError> {
    match node.attribute(name) {
        Some(text) => numbers::<1>(node, name, text).map(|[v]| v),
        None => Ok(default),
    }
}

/// The pose of an optional `<origin xyz rpy>` child (identity when absent).
fn origin_of(parent: Node) -> Result<Isometry3<f64>, HandError> {
    let Some(o) = only_child(parent, "origin")? else {
        return Ok(Isometry3::identity());
    };
    let xyz = o
        .attribute("xyz")
        .map_or(Ok([0.0; 3]), |t| numbers::<3>(o, "xyz", t))?;
    let [r, p, y] = o
        .attribute("rpy")
        .map_or(Ok([0.0; 3]), |t| numbers::<3>(o, "rpy", t))?;
    Ok(Isometry3::from_parts(
        Translation3::from(Vector3::from(xyz)),
        UnitQuaternion::from_euler_angles(r, p, y),
    ))
}

/// Where a `<mesh filename>` points, given the URDF's folder.
fn mesh_path(base: &Path, filename: &str) -> PathBuf {
    if let Some(rest) = filename.strip_prefix("package://") {
        // The package name is dropped: meshes ship beside the URDF, not in a ROS workspace.
        let rest = rest.split_once('/').map_or("", |(_, r)| r);
        return base.join(rest);
    }
    let plain = filename.strip_prefix("file://").unwrap_or(filename);
    base.join(plain)
}

/// The convex hull of a `<mesh>` element's file, scaled as it says.
fn mesh_hull(g: Node, base: Option<&Path>) -> Result<Geometry, HandError> {
    let Some(base) = base else {
        return Err(HandError::invalid(
            key_of(g),
            "mesh collision geometry needs the URDF's folder: load it with Hand::from_urdf_file",
        ));
    };
    let filename = attr(g, "filename")?;
    let scale = match g.attribute("scale") {
        None => Vector3::repeat(1.0),
        Some(text) if text.split_whitespace().count() == 1 => {
            Vector3::repeat(numbers::<1>(g, "scale", text)?[0])
        }
        Some(text) => Vector3::from(numbers::<3>(g, "scale", text)?),
    };
    if !scale.iter().all(|&f| f > 0.0) {
        return Err(HandError::invalid(
            key_of(g),
            format!("mesh `{filename}`: scale factors must be positive"),
        ));
    }
    let path = mesh_path(base, filename);
    let bad = |message: String| {
        HandError::invalid(
            key_of(g),
            format!("mesh `{filename}` ({}): {message}", path.display()),
        )
    };
    let mesh = Mesh::load(&path, Scale::Factor(1.0)).map_err(|e| bad(e.to_string()))?;
    let points: Vec<Point3<f64>> = mesh
        .tri
        .vertices
        .iter()
        .map(|p| Point3::from(p.coords.component_mul(&scale)))
        .collect();
    let hull = crate::grasp::hull_vertices(&points)
        .filter(|h| spans_volume(h))
        .ok_or_else(|| bad("its vertices span no volume, so it has no convex hull".into()))?;
    Ok(Geometry::ConvexHull { points: hull })
}

/// Whether the points are not all within a relative 1e-9 of one plane.
fn spans_volume(points: &[Point3<f64>]) -> bool {
    let Some(&p0) = points.first() else {
        return false;
    };
    let far = |f: &dyn Fn(&Point3<f64>) -> f64| {
        points
            .iter()
            .copied()
            .max_by(|a, b| f(a).total_cmp(&f(b)))
            .unwrap_or(p0)
    };
    let p1 = far(&|p| (p - p0).norm());
    let size = (p1 - p0).norm();
    let u = p1 - p0;
    let p2 = far(&|p| u.cross(&(p - p0)).norm());
    let n = u.cross(&(p2 - p0));
    let p3 = far(&|p| n.dot(&(p - p0)).abs());
    size > 0.0 && n.dot(&(p3 - p0)).abs() > 1e-9 * size.powi(3)
}

/// The collision shapes of a `<link>`; `base` is the URDF's folder when known.
fn shapes_of(link: Node, base: Option<&Path>) -> Result<Vec<Shape>, HandError> {
    let mut shapes = Vec::new();
    for collision in children(link, "collision") {
        let pose = origin_of(collision)?;
        let geometry = only_child(collision, "geometry")?.ok_or_else(|| {
            HandError::invalid(key_of(collision), "a <collision> needs a <geometry>")
        })?;
        let mut kinds = geometry.children().filter(Node::is_element);
        let g = kinds.next().ok_or_else(|| {
            HandError::invalid(key_of(geometry), "a <geometry> needs one shape element")
        })?;
        if let Some(extra) = kinds.next() {
            return Err(HandError::invalid(
                key_of(extra),
                "a <geometry> holds exactly one shape",
            ));
        }
        let geometry = match g.tag_name().name() {
            "box" => {
                let size = numbers::<3>(g, "size", attr(g, "size")?)?;
                Geometry::Box {
                    half_extents: Vector3::from(size) * 0.5,
                }
            }
            "cylinder" => Geometry::Cylinder {
                radius: number(g, "radius")?,
                half_length: 0.5 * number(g, "length")?,
            },
            "sphere" => Geometry::Sphere {
                radius: number(g, "radius")?,
            },
            "capsule" => {
                let half = 0.5 * number(g, "length")?;
                Geometry::Capsule {
                    a: Point3::new(0.0, 0.0, -half),
                    b: Point3::new(0.0, 0.0, half),
                    radius: number(g, "radius")?,
                }
            }
            "mesh" => mesh_hull(g, base)?,
            other => {
                return Err(HandError::invalid(
                    key_of(g),
                    format!("unknown geometry <{other}>"),
                ));
            }
        };
        shapes.push(Shape { pose, geometry });
    }
    Ok(shapes)
}

/// A joint as read from the URDF, before couplings are resolved.
struct UrdfJoint<'a, 'i> {
    node: Node<'a, 'i>,
    spec: JointSpec,
    /// (mimicked joint, multiplier, offset).
    mimic: Option<(String, f64, f64)>,
}

/// Reads one `<joint>`.
fn joint_of<'a, 'i>(node: Node<'a, 'i>) -> Result<UrdfJoint<'a, 'i>, HandError> {
    let key = key_of(node);
    let name = attr(node, "name")?.to_string();
    let ty = attr(node, "type")?;
    let kind = match ty {
        "revolute" | "continuous" => JointKind::Revolute,
        "prismatic" => JointKind::Prismatic,
        "fixed" => JointKind::Fixed,
        other => {
            return Err(HandError::invalid(
                key,
                format!(
                    "joint type `{other}` is not supported (revolute, continuous, prismatic, fixed)"
                ),
            ));
        }
    };
    let link_attr = |tag: &str| -> Result<String, HandError> {
        let n = only_child(node, tag)?
            .ok_or_else(|| HandError::invalid(&key, format!("missing <{tag}>")))?;
        Ok(attr(n, "link")?.to_string())
    };
    let parent = link_attr("parent")?;
    let child = link_attr("child")?;
    let origin = origin_of(node)?;
    let axis = match only_child(node, "axis")? {
        Some(a) => Vector3::from(numbers::<3>(a, "xyz", attr(a, "xyz")?)?),
        None => Vector3::x(),
    };
    let (lower, upper) = match (ty, only_child(node, "limit")?) {
        ("fixed", _) => (0.0, 0.0),
        ("continuous", _) => (f64::NEG_INFINITY, f64::INFINITY),
        (_, Some(limit)) => (
            number_or(limit, "lower", 0.0)?,
            number_or(limit, "upper", 0.0)?,
        ),
        (_, None) => {
            return Err(HandError::invalid(
                key,
                format!("a {ty} joint needs <limit>"),
            ));
        }
    };
    let mimic = match only_child(node, "mimic")? {
        Some(m) => Some((
            attr(m, "joint")?.to_string(),
            number_or(m, "multiplier", 1.0)?,
            number_or(m, "offset", 0.0)?,
        )),
        None => None,
    };
    if kind == JointKind::Fixed && mimic.is_some() {
        return Err(HandError::invalid(
            key,
            "a fixed joint cannot mimic another",
        ));
    }
    Ok(UrdfJoint {
        node,
        spec: JointSpec {
            key,
            name,
            kind,
            parent,
            child,
            origin,
            axis,
            post: Isometry3::identity(),
            lower,
            upper,
            drive: None,
        },
        mimic,
    })
}

/// Parses a URDF and an optional sidecar into a validated [`Hand`]; `<mesh>` is refused.
pub(crate) fn parse(urdf: &str, sidecar: Option<&str>) -> Result<Hand, HandError> {
    parse_with(urdf, sidecar, None)
}

/// Parses a URDF whose `<mesh>` files, if any, lie relative to `base`.
fn parse_with(urdf: &str, sidecar: Option<&str>, base: Option<&Path>) -> Result<Hand, HandError> {
    let doc = Document::parse(urdf).map_err(|e| {
        HandError::Syntax(ParseError::new(
            Location::Line(e.pos().row as usize),
            format!("URDF: {e}"),
        ))
    })?;
    let side: SidecarToml = match sidecar {
        Some(text) => from_toml(text)?,
        None => SidecarToml::default(),
    };
    let robot = doc.root_element();
    if !robot.has_tag_name("robot") {
        return Err(HandError::invalid(
            key_of(robot),
            "the root element must be <robot>",
        ));
    }

    let default_material = side
        .default_material
        .clone()
        .unwrap_or_else(|| DEFAULT_MATERIAL.to_string());
    let mut links = Vec::new();
    for node in children(robot, "link") {
        let name = attr(node, "name")?.to_string();
        let material = side
            .materials
            .get(&name)
            .cloned()
            .unwrap_or_else(|| default_material.clone());
        links.push(LinkSpec {
            key: key_of(node),
            shapes: shapes_of(node, base)?,
            name,
            material,
        });
    }
    if let Some(unknown) = side
        .materials
        .keys()
        .find(|m| !links.iter().any(|l| &&l.name == m))
    {
        return Err(HandError::invalid(
            format!("sidecar materials.{unknown}"),
            "no such link in the URDF",
        ));
    }

    let mut joints = children(robot, "joint")
        .map(joint_of)
        .collect::<Result<Vec<_>, _>>()?;

    // The palm is the root: the one link that is no joint's child.
    let roots: Vec<usize> = (0..links.len())
        .filter(|&i| {
            links
                .get(i)
                .is_some_and(|l| !joints.iter().any(|j| j.spec.child == l.name))
        })
        .collect();
    match roots.as_slice() {
        [root] => {
            let palm = links.remove(*root);
            links.insert(0, palm);
        }
        [] => {
            return Err(HandError::invalid(
                key_of(robot),
                "no root link (the joints form a cycle)",
            ));
        }
        [_, second, ..] => {
            let key = links
                .get(*second)
                .map_or_else(|| key_of(robot), |l| l.key.clone());
            return Err(HandError::invalid(
                key,
                "a second root link: every link but the palm must be a joint's child",
            ));
        }
    }

    // DoFs: the sidecar's first, then one per remaining independent moving joint.
    let mut dofs = Vec::new();
    for (i, sd) in side.dofs.iter().enumerate() {
        let key = format!("sidecar dof[{i}] '{}'", sd.name);
        let drives: Vec<(String, f64, f64)> = match &sd.joints {
            Some(list) => list
                .iter()
                .map(|d| {
                    (
                        d.joint.clone(),
                        d.ratio.unwrap_or(1.0),
                        d.offset.unwrap_or(0.0),
                    )
                })
                .collect(),
            None => vec![(sd.name.clone(), 1.0, 0.0)],
        };
        for (k, (joint, ratio, offset)) in drives.into_iter().enumerate() {
            let jkey = format!("{key}.joints[{k}]");
            let j = joints
                .iter_mut()
                .find(|j| j.spec.name == joint)
                .ok_or_else(|| HandError::invalid(&jkey, format!("no joint named '{joint}'")))?;
            if let Some((target, _, _)) = &j.mimic {
                return Err(HandError::invalid(
                    jkey,
                    format!("joint '{joint}' mimics '{target}' and follows its DoF"),
                ));
            }
            if j.spec.drive.is_some() {
                return Err(HandError::invalid(
                    jkey,
                    format!("joint '{joint}' is driven twice"),
                ));
            }
            j.spec.drive = Some((sd.name.clone(), ratio, offset));
        }
        dofs.push(DofSpec {
            key,
            name: sd.name.clone(),
            lower: sd.lower.unwrap_or(f64::NEG_INFINITY),
            upper: sd.upper.unwrap_or(f64::INFINITY),
            closing: sd.closing.into(),
            breakaway: sd.breakaway,
        });
    }
    for j in &mut joints {
        if j.spec.kind != JointKind::Fixed && j.mimic.is_none() && j.spec.drive.is_none() {
            j.spec.drive = Some((j.spec.name.clone(), 1.0, 0.0));
            dofs.push(DofSpec {
                key: j.spec.key.clone(),
                name: j.spec.name.clone(),
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                closing: super::Closing::None,
                breakaway: false,
            });
        }
    }

    // Mimic joints take the coupling of the joint they follow, composed:
    // m * (r q + o) + c = (m r) q + (m o + c).
    for i in 0..joints.len() {
        let mut drive = None;
        let mut current = i;
        let (mut scale, mut shift) = (1.0, 0.0);
        for _ in 0..=joints.len() {
            let Some(j) = joints.get(current) else { break };
            match (&j.mimic, &j.spec.drive) {
                (None, Some((dof, r, o))) => {
                    drive = Some((dof.clone(), scale * r, scale * o + shift));
                    break;
                }
                (None, None) => break,
                (Some((target, m, c)), _) => {
                    shift += scale * c;
                    scale *= m;
                    let Some(next) = joints.iter().position(|t| &t.spec.name == target) else {
                        let key = joints.get(i).map_or_else(String::new, |j| key_of(j.node));
                        return Err(HandError::invalid(
                            format!("{key} <mimic>"),
                            format!("no joint named '{target}'"),
                        ));
                    };
                    current = next;
                }
            }
        }
        let Some(j) = joints.get_mut(i) else { continue };
        if j.mimic.is_some() {
            match drive {
                Some(d) => j.spec.drive = Some(d),
                None => {
                    return Err(HandError::invalid(
                        format!("{} <mimic>", key_of(j.node)),
                        "does not lead to a moving, non-mimic joint (a cycle, or a fixed joint)",
                    ));
                }
            }
        }
    }

    let mut exclude: Vec<(String, String, String)> = joints
        .iter()
        .map(|j| {
            (
                j.spec.key.clone(),
                j.spec.parent.clone(),
                j.spec.child.clone(),
            )
        })
        .collect();
    if let Some(sc) = &side.self_collision {
        for (i, [a, b]) in sc.exclude.iter().enumerate() {
            exclude.push((
                format!("sidecar self_collision.exclude[{i}]"),
                a.clone(),
                b.clone(),
            ));
        }
    }

    assemble(HandSpec {
        name: side
            .name
            .clone()
            .unwrap_or_else(|| robot.attribute("name").unwrap_or("urdf_hand").to_string()),
        links,
        joints: joints.into_iter().map(|j| j.spec).collect(),
        dofs,
        approach: side
            .approach
            .as_ref()
            .map_or_else(Approach::default, |a| a.to_approach(UnitsToml::si())),
        exclude,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::Closing;

    /// The built-in parallel jaw, written as a URDF (metres, radians).
    const JAW_URDF: &str = r#"<?xml version="1.0"?>
<robot name="jaw">
  <link name="finger_2">
    <collision>
      <origin xyz="0.009 0 0.027"/>
      <geometry><box size="0.018 0.022 0.054"/></geometry>
    </collision>
  </link>
  <link name="palm">
    <visual><geometry><mesh filename="palm.stl"/></geometry></visual>
    <collision>
      <origin xyz="0 0 -0.033" rpy="0 0 0"/>
      <geometry><box size="0.2 0.06 0.066"/></geometry>
    </collision>
  </link>
  <link name="finger_1">
    <collision>
      <origin xyz="0.009 0 0.027"/>
      <geometry><box size="0.018 0.022 0.054"/></geometry>
    </collision>
  </link>
  <joint name="finger_1" type="prismatic">
    <parent link="palm"/>
    <child link="finger_1"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" effort="70" velocity="0.2"/>
  </joint>
  <joint name="finger_2" type="prismatic">
    <parent link="palm"/>
    <child link="finger_2"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" effort="70" velocity="0.2"/>
    <mimic joint="finger_1"/>
  </joint>
</robot>
"#;

    const JAW_SIDECAR: &str = r#"
name = "parallel_jaw"
approach = { direction = [0, 0, 1] }

[[dof]]
name = "opening"
closing = "decrease"
joints = [{ joint = "finger_1", ratio = 0.5 }]
"#;

    fn invalid(urdf: &str, sidecar: Option<&str>) -> (String, String) {
        match parse(urdf, sidecar) {
            Err(HandError::Invalid { key, message }) => (key, message),
            other => panic!("expected Invalid, got {other:?}"),
        }
    }

    #[test]
    fn urdf_parallel_jaw_matches_the_builtin() {
        let urdf = parse(JAW_URDF, Some(JAW_SIDECAR)).unwrap();
        let builtin = Hand::parallel_jaw().unwrap();
        assert_eq!(urdf.name(), "parallel_jaw");
        assert_eq!(urdf.links()[0].name, "palm", "the root becomes link 0");
        assert_eq!(urdf.dofs().len(), 1);
        let d = &urdf.dofs()[0];
        assert_eq!((d.name.as_str(), d.closing), ("opening", Closing::Decrease));
        assert!(d.lower == 0.0 && (d.upper - 0.08).abs() < 1e-15);
        assert!(urdf.links().iter().all(|l| l.material == DEFAULT_MATERIAL));
        for w in [0.0, 0.013, 0.05, 0.08, 0.2] {
            let (a, b) = (urdf.forward(&[w]).unwrap(), builtin.forward(&[w]).unwrap());
            for lp in &a {
                let name = &urdf.links()[lp.link].name;
                let other = &b[builtin.link_index(name).unwrap()];
                let dp = (lp.pose.translation.vector - other.pose.translation.vector).norm();
                assert!(
                    dp < 1e-12 && lp.pose.rotation.angle_to(&other.pose.rotation) < 1e-12,
                    "{name} at {w}"
                );
                // Same collision boxes in the palm frame.
                let li = &urdf.links()[lp.link];
                let lj = &builtin.links()[other.link];
                let (ba, bb) = (li.shapes[0].aabb(&lp.pose), lj.shapes[0].aabb(&other.pose));
                assert!(
                    (ba.0 - bb.0).norm() < 1e-12 && (ba.1 - bb.1).norm() < 1e-12,
                    "{name}"
                );
            }
        }
        // Adjacent links (palm-finger) are excluded, the fingers collide with each other.
        let (f1, f2) = (
            urdf.link_index("finger_1").unwrap(),
            urdf.link_index("finger_2").unwrap(),
        );
        assert!(!urdf.collision_enabled(0, f1) && !urdf.collision_enabled(0, f2));
        assert!(urdf.collision_enabled(f1, f2));
    }

    /// A two-joint finger: a continuous root joint and a mimic joint with multiplier and offset.
    const FINGER: &str = r#"<robot name="finger">
  <link name="base"><collision><geometry><cylinder radius="0.02" length="0.01"/></geometry></collision></link>
  <link name="prox"><collision><origin xyz="0.025 0 0"/><geometry><capsule radius="0.008" length="0.05"/></geometry></collision></link>
  <link name="dist"><collision><geometry><sphere radius="0.01"/></geometry></collision></link>
  <link name="pad"/>
  <joint name="j1" type="continuous">
    <parent link="base"/><child link="prox"/><axis xyz="0 0 2"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="prox"/><child link="dist"/>
    <origin xyz="0.05 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="2"/>
    <mimic joint="j1" multiplier="0.5" offset="0.25"/>
  </joint>
  <joint name="fix" type="fixed">
    <parent link="dist"/><child link="pad"/><origin xyz="0.01 0 0"/>
  </joint>
</robot>"#;

    #[test]
    fn mimic_couplings_and_continuous_joints() {
        // The continuous joint alone has no finite range...
        let free = FINGER.replace(r#"<mimic joint="j1" multiplier="0.5" offset="0.25"/>"#, "");
        let (k, m) = invalid(&free, None);
        assert!(
            k.contains("<joint name=\"j1\">") && m.contains("finite"),
            "{k}: {m}"
        );
        // ...but the mimic's limits bound it: 0.5 q + 0.25 in [-1, 2] gives q in [-2.5, 3.5].
        let bare = parse(FINGER, None).unwrap();
        assert_eq!((bare.dofs()[0].lower, bare.dofs()[0].upper), (-2.5, 3.5));
        let side = "default_material = \"rubber\"\nmaterials = { pad = \"metal\" }\n\
                    [[dof]]\nname = \"j1\"\nclosing = \"increase\"\nbreakaway = true\nlower = -0.5\nupper = 3\n";
        let hand = parse(FINGER, Some(side)).unwrap();
        assert_eq!(hand.name(), "finger");
        let d = &hand.dofs()[0];
        // j2 = 0.5 q + 0.25 within [-1, 2] allows q <= 3.5; the sidecar's 3 is tighter.
        assert_eq!((d.lower, d.upper, d.breakaway), (-0.5, 3.0, true));
        assert_eq!(d.joints.len(), 2);
        let materials: Vec<_> = hand.links().iter().map(|l| l.material.as_str()).collect();
        assert_eq!(materials, ["rubber", "rubber", "rubber", "metal"]);
        for q in [-0.5, 0.0, 1.0, 2.9] {
            let joints = hand.joint_values(&[q]).unwrap();
            assert_eq!(joints[1], 0.5 * q + 0.25);
            let poses = hand.forward(&[q]).unwrap();
            // The pad sits 0.05 along the proximal direction, then 0.01 along the distal one.
            let (a, b) = (q, q + 0.5 * q + 0.25);
            let want = Vector3::new(
                0.05 * a.cos() + 0.01 * b.cos(),
                0.05 * a.sin() + 0.01 * b.sin(),
                0.0,
            );
            assert!(
                (poses[3].pose.translation.vector - want).norm() < 1e-12,
                "q {q}"
            );
        }
        match &hand.links()[1].shapes[0].geometry {
            Geometry::Capsule { a, b, radius } => {
                assert_eq!((a.z, b.z, *radius), (-0.025, 0.025, 0.008));
            }
            g => panic!("{g:?}"),
        }
    }

    #[test]
    fn urdf_errors_name_the_element() {
        let mesh = JAW_URDF.replace(
            r#"<box size="0.2 0.06 0.066"/>"#,
            r#"<mesh filename="palm.stl"/>"#,
        );
        let (k, m) = invalid(&mesh, None);
        assert!(k.starts_with("<mesh>") && k.contains("line 13"), "{k}");
        assert!(m.contains("mesh"), "{m}");

        let no_limit = JAW_URDF.replacen(
            r#"<limit lower="0" upper="0.04" effort="70" velocity="0.2"/>"#,
            "",
            1,
        );
        let (k, m) = invalid(&no_limit, None);
        assert!(k.contains("<joint name=\"finger_1\">"), "{k}");
        assert!(m.contains("<limit>"), "{m}");

        let floating = JAW_URDF.replace(
            r#"name="finger_1" type="prismatic""#,
            r#"name="finger_1" type="floating""#,
        );
        assert!(invalid(&floating, None).1.contains("floating"));

        let bad_num = JAW_URDF.replace(r#"size="0.2 0.06 0.066""#, r#"size="0.2 0.06""#);
        let (k, m) = invalid(&bad_num, None);
        assert!(k.starts_with("<box>") && m.contains("size"), "{k}: {m}");

        let ghost = JAW_URDF.replace(r#"<mimic joint="finger_1"/>"#, r#"<mimic joint="thumb"/>"#);
        let (k, m) = invalid(&ghost, None);
        assert!(k.contains("finger_2") && m.contains("thumb"), "{k}: {m}");

        let cycle = FINGER.replace("<parent link=\"base\"/><child link=\"prox\"/><axis xyz=\"0 0 2\"/>",
            "<parent link=\"base\"/><child link=\"prox\"/><axis xyz=\"0 0 2\"/><mimic joint=\"j2\"/>");
        let (k, m) = invalid(&cycle, None);
        assert!(k.contains("<mimic>") && m.contains("cycle"), "{k}: {m}");

        let two_roots = JAW_URDF.replace(
            "<robot name=\"jaw\">",
            "<robot name=\"jaw\"><link name=\"extra\"/>",
        );
        let (k, m) = invalid(&two_roots, None);
        assert!(k.contains("extra") || k.contains("palm"), "{k}: {m}");

        let zero_axis = JAW_URDF.replacen(r#"<axis xyz="1 0 0"/>"#, r#"<axis xyz="0 0 0"/>"#, 1);
        assert!(invalid(&zero_axis, None).0.ends_with(".axis"));

        match parse("<robot><link name=\"a\"></robot>", None) {
            Err(HandError::Syntax(e)) => assert_eq!(e.location, Location::Line(1), "{e}"),
            other => panic!("{other:?}"),
        }
        assert!(invalid("<hand/>", None).1.contains("<robot>"));
    }

    #[test]
    fn sidecar_errors_name_the_key() {
        match parse(JAW_URDF, Some("nmae = \"x\"\n")) {
            Err(HandError::Syntax(e)) => assert!(e.message.contains("nmae"), "{e}"),
            other => panic!("{other:?}"),
        }
        let (k, _) = invalid(JAW_URDF, Some("materials = { thumb = \"wood\" }\n"));
        assert_eq!(k, "sidecar materials.thumb");
        let claims_mimic =
            "[[dof]]\nname = \"w\"\nclosing = \"none\"\njoints = [{ joint = \"finger_2\" }]\n";
        let (k, m) = invalid(JAW_URDF, Some(claims_mimic));
        assert_eq!(k, "sidecar dof[0] 'w'.joints[0]");
        assert!(m.contains("mimics"), "{m}");
        let unknown =
            "[[dof]]\nname = \"w\"\nclosing = \"none\"\njoints = [{ joint = \"nope\" }]\n";
        assert!(invalid(JAW_URDF, Some(unknown)).1.contains("nope"));
        let twice = "[[dof]]\nname = \"a\"\nclosing = \"none\"\njoints = [{ joint = \"finger_1\" }]\n\
                     [[dof]]\nname = \"b\"\nclosing = \"none\"\njoints = [{ joint = \"finger_1\" }]\n";
        assert_eq!(
            invalid(JAW_URDF, Some(twice)).0,
            "sidecar dof[1] 'b'.joints[0]"
        );
        let excl = "[self_collision]\nexclude = [[\"finger_1\", \"finger_3\"]]\n";
        assert_eq!(
            invalid(JAW_URDF, Some(excl)).0,
            "sidecar self_collision.exclude[0]"
        );
    }

    #[test]
    fn urdf_without_sidecar_gets_one_dof_per_joint() {
        let hand = parse(JAW_URDF, None).unwrap();
        assert_eq!(hand.name(), "jaw");
        let names: Vec<_> = hand.dofs().iter().map(|d| d.name.as_str()).collect();
        assert_eq!(names, ["finger_1"]);
        assert_eq!(hand.dofs()[0].closing, Closing::None);
        assert!((hand.dofs()[0].upper - 0.04).abs() < 1e-15);
        assert_eq!(*hand.approach(), Approach::default());
    }

    /// A fresh, empty folder for one test's files.
    fn temp_dir(test: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("tg-urdf-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("meshes")).unwrap();
        dir
    }

    /// The jaw finger box (18 x 22 x 54 mm, its base at z = 0) as an OFF file in
    /// millimetres; the +x face is split into a fan around a centre vertex, so the mesh
    /// has one vertex that is not a hull vertex.
    const FINGER_OFF_MM: &str = "OFF
9 9 0
0 -11 0
18 -11 0
0 11 0
18 11 0
0 -11 54
18 -11 54
0 11 54
18 11 54
18 0 27
4 0 2 3 1
4 4 5 7 6
4 0 1 5 4
4 2 6 7 3
4 0 4 6 2
3 1 3 8
3 3 7 8
3 7 5 8
3 5 1 8
";

    /// [`JAW_URDF`] with finger_2's box replaced by a mesh file, written into `dir`.
    fn write_mesh_jaw(dir: &Path, filename: &str) -> PathBuf {
        std::fs::write(dir.join("meshes/finger.off"), FINGER_OFF_MM).unwrap();
        let urdf = JAW_URDF.replacen(
            r#"<origin xyz="0.009 0 0.027"/>
      <geometry><box size="0.018 0.022 0.054"/></geometry>"#,
            &format!(
                r#"<geometry><mesh filename="{filename}" scale="0.001 0.001 0.001"/></geometry>"#
            ),
            1,
        );
        assert_ne!(urdf, JAW_URDF);
        let path = dir.join("jaw.urdf");
        std::fs::write(&path, urdf).unwrap();
        path
    }

    #[test]
    fn mesh_collision_becomes_the_hull_of_the_scaled_file() {
        let dir = temp_dir("hull");
        for filename in ["package://jaw_pkg/meshes/finger.off", "meshes/finger.off"] {
            let hand =
                Hand::from_urdf_file(&write_mesh_jaw(&dir, filename), Some(JAW_SIDECAR)).unwrap();
            let f2 = &hand.links()[hand.link_index("finger_2").unwrap()];
            let Geometry::ConvexHull { points } = &f2.shapes[0].geometry else {
                panic!("{:?}", f2.shapes[0].geometry);
            };
            // The face-centre vertex is inside the hull's face: only the 8 corners stay.
            assert_eq!(points.len(), 8, "{points:?}");
            for p in points {
                assert!(
                    (p.x.abs() < 1e-12 || (p.x - 0.018).abs() < 1e-12)
                        && (p.y.abs() - 0.011).abs() < 1e-12
                        && (p.z.abs() < 1e-12 || (p.z - 0.054).abs() < 1e-12),
                    "{p:?}"
                );
            }
            // Same box, in the palm frame, as the built-in's finger_2.
            let builtin = Hand::parallel_jaw().unwrap();
            let (a, b) = (
                hand.forward(&[0.05]).unwrap(),
                builtin.forward(&[0.05]).unwrap(),
            );
            let li = hand.link_index("finger_2").unwrap();
            let lj = builtin.link_index("finger_2").unwrap();
            let (ba, bb) = (
                f2.shapes[0].aabb(&a[li].pose),
                builtin.links()[lj].shapes[0].aabb(&b[lj].pose),
            );
            assert!((ba.0 - bb.0).norm() < 1e-9 && (ba.1 - bb.1).norm() < 1e-9);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_urdf_with_a_mesh_finger_grasps_a_box() {
        use crate::grasp::{GraspConfig, GraspObject, GraspSim, GraspStatus};
        use crate::mesh::TriMesh;
        use crate::sample::Pose;

        let dir = temp_dir("grasp");
        let path = write_mesh_jaw(&dir, "package://jaw_pkg/meshes/finger.off");
        let hand = Hand::from_urdf_file(&path, Some(JAW_SIDECAR)).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        let (f1, f2) = (
            hand.link_index("finger_1").unwrap(),
            hand.link_index("finger_2").unwrap(),
        );
        let sim = GraspSim::new(hand, GraspConfig::default()).unwrap();
        // A 40 x 30 x 60 mm box, 30 mm ahead of the palm face.
        let (lo, hi) = ([-0.02, -0.015, 0.03], [0.02, 0.015, 0.09]);
        let v = |i: usize| {
            Point3::new(
                if i & 1 == 0 { lo[0] } else { hi[0] },
                if i & 2 == 0 { lo[1] } else { hi[1] },
                if i & 4 == 0 { lo[2] } else { hi[2] },
            )
        };
        let mut triangles = Vec::new();
        for q in [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ] {
            triangles.push([q[0], q[1], q[2]]);
            triangles.push([q[0], q[2], q[3]]);
        }
        let mesh = TriMesh {
            vertices: (0..8).map(v).collect(),
            triangles,
        };
        let object = GraspObject::new(&mesh).unwrap();
        let pose = Pose {
            position: Point3::origin(),
            orientation: UnitQuaternion::identity(),
        };
        let out = sim.simulate_at(&object, &pose, &[0.08]).unwrap();
        assert_eq!(out.status, GraspStatus::Ok);
        assert!(
            (out.dofs[0] - 0.04).abs() < 0.5e-3,
            "opening {}",
            out.dofs[0]
        );
        for (link, side) in [(f1, 1.0), (f2, -1.0)] {
            let cs: Vec<_> = out.contacts.iter().filter(|c| c.link == link).collect();
            assert!(!cs.is_empty(), "no contact on link {link}: {out:?}");
            for c in cs {
                assert!((c.point.x - side * 0.02).abs() < 0.5e-3, "{c:?}");
                assert!(c.normal.x * -side > 0.999, "{c:?}");
            }
        }
    }

    #[test]
    fn mesh_errors_name_the_element_and_the_file() {
        let dir = temp_dir("errors");
        let path = write_mesh_jaw(&dir, "meshes/missing.off");
        let err = Hand::from_urdf_file(&path, None).unwrap_err();
        let HandError::Invalid { key, message } = &err else {
            panic!("{err:?}")
        };
        assert!(key.starts_with("<mesh>"), "{key}");
        assert!(message.contains("meshes/missing.off"), "{message}");

        // A flat mesh has no hull.
        std::fs::write(
            dir.join("meshes/flat.off"),
            "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
        )
        .unwrap();
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("missing.off", "flat.off");
        std::fs::write(&path, text).unwrap();
        let (k, m) = match Hand::from_urdf_file(&path, None) {
            Err(HandError::Invalid { key, message }) => (key, message),
            other => panic!("{other:?}"),
        };
        assert!(
            k.starts_with("<mesh>") && m.contains("flat.off") && m.contains("volume"),
            "{k}: {m}"
        );

        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace(r#"scale="0.001 0.001 0.001""#, r#"scale="0.001 -1 1""#);
        std::fs::write(&path, text).unwrap();
        let (_, m) = invalid_file(&path);
        assert!(m.contains("positive"), "{m}");

        // The inline reader refuses meshes and says which call reads them.
        let (k, m) = invalid(&std::fs::read_to_string(&path).unwrap(), None);
        assert!(
            k.starts_with("<mesh>") && m.contains("from_urdf_file"),
            "{k}: {m}"
        );

        let gone = Hand::from_urdf_file(&dir.join("nope.urdf"), None).unwrap_err();
        assert!(gone.to_string().contains("nope.urdf"), "{gone}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn invalid_file(path: &Path) -> (String, String) {
        match Hand::from_urdf_file(path, None) {
            Err(HandError::Invalid { key, message }) => (key, message),
            other => panic!("expected Invalid, got {other:?}"),
        }
    }
}

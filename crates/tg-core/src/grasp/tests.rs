//! Tests of the grasp policy on analytic meshes built here.

use super::*;
use crate::hand::Hand;
use crate::sample::PregraspMapper;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use std::f64::consts::PI;

const MM: f64 = 1e-3;
const TAU: f64 = DEFAULT_CONTACT_THRESHOLD;

// ------------------------------------------------------------------ meshes

/// An axis-aligned box from `lo` to `hi`, wound outward.
fn cuboid(lo: [f64; 3], hi: [f64; 3]) -> TriMesh {
    let v = |i: usize| {
        Point3::new(
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        )
    };
    let quads: [[u32; 4]; 6] = [
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
    ];
    let mut triangles = Vec::new();
    for q in quads {
        triangles.push([q[0], q[1], q[2]]);
        triangles.push([q[0], q[2], q[3]]);
    }
    TriMesh {
        vertices: (0..8).map(v).collect(),
        triangles,
    }
}

/// A closed cylinder of radius `r` along z from `z0` to `z1` about (cx, cy), `n` segments
/// with a vertex column at azimuth 0.
fn z_cylinder(cx: f64, cy: f64, r: f64, z0: f64, z1: f64, n: u32) -> TriMesh {
    let mut vertices = Vec::new();
    for z in [z0, z1] {
        for k in 0..n {
            let ph = 2.0 * PI * f64::from(k) / f64::from(n);
            vertices.push(Point3::new(cx + r * ph.cos(), cy + r * ph.sin(), z));
        }
    }
    vertices.push(Point3::new(cx, cy, z0));
    vertices.push(Point3::new(cx, cy, z1));
    let (bc, tc) = (2 * n, 2 * n + 1);
    let mut triangles = Vec::new();
    for k in 0..n {
        let k1 = (k + 1) % n;
        triangles.push([k, k1, n + k1]);
        triangles.push([k, n + k1, n + k]);
        triangles.push([bc, k1, k]);
        triangles.push([tc, n + k, n + k1]);
    }
    TriMesh {
        vertices,
        triangles,
    }
}

/// The mesh with every vertex moved by `f` (which must keep orientation).
fn mapped(mut m: TriMesh, f: impl Fn(Point3<f64>) -> Point3<f64>) -> TriMesh {
    for v in &mut m.vertices {
        *v = f(*v);
    }
    m
}

/// Two meshes as one.
fn union(a: TriMesh, b: &TriMesh) -> TriMesh {
    let mut m = a;
    let off = m.vertices.len() as u32;
    m.vertices.extend(b.vertices.iter().copied());
    m.triangles
        .extend(b.triangles.iter().map(|t| t.map(|i| i + off)));
    m
}

fn mm(p: [f64; 3]) -> [f64; 3] {
    p.map(|c| c * MM)
}

// ------------------------------------------------------------------ helpers

fn barrett() -> GraspSim {
    GraspSim::new(Hand::barrett_bh8_280().unwrap(), GraspConfig::default()).unwrap()
}

fn jaw() -> GraspSim {
    GraspSim::new(Hand::parallel_jaw().unwrap(), GraspConfig::default()).unwrap()
}

/// The palm at the origin of the object frame, approach +z (palm frame = object frame).
fn at_origin() -> Pose {
    Pose {
        position: Point3::origin(),
        orientation: UnitQuaternion::identity(),
    }
}

/// Runs the policy from the origin pose with this posture.
fn grasp(sim: &GraspSim, mesh: &TriMesh, posture: &[f64]) -> GraspOutcome {
    let object = GraspObject::new(mesh).unwrap();
    sim.simulate_at(&object, &at_origin(), posture).unwrap()
}

fn link(sim: &GraspSim, name: &str) -> usize {
    sim.hand().link_index(name).unwrap()
}

fn joint(sim: &GraspSim, name: &str) -> usize {
    sim.hand().joint_index(name).unwrap()
}

fn on_link(out: &GraspOutcome, l: usize) -> Vec<&Contact> {
    out.contacts.iter().filter(|c| c.link == l).collect()
}

fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.normalize()
        .dot(&b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// The deepest penetration of any link into the object at the outcome's poses (m, >= 0).
fn max_penetration(sim: &GraspSim, mesh: &TriMesh, out: &GraspOutcome) -> f64 {
    let object = GraspObject::new(mesh).unwrap();
    let mut worst = 0.0f64;
    for (l, shapes) in sim.shapes.iter().enumerate() {
        for s in shapes {
            let overlapping = parry::overlaps(&out.link_poses[l], s, &object.shape).unwrap();
            if let Some((_, _, _, d)) =
                parry::witness_object(&out.link_poses[l], s, &object.shape, TAU).unwrap()
            {
                worst = worst.max(-d);
            } else {
                assert!(!overlapping, "link {l} overlaps but has no witness");
            }
        }
    }
    worst
}

/// Checks the basic invariants every grasp must satisfy.
fn check_common(sim: &GraspSim, mesh: &TriMesh, out: &GraspOutcome) {
    let pen = max_penetration(sim, mesh, out);
    assert!(pen <= TAU, "a link penetrates {:.4} mm", pen / MM);
    for c in &out.contacts {
        assert!(c.separation < TAU, "{c:?}");
        assert!(c.separation > -TAU, "{c:?}");
        assert!((c.point - c.hand_point).norm() < TAU + 1e-9, "{c:?}");
        assert!((c.normal.norm() - 1.0).abs() < 1e-9);
        assert!(c.triangle < mesh.triangles.len());
        let material = &sim.hand().links()[c.link].material;
        let want = crate::grasp::FrictionTable::graspit().lookup(material, "plastic");
        assert_eq!(Some(c.mu), want.ok(), "{material} on plastic");
    }
    assert_eq!(out.link_poses.len(), sim.hand().links().len());
    let palm = Isometry3::from_parts(
        out.palm_pose.position.coords.into(),
        out.palm_pose.orientation,
    );
    assert!((out.link_poses[0].translation.vector - palm.translation.vector).norm() < 1e-12);
}

/// Checks contacts on a curved surface (`outward(p)`: the vector from the centre or axis
/// to `p`, of length `r` on the surface). Per link, the closest contact has the radial
/// normal within 1 degree; the others lie in the threshold band around it, where a flat
/// face's normal is tilted from the local radial by asin(offset / r).
fn check_curved(out: &GraspOutcome, r: f64, outward: impl Fn(&Point3<f64>) -> Vector3<f64>) {
    let mut links: Vec<usize> = out.contacts.iter().map(|c| c.link).collect();
    links.dedup();
    for l in links {
        let cs = on_link(out, l);
        let c0 = cs
            .iter()
            .min_by(|a, b| a.separation.total_cmp(&b.separation))
            .unwrap();
        for c in &cs {
            let radial = outward(&c.point);
            assert!(
                (radial.norm() - r).abs() < 0.5 * MM,
                "off the surface: {c:?}"
            );
            let offset = (c.point - c0.point).norm();
            let bound = 1.0 + (offset / r).min(1.0).asin().to_degrees();
            assert!(
                angle_deg(&c.normal, &(-radial)) < bound,
                "{c:?} (closest {c0:?})"
            );
        }
    }
}

/// The inner top edge of a Barrett knuckle at spread 0: (|x| of the inner face, top z).
fn knuckle_inner_top(sim: &GraspSim, name: &str) -> (f64, f64) {
    let hand = sim.hand();
    let poses = hand.forward(&[0.0; 4]).unwrap();
    let l = link(sim, name);
    let (lo, hi) = hand.links()[l].shapes[0].aabb(&poses[l].pose);
    (lo.x.abs().min(hi.x.abs()), hi.z)
}

// ------------------------------------------------------------------ conversions

#[test]
fn pose_conversion_round_trips() {
    let iso = Isometry3::new(Vector3::new(0.1, -2.0, 3.5), Vector3::new(0.3, -1.2, 2.0));
    let back = parry::to_iso(&parry::to_pose(&iso));
    assert!((back.translation.vector - iso.translation.vector).norm() < 1e-15);
    assert!(back.rotation.angle_to(&iso.rotation) < 1e-12);
    let p = Point3::new(0.4, 0.5, -0.6);
    let q = parry::to_pose(&iso) * parry::to_vec(&p.coords);
    let want = iso * p;
    assert!((Vector3::new(q.x, q.y, q.z) - want.coords).norm() < 1e-14);
}

// ------------------------------------------------------------------ parallel jaw

#[test]
fn parallel_jaw_squeezes_a_box_with_flat_patches_on_both_faces() {
    // Box 40 (x) x 30 (y) x 60 (z) mm, 30 mm ahead of the palm face.
    let mesh = cuboid(mm([-20.0, -15.0, 30.0]), mm([20.0, 15.0, 90.0]));
    let sim = jaw();
    let out = grasp(&sim, &mesh, &[0.08]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    // The palm face stops at the box bottom, a quarter threshold short.
    assert!(
        (out.approach_travel - 30.0 * MM).abs() < TAU,
        "{}",
        out.approach_travel
    );
    // The opening closes to the box width.
    assert!(
        (out.dofs[0] - 40.0 * MM).abs() < 0.5 * MM && out.dofs[0] > 40.0 * MM,
        "opening {}",
        out.dofs[0]
    );
    let z_face = 30.0 * MM;
    for (name, side) in [("finger_1", 1.0), ("finger_2", -1.0)] {
        let cs = on_link(&out, link(&sim, name));
        assert!(cs.len() >= 4, "{name}: {} contacts", cs.len());
        let (mut ylo, mut yhi, mut zlo, mut zhi) = (1.0f64, -1.0f64, 1.0f64, -1.0f64);
        for c in &cs {
            assert!((c.point.x - side * 20.0 * MM).abs() < 0.5 * MM, "{c:?}");
            assert!(
                angle_deg(&c.normal, &Vector3::new(-side, 0.0, 0.0)) < 1.0,
                "{c:?}"
            );
            // Within the pad (22 wide, 54 long from the palm face) and the box face.
            assert!(c.point.y.abs() <= 11.0 * MM + 1e-9, "{c:?}");
            assert!(c.point.z >= z_face - 1e-9 && c.point.z <= z_face + 54.0 * MM + TAU);
            ylo = ylo.min(c.point.y);
            yhi = yhi.max(c.point.y);
            zlo = zlo.min(c.point.z);
            zhi = zhi.max(c.point.z);
        }
        // The patch spans the whole pad-face overlap: y +-11 mm, z from the face to the pad end.
        assert!(
            (yhi - ylo - 22.0 * MM).abs() < 0.5 * MM,
            "{name}: y {ylo}..{yhi}"
        );
        assert!((zlo - z_face).abs() < 0.5 * MM && (zhi - (z_face + 54.0 * MM)).abs() < 0.5 * MM);
    }
    // The palm face lies on the box's bottom face: its four corners are contacts.
    let palm = on_link(&out, 0);
    for corner in [[-20.0, -15.0], [-20.0, 15.0], [20.0, -15.0], [20.0, 15.0]] {
        let want = Point3::new(corner[0] * MM, corner[1] * MM, z_face);
        assert!(
            palm.iter().any(|c| (c.point - want).norm() < 0.5 * MM),
            "corner {corner:?} missing from {palm:?}"
        );
    }
    for c in &palm {
        assert!(angle_deg(&c.normal, &Vector3::z()) < 1.0);
        assert!((c.point.z - z_face).abs() < 0.5 * MM);
    }
}

#[test]
fn parallel_jaw_gets_a_line_contact_on_a_cylinder() {
    // Cylinder along the approach, radius 15 mm, 128 segments (a vertex column at x = +-r).
    let r = 15.0 * MM;
    let mesh = z_cylinder(0.0, 0.0, r, 30.0 * MM, 90.0 * MM, 128);
    let sim = jaw();
    let out = grasp(&sim, &mesh, &[0.08]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    assert!(
        (out.dofs[0] - 2.0 * r).abs() < 0.5 * MM,
        "opening {}",
        out.dofs[0]
    );
    // Points within the threshold band of a polygonal cylinder lie within sqrt(2 r tau) of the line.
    let band = (2.0 * r * TAU).sqrt() + 0.5 * MM;
    for (name, side) in [("finger_1", 1.0), ("finger_2", -1.0)] {
        let cs = on_link(&out, link(&sim, name));
        assert!(cs.len() >= 2, "{name}: {cs:?}");
        for c in &cs {
            assert!((c.point.x - side * r).abs() < 0.5 * MM, "{c:?}");
            assert!(c.point.y.abs() < band, "{c:?}");
            assert!(
                angle_deg(&c.normal, &Vector3::new(-side, 0.0, 0.0)) < 1.0,
                "{c:?}"
            );
        }
        // The line runs from the palm face to the pad's end.
        let zlo = cs.iter().map(|c| c.point.z).fold(1.0, f64::min);
        let zhi = cs.iter().map(|c| c.point.z).fold(-1.0, f64::max);
        assert!((zlo - 30.0 * MM).abs() < 0.5 * MM && (zhi - 84.0 * MM).abs() < 0.5 * MM);
        // The exact line (y = 0) is among the contacts.
        assert!(cs.iter().any(|c| c.point.y.abs() < 0.5 * MM));
    }
}

#[test]
fn parallel_jaw_touches_a_sphere_at_its_equator_and_pole() {
    let r = 25.0 * MM;
    let centre = [0.0, 0.0, 60.0 * MM];
    let mesh = uv_sphere(centre, r, 64, 32);
    let sim = jaw();
    let out = grasp(&sim, &mesh, &[0.08]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    let c = Point3::from(centre);
    // First contact: the palm face at the sphere's near pole.
    assert!((out.approach_travel - (c.z - r)).abs() < TAU);
    let palm = on_link(&out, 0);
    assert_eq!(palm.len(), 1, "{palm:?}");
    assert!((palm[0].point - Point3::new(0.0, 0.0, c.z - r)).norm() < 0.5 * MM);
    assert!(angle_deg(&palm[0].normal, &Vector3::z()) < 1.0);
    // Then one contact per pad at the equator, normal towards the centre.
    for (name, side) in [("finger_1", 1.0), ("finger_2", -1.0)] {
        let cs = on_link(&out, link(&sim, name));
        assert_eq!(cs.len(), 1, "{name}: {cs:?}");
        let want = Point3::new(side * r, 0.0, c.z);
        assert!((cs[0].point - want).norm() < 0.5 * MM, "{:?}", cs[0]);
        assert!(angle_deg(&cs[0].normal, &(c - cs[0].point)) < 1.0);
    }
}

#[test]
fn parallel_jaw_closes_on_a_one_millimetre_blade_without_passing_it() {
    // A blade 1 mm thick (x), 200 mm long (y), standing 40 mm ahead: the palm meets its edge.
    let mesh = cuboid(mm([-0.5, -100.0, 40.0]), mm([0.5, 100.0, 120.0]));
    let sim = jaw();
    let out = grasp(&sim, &mesh, &[0.08]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    assert!((out.approach_travel - 40.0 * MM).abs() < TAU);
    assert!(
        out.dofs[0] >= 1.0 * MM && out.dofs[0] < 1.0 * MM + TAU,
        "opening {}",
        out.dofs[0]
    );
    for (name, side) in [("finger_1", 1.0), ("finger_2", -1.0)] {
        let cs = on_link(&out, link(&sim, name));
        assert!(cs.len() >= 4, "{name}: {cs:?}");
        for c in cs {
            assert!((c.point.x - side * 0.5 * MM).abs() < 0.05 * MM);
            assert!(angle_deg(&c.normal, &Vector3::new(-side, 0.0, 0.0)) < 1.0);
        }
    }
}

// ------------------------------------------------------------------ Barrett

#[test]
fn barrett_sphere_first_touches_the_knuckles_then_wraps() {
    let r = 40.0 * MM;
    let centre = Point3::new(0.0, 0.0, 100.0 * MM);
    let mesh = uv_sphere([centre.x, centre.y, centre.z], r, 360, 180);
    let sim = barrett();
    let out = grasp(&sim, &mesh, &[0.0; 4]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    // By hand: the sphere meets the knuckles' inner top edges (x_in, z_top) when its centre
    // is z_top + sqrt(r^2 - x_in^2) above the palm face; the knuckles stand proud of the face.
    let (x1, z1) = knuckle_inner_top(&sim, "f1_knuckle");
    let (x2, z2) = knuckle_inner_top(&sim, "f2_knuckle");
    assert!((x1 - x2).abs() < 1e-9 && (z1 - z2).abs() < 1e-9);
    let height = z1 + (r * r - x1 * x1).sqrt();
    let travel = centre.z - height;
    assert!(
        (out.approach_travel - travel).abs() < 0.5 * MM,
        "{} vs {travel}",
        out.approach_travel
    );
    for (name, side) in [("f1_knuckle", 1.0), ("f2_knuckle", -1.0)] {
        let cs = on_link(&out, link(&sim, name));
        let closest = cs
            .iter()
            .min_by(|a, b| a.separation.total_cmp(&b.separation))
            .unwrap();
        let want = Point3::new(side * x1, 0.0, z1 + travel);
        assert!(
            (closest.point - want).norm() < 0.5 * MM,
            "{name}: {closest:?} vs {want:?}"
        );
        assert!(angle_deg(&closest.normal, &(centre - want)) < 1.0);
        // The rest of the threshold band along the edge (a gap of tau at sqrt(2 r tau)).
        for c in cs {
            assert!(
                (c.point - want).norm() < (2.0 * r * TAU).sqrt() + 0.5 * MM,
                "{c:?}"
            );
        }
    }
    // Every contact lies on the sphere with the radial normal, and every finger touches it.
    check_curved(&out, r, |p| p - centre);
    for f in ["f1", "f2", "f3"] {
        let touching = out.contacts.iter().any(|c| {
            let name = &sim.hand().links()[c.link].name;
            name.starts_with(f) && !name.ends_with("knuckle")
        });
        assert!(touching, "finger {f} does not touch: {:?}", out.dofs);
    }
    // Every finger stopped before its limit.
    for d in 1..4 {
        assert!(
            out.dofs[d] < sim.hand().dofs()[d].upper - 1e-3,
            "{:?}",
            out.dofs
        );
    }
}

#[test]
fn barrett_cylinder_contacts_lie_on_its_surface_with_radial_normals() {
    // Cylinder along the palm x axis (across the fingers' closing planes).
    let r = 35.0 * MM;
    let h = 90.0 * MM;
    let z_cyl = z_cylinder(0.0, 0.0, r, -100.0 * MM, 100.0 * MM, 360);
    // Turn its axis from z onto x (a proper rotation keeps the winding outward).
    let mesh = mapped(z_cyl, |p| Point3::new(p.z, p.y, -p.x + h));
    let sim = barrett();
    let out = grasp(&sim, &mesh, &[0.0; 4]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    // By hand: the cylinder's lowest line meets the knuckles' top faces.
    let (x_in, z_top) = knuckle_inner_top(&sim, "f1_knuckle");
    let travel = h - r - z_top;
    assert!((out.approach_travel - travel).abs() < 0.5 * MM);
    for (name, side) in [("f1_knuckle", 1.0), ("f2_knuckle", -1.0)] {
        let cs = on_link(&out, link(&sim, name));
        assert!(cs.len() >= 2, "{name}: {cs:?}");
        // A line contact along x across the knuckle top, at y = 0 of the cylinder's bottom.
        let xs: Vec<f64> = cs.iter().map(|c| c.point.x * side).collect();
        let lo = xs.iter().copied().fold(1.0, f64::min);
        assert!((lo - x_in).abs() < 0.5 * MM, "{name}: inner end {lo}");
        for c in &cs {
            assert!(c.point.y.abs() < (2.0 * r * TAU).sqrt() + 0.5 * MM);
            assert!((c.point.z - (z_top + travel)).abs() < 0.5 * MM);
        }
    }
    check_curved(&out, r, |p| Vector3::new(0.0, p.y, p.z - h));
    for f in ["f1_", "f2_", "f3_"] {
        assert!(
            out.contacts.iter().any(|c| {
                let n = &sim.hand().links()[c.link].name;
                n.starts_with(f) && !n.ends_with("knuckle")
            }),
            "finger {f} does not touch"
        );
    }
}

#[test]
fn barrett_box_contacts_lie_on_faces_with_face_normals() {
    let half = 30.0 * MM;
    let z0 = 60.0 * MM;
    let mesh = cuboid([-half, -half, z0], [half, half, z0 + 2.0 * half]);
    let sim = barrett();
    let out = grasp(&sim, &mesh, &[0.0; 4]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    let (x_in, z_top) = knuckle_inner_top(&sim, "f1_knuckle");
    let travel = z0 - z_top;
    assert!((out.approach_travel - travel).abs() < 0.5 * MM);
    // The knuckle tops lie flat on the bottom face: the overlap rectangle's corners.
    let hand = sim.hand();
    let poses = hand.forward(&[0.0; 4]).unwrap();
    for (name, side) in [("f1_knuckle", 1.0), ("f2_knuckle", -1.0)] {
        let l = link(&sim, name);
        let (lo, hi) = hand.links()[l].shapes[0].aabb(&poses[l].pose);
        let cs = on_link(&out, l);
        let (ylo, yhi) = (lo.y.max(-half), hi.y.min(half));
        for (x, y) in [(x_in, ylo), (x_in, yhi), (half, ylo), (half, yhi)] {
            let want = Point3::new(side * x, y, z0);
            assert!(
                cs.iter().any(|c| (c.point - want).norm() < 0.5 * MM),
                "{name}: corner {want:?} missing"
            );
        }
    }
    // Every contact is on the box surface; on a face (away from edges) its normal is the
    // face's inward normal, on an edge it lies between the two faces' normals.
    let lo = Point3::new(-half, -half, z0);
    let hi = Point3::new(half, half, z0 + 2.0 * half);
    for c in &out.contacts {
        let mut faces = Vec::new();
        for i in 0..3 {
            if (c.point[i] - lo[i]).abs() < 0.5 * MM {
                let mut n = Vector3::zeros();
                n[i] = 1.0;
                faces.push(n);
            }
            if (c.point[i] - hi[i]).abs() < 0.5 * MM {
                let mut n = Vector3::zeros();
                n[i] = -1.0;
                faces.push(n);
            }
            assert!(c.point[i] > lo[i] - 0.5 * MM && c.point[i] < hi[i] + 0.5 * MM);
        }
        assert!(!faces.is_empty(), "{c:?} is off the surface");
        if faces.len() == 1 {
            assert!(angle_deg(&c.normal, &faces[0]) < 1.0, "{c:?}");
        } else {
            assert!(faces.iter().all(|n| c.normal.dot(n) > -1e-6), "{c:?}");
        }
    }
}

#[test]
fn barrett_approach_stops_on_a_one_millimetre_plate_face_on() {
    let z0 = 50.0 * MM;
    let mesh = cuboid([-0.06, -0.06, z0], [0.06, 0.06, z0 + 1.0 * MM]);
    let sim = barrett();
    let out = grasp(&sim, &mesh, &[0.0; 4]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    let (_, z_top) = knuckle_inner_top(&sim, "f1_knuckle");
    assert!(
        (out.approach_travel - (z0 - z_top)).abs() < TAU,
        "{}",
        out.approach_travel
    );
    // Nothing ended beyond the plate.
    for c in &out.contacts {
        assert!(c.point.z < z0 + 0.5 * MM, "{c:?}");
    }
}

#[test]
fn barrett_meets_a_one_millimetre_blade_edge_on_and_f3_stops_at_it() {
    // A blade 1 mm thick across x = 0, long in y, standing 30 mm ahead of the palm face:
    // the F3 bracket (|x| <= 12.3 mm) meets its edge; F3, straddling x = 0, then rotates
    // into the edge and must stop there rather than sweep through it.
    let z0 = 30.0 * MM;
    let mesh = cuboid(mm([-0.5, -100.0, 30.0]), mm([0.5, 100.0, 150.0]));
    let sim = barrett();
    let out = grasp(&sim, &mesh, &[0.0; 4]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    let bracket_top = sim.hand().links()[0].shapes[1]
        .aabb(&Isometry3::identity())
        .1
        .z;
    assert!(
        (out.approach_travel - (z0 - bracket_top)).abs() < TAU,
        "{}",
        out.approach_travel
    );
    // F3's proximal link stops on the blade's end corner within a degree (it starts 0.9 mm
    // below the edge); breakaway then lets its distal joint close on to the limit.
    assert!(
        !on_link(&out, link(&sim, "f3_proximal")).is_empty(),
        "F3 did not touch the blade: joints {:?}",
        out.joints
    );
    assert!(
        out.joints[joint(&sim, "f3_j0")] < 1.0f64.to_radians(),
        "{:?}",
        out.joints
    );
    // Every contact is on the blade's edge or faces; no link got past it.
    for c in &out.contacts {
        assert!(c.point.x.abs() <= 0.5 * MM + 1e-9, "{c:?}");
    }
}

/// A scene for breakaway: a plate the knuckles meet on the approach, and a bar over F3's
/// proximal link (palm frame y in [y0, y1], z from the plate plane + dz up).
fn breakaway_scene(sim: &GraspSim, y0: f64, y1: f64, dz: f64, height: f64) -> TriMesh {
    let (_, z_top) = knuckle_inner_top(sim, "f1_knuckle");
    let base = 60.0 * MM;
    let plate = cuboid(mm([-45.0, -30.0, 0.0]), mm([45.0, 30.0, 10.0]));
    let bar = cuboid(
        [-20.0 * MM, y0, dz - z_top],
        [20.0 * MM, y1, dz - z_top + height],
    );
    mapped(union(plate, &bar), |p| Point3::new(p.x, p.y, p.z + base))
}

#[test]
fn barrett_breakaway_proximal_contact_lets_the_distal_wrap() {
    let sim = barrett();
    let mesh = breakaway_scene(&sim, -98.0 * MM, -70.0 * MM, 35.0 * MM, 60.0 * MM);
    let out = grasp(&sim, &mesh, &[0.0; 4]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    let (prox, dist) = (joint(&sim, "f3_j0"), joint(&sim, "f3_j1"));
    let q = out.dofs[3];
    let coupling = sim.hand().joints()[dist].coupling.unwrap();
    // The proximal joint stopped early; the distal followed the DoF on to a later contact.
    assert!(
        !on_link(&out, link(&sim, "f3_proximal")).is_empty(),
        "{:?}",
        out.contacts
    );
    assert!(
        !on_link(&out, link(&sim, "f3_distal")).is_empty(),
        "{:?}",
        out.joints
    );
    assert!(
        out.joints[prox] < q - 0.05,
        "proximal {} vs dof {q}",
        out.joints[prox]
    );
    assert!((out.joints[dist] - (coupling.ratio * q + coupling.offset)).abs() < 1e-12);
    assert!(
        q < sim.hand().dofs()[3].upper - 1e-3,
        "the distal wrapped to a contact"
    );
    // Without breakaway the same contact stops the whole finger.
    let text = crate::hand::BARRETT_BH8_280_TOML.replace(
        "name = \"f3\"              # d3\nclosing = \"increase\"\nbreakaway = true",
        "name = \"f3\"\nclosing = \"increase\"\nbreakaway = false",
    );
    assert_ne!(text, crate::hand::BARRETT_BH8_280_TOML);
    let rigid = GraspSim::new(Hand::from_toml_str(&text).unwrap(), GraspConfig::default()).unwrap();
    let stiff = grasp(&rigid, &mesh, &[0.0; 4]);
    let q2 = stiff.dofs[3];
    assert!((stiff.joints[prox] - q2).abs() < 1e-12);
    assert!((stiff.joints[dist] - (coupling.ratio * q2 + coupling.offset)).abs() < 1e-12);
    assert!(
        (q2 - out.joints[prox]).abs() < 1e-9,
        "stopped where the proximal stopped"
    );
    assert!(on_link(&stiff, link(&sim, "f3_distal")).is_empty());
}

#[test]
fn barrett_distal_contact_stops_the_whole_finger() {
    let sim = barrett();
    // A bar far out over F3's distal link only.
    let mesh = breakaway_scene(&sim, -160.0 * MM, -135.0 * MM, 50.0 * MM, 30.0 * MM);
    let out = grasp(&sim, &mesh, &[0.0; 4]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    let (prox, dist) = (joint(&sim, "f3_j0"), joint(&sim, "f3_j1"));
    let q = out.dofs[3];
    assert!(
        !on_link(&out, link(&sim, "f3_distal")).is_empty(),
        "{:?}",
        out.dofs
    );
    assert!(on_link(&out, link(&sim, "f3_proximal")).is_empty());
    assert!(q > 0.01 && q < sim.hand().dofs()[3].upper - 0.1, "{q}");
    assert!((out.joints[prox] - q).abs() < 1e-12);
    let c = sim.hand().joints()[dist].coupling.unwrap();
    assert!((out.joints[dist] - (c.ratio * q + c.offset)).abs() < 1e-12);
}

#[test]
fn barrett_fingers_stop_on_each_other_with_nothing_between() {
    // Only the plate (the knuckles touch it); with spread 0 the fingers close over the
    // palm, and self-collision (finger vs finger, distal vs palm) stops them before the limit.
    let sim = barrett();
    let mesh = cuboid(mm([-45.0, -30.0, 60.0]), mm([45.0, 30.0, 70.0]));
    let out = grasp(&sim, &mesh, &[0.0; 4]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    // No enabled hand pair overlaps at the end.
    hand_pairs_apart(&sim, &out);
}

/// Asserts that no enabled self-collision pair of the hand overlaps by the threshold in
/// `out`; returns the smallest distance between such a pair.
fn hand_pairs_apart(sim: &GraspSim, out: &GraspOutcome) -> f64 {
    let hand = sim.hand();
    let poses = &out.link_poses;
    let mut closest = f64::INFINITY;
    for (a, b) in hand.self_collision_pairs() {
        for sa in &sim.shapes[a] {
            for sb in &sim.shapes[b] {
                closest =
                    closest.min(parry::distance_between(&poses[a], sa, &poses[b], sb).unwrap());
                if let Some(w) = parry::witness_between(&poses[a], sa, &poses[b], sb, TAU).unwrap()
                {
                    assert!(
                        w.3 > -TAU,
                        "{} / {}: {}",
                        hand.links()[a].name,
                        hand.links()[b].name,
                        w.3
                    );
                }
            }
        }
    }
    closest
}

// ------------------------------------------------------------------ exactness of the sweeps

#[test]
fn rotational_sweep_agrees_with_parry_nonlinear_cast() {
    use parry3d_f64::math::{Pose as PPose, Vector as PVec};
    use parry3d_f64::query::{NonlinearRigidMotion, cast_shapes_nonlinear};
    use parry3d_f64::shape::{Cuboid, TriMesh as PTriMesh};
    // One revolute finger (a box) hinged at the palm; an obstacle in its sweep.
    let toml = r#"
        name = "hinge"
        units = { length = "mm", angle = "deg" }
        [[dof]]
        name = "q"
        closing = "increase"
        [[link]]
        name = "palm"
        material = "metal"
        [[link.shape]]
        type = "box"
        min = [-10, -10, -10]
        max = [10, 10, 0]
        [[link]]
        name = "finger"
        material = "metal"
        [[link.shape]]
        type = "box"
        min = [0, -5, 0]
        max = [60, 5, 8]
        [[joint]]
        name = "hinge"
        type = "revolute"
        parent = "palm"
        child = "finger"
        origin = { xyz = [20, 0, 0] }
        axis = [0, -1, 0]
        lower = 0
        upper = 120
        dof = "q"
    "#;
    let hand = Hand::from_toml_str(toml).unwrap();
    let sim = GraspSim::new(hand.clone(), GraspConfig::default()).unwrap();
    // Obstacle: a slab above the finger, with a plate the palm meets on the approach.
    let plate = cuboid(mm([-15.0, -15.0, 20.0]), mm([15.0, 15.0, 25.0]));
    let slab = cuboid(mm([40.0, -20.0, 30.0]), mm([70.0, 20.0, 36.0]));
    let slanted = mapped(slab, |p| {
        // Tilt the slab about y so the contact is not symmetric.
        let (s, c) = (0.3f64.sin(), 0.3f64.cos());
        let (x, z) = (p.x - 55.0 * MM, p.z - 33.0 * MM);
        Point3::new(55.0 * MM + c * x + s * z, p.y, 45.0 * MM - s * x + c * z)
    });
    let mesh = union(plate, &slanted);
    let out = grasp(&sim, &mesh, &[0.0]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    let ours = out.dofs[0];
    assert!(ours > 0.05 && ours < 2.0, "{ours}");
    assert!(!on_link(&out, 1).is_empty());
    // parry's nonlinear cast of the same rotation, from the open pose after the approach.
    let palm = out.link_poses[0];
    let j = &hand.joints()[0];
    let start = palm * j.transform(0.0);
    let axis_world = palm.rotation * (j.origin.rotation * j.axis.into_inner());
    let pivot_local = start.inverse() * (palm * Point3::from(j.origin.translation.vector));
    let shape = &sim.shapes[1][0];
    let vertices: Vec<PVec> = mesh
        .vertices
        .iter()
        .map(|p| PVec::new(p.x, p.y, p.z))
        .collect();
    let pmesh = PTriMesh::new(vertices, mesh.triangles.clone()).unwrap();
    let half = match &hand.links()[1].shapes[0].geometry {
        crate::hand::Geometry::Box { half_extents } => *half_extents,
        _ => unreachable!(),
    };
    let motion = NonlinearRigidMotion::new(
        parry::to_pose(&(start * shape.local)),
        parry::to_vec(&(shape.local.inverse() * pivot_local).coords),
        PVec::ZERO,
        parry::to_vec(&axis_world),
    );
    let hit = cast_shapes_nonlinear(
        &motion,
        &Cuboid::new(parry::to_vec(&half)),
        &NonlinearRigidMotion::constant_position(PPose::IDENTITY),
        &pmesh,
        0.0,
        2.0,
        true,
    )
    .unwrap()
    .expect("parry finds the impact");
    let theirs = hit.time_of_impact;
    // A contact stops the finger once its distance bound is under half the threshold,
    // and below the threshold the bound is within a quarter of it: the finger stands
    // 0.05..0.15 mm short.
    let gap = on_link(&out, 1)
        .iter()
        .map(|c| c.separation)
        .fold(f64::INFINITY, f64::min);
    assert!((0.0..=0.75 * TAU).contains(&gap), "{gap}");
    // The finger's far end is at most ~60 mm from the hinge, the near obstacle point at
    // least ~20 mm, so the angles differ by < 0.15 mm / 20 mm.
    assert!(ours <= theirs + 1e-9, "ours {ours} passed parry's {theirs}");
    assert!(
        theirs - ours < 0.15 * MM / (20.0 * MM),
        "ours {ours}, parry {theirs}"
    );
}

#[test]
fn the_configuration_speed_bound_holds_along_the_closing_motion() {
    // Every shape vertex (and the shapes are their vertices' hulls) must move no farther
    // over [s, s + t] than the bound's integral `now t + growth t^2 / 2`, in the open
    // hand's closing motion and after a breakaway stop of a proximal joint.
    let sim = barrett();
    let mesh = cuboid(mm([-5.0, -5.0, 300.0]), mm([5.0, 5.0, 310.0]));
    let object = GraspObject::new(&mesh).unwrap();
    let dofs = sim.hand().clamp_dofs(&[0.7, 0.0, 0.0, 0.0]).unwrap();
    let joints = sim.hand().joint_values(&dofs).unwrap();
    let palm = Isometry3::identity();
    let corners_at = |closing: &mut CloseState, s: f64, l: usize| -> Vec<Point3<f64>> {
        let pose = closing.poses(s)[l];
        sim.shapes[l]
            .iter()
            .flat_map(|shape| shape.corners.iter().map(move |c| pose * c))
            .collect()
    };
    let distal = [
        link(&sim, "f1_distal"),
        link(&sim, "f2_distal"),
        link(&sim, "f3_distal"),
    ];
    let mut tighter = 0;
    for frozen in [false, true] {
        let mut closing = CloseState::new(&sim, &object.shape, palm, &joints, &dofs);
        if frozen {
            closing.freeze(joint(&sim, "f1_j1"), 0.4);
        }
        for s in [0.0, 0.3, 0.9, 1.5] {
            for l in 1..sim.hand().links().len() {
                if closing.link_speed(l) == 0.0 {
                    continue;
                }
                let poses = closing.poses(s);
                let (now, growth) = closing.link_motion(l, &poses);
                assert!(
                    now <= closing.link_speed(l) * (1.0 + 1e-9),
                    "link {l}: {now}"
                );
                if distal.contains(&l) && now < 0.9 * closing.link_speed(l) {
                    tighter += 1;
                }
                let start = corners_at(&mut closing, s, l);
                for t in [1e-3, 0.01, 0.05, 0.2, 0.5] {
                    let end = corners_at(&mut closing, s + t, l);
                    let moved = start
                        .iter()
                        .zip(&end)
                        .map(|(a, b)| (b - a).norm())
                        .fold(0.0, f64::max);
                    // The bound itself changes no faster than `growth` (either way: the
                    // distances to the axes change at most that fast).
                    let later = closing.poses(s + t);
                    let (now_t, _) = closing.link_motion(l, &later);
                    assert!(
                        (now_t - now).abs() <= growth * t * (1.0 + 1e-9) + 1e-12,
                        "link {l}, s {s}, t {t}: {now_t} vs {now} + {growth} t"
                    );
                    let bound = now * t + 0.5 * growth * t * t;
                    assert!(
                        moved <= bound * (1.0 + 1e-9),
                        "link {l}, s {s}, t {t}, frozen {frozen}: moved {moved} > {bound}"
                    );
                }
            }
        }
    }
    // The point of the bound: the bent distal links move well under their lever bound.
    assert!(tighter >= 12, "{tighter}");
}

#[test]
fn fast_sweeps_never_tunnel_through_thin_walls() {
    // The jaw closes from 80 mm on a blade 1 mm thick placed off-centre: finger 2 must stop
    // at it whatever its position (the DoF is coupled, so the first touch stops both).
    let sim = jaw();
    for k in 0..8 {
        let x = (-35.0 + 10.0 * f64::from(k)) * MM;
        let mesh = union(
            cuboid(mm([-10.0, -10.0, 30.0]), mm([10.0, 10.0, 40.0])),
            &cuboid([x - 0.5 * MM, -0.04, 0.031], [x + 0.5 * MM, 0.04, 0.12]),
        );
        let out = grasp(&sim, &mesh, &[0.08]);
        check_common(&sim, &mesh, &out);
        // The blade is between the pads, so the final opening keeps it between them.
        let f1 = out.link_poses[link(&sim, "finger_1")].translation.vector.x;
        let f2 = out.link_poses[link(&sim, "finger_2")].translation.vector.x;
        assert!(
            f2 <= x - 0.5 * MM + 1e-9 && f1 >= x + 0.5 * MM - 1e-9,
            "x {x}: pads {f2}..{f1}"
        );
    }
}

// ------------------------------------------------------------------ statuses

#[test]
fn approaching_away_from_the_object_misses() {
    // The box is ahead of the palm face but clear of the palm body (66 mm deep).
    let mesh = cuboid(mm([-20.0, -20.0, 100.0]), mm([20.0, 20.0, 140.0]));
    let object = GraspObject::new(&mesh).unwrap();
    let sim = jaw();
    let pose = Pose {
        position: Point3::origin(),
        orientation: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
    };
    let out = sim.simulate_at(&object, &pose, &[0.08]).unwrap();
    assert_eq!(out.status, GraspStatus::Missed);
    assert!(out.contacts.is_empty());
    assert_eq!(out.palm_pose, pose);
    assert_eq!(out.dofs, vec![0.08]);
    // Beside the object, approaching parallel to it, misses too.
    let side = Pose {
        position: Point3::new(0.3, 0.0, 0.0),
        orientation: UnitQuaternion::identity(),
    };
    assert_eq!(
        sim.simulate_at(&object, &side, &[0.08]).unwrap().status,
        GraspStatus::Missed
    );
    // A short max approach misses what is farther.
    let config = GraspConfig {
        max_approach: 40.0 * MM,
        ..GraspConfig::default()
    };
    let short = GraspSim::new(Hand::parallel_jaw().unwrap(), config).unwrap();
    assert_eq!(
        short
            .simulate_at(&object, &at_origin(), &[0.08])
            .unwrap()
            .status,
        GraspStatus::Missed
    );
}

#[test]
fn start_in_collision_backs_off_or_gives_up() {
    let sim = jaw();
    // The palm starts 5 mm inside the box: it backs off one step and approaches again.
    let mesh = cuboid(mm([-20.0, -15.0, -5.0]), mm([20.0, 15.0, 60.0]));
    let out = grasp(&sim, &mesh, &[0.08]);
    assert_eq!(out.status, GraspStatus::Ok);
    check_common(&sim, &mesh, &out);
    assert!(
        (out.approach_travel - (-5.0 * MM)).abs() < TAU,
        "{}",
        out.approach_travel
    );
    assert!((out.palm_pose.position.z + 5.0 * MM).abs() < TAU);
    // Deep inside a large closed box (wholly inside: no triangle is touched) it gives up.
    let big = cuboid([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]);
    let out = grasp(&sim, &big, &[0.08]);
    assert_eq!(out.status, GraspStatus::StartInCollision);
    assert!(out.contacts.is_empty());
    assert_eq!(out.palm_pose, at_origin());
    // With a long enough back-off it gets out and grasps the box's -z face from outside:
    // the fingertips, 54 mm ahead of the palm face, touch first.
    let config = GraspConfig {
        max_backoff: 1.2,
        backoff_step: 0.05,
        ..GraspConfig::default()
    };
    let far = GraspSim::new(Hand::parallel_jaw().unwrap(), config).unwrap();
    let out = grasp(&far, &big, &[0.08]);
    assert_eq!(out.status, GraspStatus::Ok);
    assert!(
        (out.palm_pose.position.z + 1.054).abs() < TAU,
        "{:?}",
        out.palm_pose
    );
}

#[test]
fn cached_link_placements_keep_the_bits_of_forward_kinematics() {
    // The closing phase places only a pair's links and skips a link whose joint value
    // and parent pose are unchanged; through stops and repeated times every link it
    // places must still carry the bits of the hand's own forward kinematics.
    let sim = barrett();
    let object = GraspObject::new(&cuboid([-0.02; 3], [0.02; 3])).unwrap();
    let hand = sim.hand();
    let palm = Isometry3::new(
        Vector3::new(0.01, -0.02, -0.15),
        Vector3::new(0.2, -0.1, 0.4),
    );
    let dofs = [0.9, 0.0, 0.0, 0.0];
    let joints = hand.joint_values(&dofs).unwrap();
    let mut state = CloseState::new(&sim, &object.shape, palm, &joints, &dofs);
    let link = |name: &str| hand.link_index(name).unwrap();
    let pairs: Vec<(usize, Option<usize>)> = vec![
        (link("f1_distal"), None),
        (link("f1_proximal"), Some(link("f3_distal"))),
        (link("f2_distal"), Some(link("f3_proximal"))),
        (link("f3_distal"), Some(link("palm"))),
        (link("f1_distal"), Some(link("f2_distal"))),
    ];
    let mut placed = 0;
    for (step, s) in [0.0, 0.2, 0.2, 0.45, 0.7, 0.7, 1.1, 1.6, 2.5]
        .into_iter()
        .enumerate()
    {
        if step == 3 {
            state.stop_link(link("f1_proximal"), s);
        }
        if step == 6 {
            state.stop_link(link("f3_distal"), s);
        }
        let values: Vec<f64> = (0..joints.len()).map(|j| state.joint_value(j, s)).collect();
        let expected = hand.forward_joints(&values).unwrap();
        for &(a, b) in &pairs {
            let pair = Pair::new(a, b);
            state.poses_of(s, Some(&pair));
            for l in std::iter::once(a).chain(b) {
                for m in std::iter::once(l)
                    .chain(hand.joint_path(l).iter().map(|&j| hand.joints()[j].child))
                {
                    let want = palm * expected[m].pose;
                    let got = state.kin.world[m];
                    let bits = |i: &Isometry3<f64>| {
                        i.translation
                            .vector
                            .iter()
                            .chain(i.rotation.coords.iter())
                            .map(|x| x.to_bits())
                            .collect::<Vec<_>>()
                    };
                    assert_eq!(bits(&got), bits(&want), "link {m} at s = {s} (step {step})");
                    placed += 1;
                }
            }
        }
    }
    assert!(placed > 100);
    // The stopped proximal joint and the held spread were not placed every time.
    assert!(state.kin.clock < 9 * 16, "{} placements", state.kin.clock);

    // A link on a fixed joint keeps its joint value while its parent turns: it is
    // placed again all the same.
    let hand = Hand::from_toml_str(
        r#"
name = "hinged_tip"
units = { length = "mm", angle = "deg" }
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
name = "hinge"
type = "revolute"
parent = "palm"
child = "finger"
origin = { xyz = [20, 0, 0], rpy = [0, 0, 0] }
axis = [0, 1, 0]
lower = 0
upper = 90
dof = "close"
[[joint]]
name = "weld"
type = "fixed"
parent = "finger"
child = "tip"
origin = { xyz = [40, 0, 0], rpy = [0, 30, 0] }
"#,
    )
    .unwrap();
    let sim = GraspSim::new(hand, GraspConfig::default()).unwrap();
    let hand = sim.hand();
    let dofs = [0.0];
    let joints = hand.joint_values(&dofs).unwrap();
    let mut state = CloseState::new(&sim, &object.shape, palm, &joints, &dofs);
    let tip = hand.link_index("tip").unwrap();
    for s in [0.0, 0.3, 0.9] {
        let pair = Pair::new(tip, None);
        state.poses_of(s, Some(&pair));
        let values: Vec<f64> = (0..joints.len()).map(|j| state.joint_value(j, s)).collect();
        let want = palm * hand.forward_joints(&values).unwrap()[tip].pose;
        assert_eq!(state.kin.world[tip], want, "tip at s = {s}");
    }
}

/// The Barrett's closing phase with the palm at `palm`, the fingers open at `spread` and
/// the joints `held` stopped from the start, its pairs set up.
fn open_closing<'a>(
    sim: &'a GraspSim,
    object: &'a GraspObject,
    palm: Isometry3<f64>,
    spread: f64,
    held: &[usize],
) -> CloseState<'a> {
    let dofs = [spread, 0.0, 0.0, 0.0];
    let joints = sim.hand().joint_values(&dofs).unwrap();
    let mut state = CloseState::new(sim, &object.shape, palm, &joints, &dofs);
    for &j in held {
        state.freeze(j, 0.0);
    }
    state.init_pairs().unwrap();
    state
}

/// The exact distance between links `a` and `b` at `poses`: the least over their shapes.
fn link_distance(sim: &GraspSim, poses: &[Isometry3<f64>], a: usize, b: usize) -> f64 {
    let mut d = f64::INFINITY;
    for sa in &sim.shapes[a] {
        for sb in &sim.shapes[b] {
            d = d.min(parry::distance_between(&poses[a], sa, &poses[b], sb).unwrap());
        }
    }
    d
}

#[test]
fn link_pairs_kept_apart_by_their_planes_never_come_near() {
    // A pair is dropped at the start of closing when both links keep their extents
    // along one axis (static, or turning about parallel axes only) and those extents are
    // more than the threshold apart; sampled along the whole close, such a pair must stay
    // farther than the threshold, and the Barrett must have such pairs at some spreads.
    let sim = barrett();
    let object = GraspObject::new(&cuboid([-0.02; 3], [0.02; 3])).unwrap();
    let palm = Isometry3::new(Vector3::new(0.0, 0.0, -1.0), Vector3::zeros());
    let mut dropped = 0;
    for spread in [0.0, 0.3, 0.8, 1.5, 2.4, PI] {
        let mut state = open_closing(&sim, &object, palm, spread, &[]);
        let kept: Vec<(usize, Option<usize>)> = state.pairs.iter().map(|p| (p.a, p.b)).collect();
        let poses0 = state.poses(0.0);
        for &(a, b) in &sim.self_pairs {
            let pair = Pair::new(a, Some(b));
            if kept.contains(&(a, Some(b)))
                || state.pair_speed(&pair) == 0.0
                || state.distance(&pair, &poses0, f64::INFINITY).unwrap().d <= TAU
            {
                continue;
            }
            dropped += 1;
            for k in 0..=100 {
                let s = 2.5 * f64::from(k) / 100.0;
                let poses = state.poses(s);
                let d = link_distance(&sim, &poses, a, b);
                assert!(
                    d > TAU,
                    "spread {spread}: pair {a}-{b} at s = {s} is {d} apart"
                );
            }
        }
    }
    assert!(dropped > 0);
}

#[test]
fn a_link_pair_keeps_its_plane_gap_for_its_slab_time() {
    // The time a pair's extents along a finger's plane normal keep it apart must hold:
    // sampled along the unstopped close (the fastest motion), the pair stays farther
    // apart than the target gap until then; some Barrett pairs must get such a time.
    let sim = barrett();
    let object = GraspObject::new(&cuboid([-0.02; 3], [0.02; 3])).unwrap();
    let palm = Isometry3::new(Vector3::new(0.0, 0.0, -1.0), Vector3::zeros());
    let (stop_gap, target) = (0.5 * TAU, 0.25 * TAU);
    let mut timed = 0;
    for spread in [0.0, 0.3, 0.8, 1.5, 2.4, PI] {
        let mut state = open_closing(&sim, &object, palm, spread, &[]);
        let pairs: Vec<(usize, usize)> = state
            .pairs
            .iter()
            .filter_map(|p| p.b.map(|b| (p.a, b)))
            .collect();
        for s0 in [0.0, 0.4, 0.9, 1.5] {
            for &(a, b) in &pairs {
                let poses = state.poses(s0);
                let t = state.slab_time(a, b, &poses, stop_gap, target);
                if t <= 0.0 {
                    continue;
                }
                timed += 1;
                let end = (s0 + t).min(2.5);
                for k in 0..=50 {
                    let s = s0 + (end - s0) * f64::from(k) / 50.0;
                    let poses = state.poses(s);
                    let d = link_distance(&sim, &poses, a, b);
                    assert!(
                        d >= target,
                        "spread {spread}: pair {a}-{b} from s = {s0} for {t}: {d} at s = {s}"
                    );
                }
            }
        }
    }
    assert!(timed > 20, "{timed} timed pairs");
}

#[test]
fn slab_extents_kept_from_the_start_are_the_links_extents_all_along_the_close() {
    // A static link's extent along a finger's plane normal, and a finger link's along its
    // own, are kept from the start of closing; at every later pose, with a proximal joint
    // held or not, they must be the extents the link has there.
    let sim = barrett();
    let object = GraspObject::new(&cuboid([-0.02; 3], [0.02; 3])).unwrap();
    let palm = Isometry3::new(Vector3::new(0.0, 0.0, -1.0), Vector3::new(0.2, -0.1, 0.4));
    let proximal = sim.hand().link_index("f1_proximal").unwrap();
    let held = sim
        .hand()
        .joints()
        .iter()
        .position(|j| j.child == proximal)
        .unwrap();
    let links = sim.hand().links().len();
    let (mut kept, mut fixed) = (0, 0);
    for spread in [0.0, 0.8, 2.4] {
        for hold in [&[][..], &[held][..]] {
            let mut state = open_closing(&sim, &object, palm, spread, hold);
            for s in [0.0, 0.5, 1.2, 2.4] {
                let poses = state.poses(s);
                for l in 0..links {
                    for m in 0..links {
                        let Some(w) = state.planes[m].flatten() else {
                            continue;
                        };
                        let (lo, hi) = state.slab_extent(l, m, &poses, &w);
                        let (want_lo, want_hi) = state.extent_along(l, &poses, &w);
                        assert!(
                            (lo - want_lo).abs() < 1e-12 && (hi - want_hi).abs() < 1e-12,
                            "link {l} along {m}'s normal at s = {s}: {lo}..{hi}, not {want_lo}..{want_hi}"
                        );
                        match state.slabs[l * links + m] {
                            Some(Slab::Own(..)) => kept += 1,
                            Some(Slab::Fixed(..)) => fixed += 1,
                            None => {}
                        }
                    }
                }
            }
        }
    }
    assert!(kept > 20 && fixed > 20, "{kept} own, {fixed} fixed");
}

/// The exact distance from link `l` at `poses` to the object: the least over its shapes.
fn object_distance(
    sim: &GraspSim,
    object: &GraspObject,
    poses: &[Isometry3<f64>],
    l: usize,
) -> f64 {
    let exact = parry::Exactness {
        contact_below: f64::INFINITY,
        target: 0.0,
    };
    sim.shapes[l]
        .iter()
        .map(|s| {
            parry::distance_to_object(&poses[l], s, &object.shape, 1.0, None, None, exact)
                .unwrap()
                .d
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_lone_hinge_turn_keeps_the_link_off_the_object_until_its_time() {
    // The time the sweep gives a link turning about its own hinge alone (a proximal link
    // at the start of closing; a distal link once its proximal joint is held) must hold:
    // sampled along the close up to it, the link stays at least the target gap from the
    // object by the exact distance. Most times must also be near the first contact, so
    // the check is not met by times that are merely short.
    let sim = barrett();
    let target = 0.25 * TAU;
    let meshes = [
        uv_sphere([0.0; 3], 0.04, 60, 31),
        cuboid(mm([-30.0, -20.0, -45.0]), mm([30.0, 20.0, 45.0])),
        z_cylinder(0.0, 0.0, 0.03, -0.06, 0.06, 48),
    ];
    let proximal: Vec<usize> = ["f1_j1", "f2_j1", "f3_j0"]
        .iter()
        .map(|n| joint(&sim, n))
        .collect();
    let (mut timed, mut hits, mut near, mut cut) = (0, 0, 0, 0);
    for mesh in &meshes {
        let (mapper, object) = unbiased_setup(mesh);
        for i in 0..12 {
            let pregrasp = mapper.unbiased(&crate::stream::Stream::new(7, 0, i).unit_point::<6>());
            let out = sim.simulate(&object, &pregrasp).unwrap();
            if out.status != GraspStatus::Ok {
                continue;
            }
            // The palm after the approach, the fingers open at the pregrasp's spread.
            let palm = out.link_poses[0];
            for hold in [false, true] {
                let held = if hold { &proximal[..] } else { &[] };
                let mut state = open_closing(&sim, &object, palm, out.dofs[0], held);
                let links: Vec<usize> = state
                    .pairs
                    .iter()
                    .filter(|p| p.b.is_none())
                    .map(|p| p.a)
                    .collect();
                let horizon = state.horizon(0.0);
                for l in links {
                    let poses = state.poses(0.0);
                    let start = object_distance(&sim, &object, &poses, l);
                    let Some((dt, tri)) = state.sweep_time(l, 0.0, 0.0) else {
                        continue;
                    };
                    if start <= 2.0 * target {
                        continue;
                    }
                    timed += 1;
                    let end = dt.min(horizon);
                    for k in 0..=200 {
                        let s = end * f64::from(k) / 200.0;
                        let poses = state.poses(s);
                        let d = object_distance(&sim, &object, &poses, l);
                        assert!(
                            d >= target - 1e-12,
                            "link {l} (hold {hold}): {d} at s = {s} before its time {dt}"
                        );
                    }
                    // The search may stop a tenth short of the least turn; a little past
                    // that a prism (the proximal box) must be within a millimetre. A turn
                    // that met no triangle in the first half of its limit ends there or
                    // later (`hinge::least_turn`), short of any contact by design.
                    if dt < horizon && tri.is_none() {
                        cut += 1;
                        assert!(
                            dt >= 0.5 * horizon * (1.0 - 1e-6),
                            "link {l} (hold {hold}): a turn meeting nothing ended at {dt} of {horizon}"
                        );
                    }
                    if dt < horizon && tri.is_some() {
                        hits += 1;
                        let poses = state.poses((dt / 0.89).min(horizon));
                        if object_distance(&sim, &object, &poses, l) < 1e-3 {
                            near += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(
        timed >= 150 && hits >= 40 && cut >= 20,
        "{timed} timed links, {hits} meeting the object, {cut} cut at half their limit"
    );
    assert!(
        near * 4 >= hits * 3,
        "only {near} of {hits} turns were near the first contact"
    );
}

#[test]
fn the_same_inputs_give_bit_identical_outcomes() {
    let mesh = uv_sphere([0.01, -0.005, 0.1], 0.04, 48, 24);
    let pose = Pose {
        position: Point3::new(0.0, 0.0, 0.0),
        orientation: UnitQuaternion::from_euler_angles(0.05, -0.08, 0.3),
    };
    let run = || {
        let sim = barrett();
        let object = GraspObject::new(&mesh).unwrap();
        sim.simulate_at(&object, &pose, &[0.7, 0.0, 0.0, 0.0])
            .unwrap()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.status, GraspStatus::Ok);
    assert!(!a.contacts.is_empty());
    assert_eq!(a, b);
    let bits = |o: &GraspOutcome| {
        o.contacts
            .iter()
            .flat_map(|c| [c.point.x, c.point.y, c.point.z, c.normal.x, c.separation])
            .chain(o.joints.iter().copied())
            .map(f64::to_bits)
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn pregrasp_spread_maps_onto_the_posture_dofs_and_types_are_thread_safe() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<GraspSim>();
    send_sync::<GraspObject>();
    send_sync::<GraspOutcome>();
    // A pregrasp far from the object misses, leaving the hand as placed: open, spread mapped.
    let mesh = cuboid(mm([-20.0, -20.0, 50.0]), mm([20.0, 20.0, 90.0]));
    let object = GraspObject::new(&mesh).unwrap();
    let sim = barrett();
    let pregrasp = Pregrasp {
        pose: Pose {
            position: Point3::new(1.0, 0.0, 0.0),
            orientation: UnitQuaternion::identity(),
        },
        spread: 1.0 / 3.0,
        target: Point3::origin(),
    };
    let out = sim.simulate(&object, &pregrasp).unwrap();
    assert_eq!(out.status, GraspStatus::Missed);
    assert!((out.dofs[0] - PI / 3.0).abs() < 1e-12);
    assert_eq!(&out.dofs[1..], &[0.0; 3]);
    assert_eq!(GraspStatus::StartInCollision.as_str(), "start_in_collision");
}

// ------------------------------------------------------------------ bad inputs

#[test]
fn bad_inputs_are_errors_not_panics() {
    let sim = jaw();
    let good = cuboid(mm([-20.0, -20.0, 50.0]), mm([20.0, 20.0, 90.0]));
    let object = GraspObject::new(&good).unwrap();
    let nan = Pose {
        position: Point3::new(f64::NAN, 0.0, 0.0),
        orientation: UnitQuaternion::identity(),
    };
    assert!(matches!(
        sim.simulate_at(&object, &nan, &[0.08]),
        Err(GraspError::BadPregrasp(_))
    ));
    let skew = Pose {
        position: Point3::origin(),
        orientation: UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(2.0, 0.0, 0.0, 0.0)),
    };
    assert!(matches!(
        sim.simulate_at(&object, &skew, &[0.08]),
        Err(GraspError::BadPregrasp(_))
    ));
    assert!(matches!(
        sim.simulate_at(&object, &at_origin(), &[0.08, 0.0]),
        Err(GraspError::Hand(_))
    ));
    assert!(matches!(
        sim.simulate_at(&object, &at_origin(), &[f64::NAN]),
        Err(GraspError::Hand(_))
    ));
    let pregrasp = Pregrasp {
        pose: at_origin(),
        spread: 1.5,
        target: Point3::origin(),
    };
    assert!(matches!(
        sim.simulate(&object, &pregrasp),
        Err(GraspError::BadPregrasp(_))
    ));
    // Meshes.
    let empty = TriMesh {
        vertices: vec![],
        triangles: vec![],
    };
    assert!(matches!(
        GraspObject::new(&empty),
        Err(GraspError::BadMesh(_))
    ));
    let flat = TriMesh {
        vertices: vec![
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(2.0, 0.0, 0.0),
        ],
        triangles: vec![[0, 1, 2], [0, 0, 1]],
    };
    assert!(matches!(
        GraspObject::new(&flat),
        Err(GraspError::BadMesh(_))
    ));
    let out_of_range = TriMesh {
        vertices: vec![Point3::origin()],
        triangles: vec![[0, 1, 7]],
    };
    assert!(matches!(
        GraspObject::new(&out_of_range),
        Err(GraspError::BadMesh(_))
    ));
    let mut inf = good.clone();
    inf.vertices[3].y = f64::INFINITY;
    assert!(matches!(
        GraspObject::new(&inf),
        Err(GraspError::BadMesh(_))
    ));
    // Materials and config.
    let stone = GraspObject::new(&good).unwrap().with_material("cheese");
    assert!(matches!(
        sim.simulate_at(&stone, &at_origin(), &[0.08]),
        Err(GraspError::UnknownMaterial { .. })
    ));
    let bad = GraspConfig {
        contact_threshold: -1.0,
        ..GraspConfig::default()
    };
    assert!(matches!(
        GraspSim::new(Hand::parallel_jaw().unwrap(), bad),
        Err(GraspError::InvalidConfig { .. })
    ));
}

#[test]
fn degenerate_triangles_are_skipped_and_indices_kept() {
    // A box with degenerate triangles mixed in: contacts still name the caller's triangles.
    let mut mesh = cuboid(mm([-20.0, -15.0, 30.0]), mm([20.0, 15.0, 90.0]));
    let mut with_junk = TriMesh {
        vertices: mesh.vertices.clone(),
        triangles: Vec::new(),
    };
    for t in &mesh.triangles {
        with_junk.triangles.push([t[0], t[0], t[1]]);
        with_junk.triangles.push(*t);
    }
    let sim = jaw();
    let clean = grasp(&sim, &mesh, &[0.08]);
    let junk = grasp(&sim, &with_junk, &[0.08]);
    assert_eq!(clean.contacts.len(), junk.contacts.len());
    for (a, b) in clean.contacts.iter().zip(&junk.contacts) {
        assert_eq!(b.triangle, 2 * a.triangle + 1);
        assert_eq!(a.point, b.point);
    }
    // An inward-wound closed mesh is flipped for inside tests: starting inside still backs off.
    for t in &mut mesh.triangles {
        t.swap(1, 2);
    }
    let inside = mapped(mesh, |p| Point3::new(p.x, p.y, p.z - 35.0 * MM));
    let out = grasp(&sim, &inside, &[0.08]);
    assert_ne!(out.status, GraspStatus::StartInCollision);
    assert!(out.approach_travel < 0.0);
}

// ------------------------------------------------------------------ many pregrasps

/// The unbiased pregrasp mapper of a mesh centred on the origin, and the mesh prepared.
fn unbiased_setup(mesh: &TriMesh) -> (PregraspMapper, GraspObject) {
    let max_radius = mesh
        .vertices
        .iter()
        .map(|v| v.coords.norm())
        .fold(0.0, f64::max);
    let mapper = PregraspMapper::new(mesh, Point3::origin(), max_radius).unwrap();
    (mapper, GraspObject::new(mesh).unwrap())
}

/// Unbiased pregrasps, each from the next six numbers of `stream`, with the outcome
/// `sim` gives each on `object`.
fn unbiased_grasps<'a>(
    sim: &'a GraspSim,
    object: &'a GraspObject,
    mapper: &'a PregraspMapper,
    mut stream: crate::stream::Stream,
) -> impl Iterator<Item = (Pregrasp, GraspOutcome)> + 'a {
    std::iter::from_fn(move || {
        let x: [f64; 6] = std::array::from_fn(|_| stream.next_f64());
        let p = mapper.unbiased(&x);
        let out = sim.simulate(object, &p).unwrap();
        Some((p, out))
    })
}

#[test]
fn fingers_closing_past_a_small_object_never_overlap_each_other_or_the_palm() {
    // Around a 12 mm ball most fingers miss and close onto each other or the palm, so the
    // link pairs' bounds (distance, box gap, slab) decide where they stop.
    let ball = uv_sphere([0.0; 3], 0.012, 40, 21);
    let sim = barrett();
    let (mapper, object) = unbiased_setup(&ball);
    let stream = crate::stream::Stream::new(5, 3, 0);
    let mut near = 0;
    for (_, out) in unbiased_grasps(&sim, &object, &mapper, stream).take(60) {
        if hand_pairs_apart(&sim, &out) < TAU {
            near += 1;
        }
    }
    // The pairs did come within the threshold: the test is about them.
    assert!(
        near >= 10,
        "{near} of 60 grasps end with a hand pair within the threshold"
    );
}

#[test]
fn unbiased_pregrasps_on_a_box_never_penetrate() {
    let mesh = cuboid(mm([-40.0, -25.0, -60.0]), mm([40.0, 25.0, 60.0]));
    let (mapper, object) = unbiased_setup(&mesh);
    let sim = barrett();
    let stream = crate::stream::Stream::new(7, 1, 0);
    let mut ok = 0;
    for (p, out) in unbiased_grasps(&sim, &object, &mapper, stream).take(60) {
        check_common(&sim, &mesh, &out);
        if out.status == GraspStatus::Ok {
            ok += 1;
        }
        // Unbiased pregrasps aim at the surface, so the approach always touches.
        assert_ne!(out.status, GraspStatus::Missed, "{p:?}");
    }
    assert!(ok > 30, "{ok} of 60 ok");
}

#[test]
fn the_closing_phase_hints_change_no_contact() {
    // The contact search takes each link's last separating direction as one more
    // separating axis, which must only prune, never change a contact; and it starts the
    // hull manifolds' GJK, which may move a contact by round-off only.
    let sphere = uv_sphere([0.0; 3], 0.04, 100, 51);
    let block = cuboid(mm([-40.0, -25.0, -60.0]), mm([40.0, 25.0, 60.0]));
    let sim = barrett();
    for mesh in [sphere, block] {
        let (mapper, object) = unbiased_setup(&mesh);
        let stream = crate::stream::Stream::new(11, 2, 0);
        let mut compared = 0;
        for (_, out) in unbiased_grasps(&sim, &object, &mapper, stream).take(40) {
            if out.status != GraspStatus::Ok {
                continue;
            }
            let mu: Vec<f64> = out.contacts.first().map_or(vec![], |c| vec![c.mu; 16]);
            let none = vec![None; out.link_poses.len()];
            let plain = sim
                .contacts(&object.shape, &out.link_poses, &none, &mu)
                .unwrap();
            assert_eq!(
                plain.len(),
                out.contacts.len(),
                "{plain:?} {:?}",
                out.contacts
            );
            // A point on an edge or corner may be given to either triangle that shares it.
            let on = |t: usize, p: &Point3<f64>| {
                use parry3d_f64::query::PointQuery;
                let [a, b, c] =
                    mesh.triangles[t].map(|v| parry::to_vec(&mesh.vertices[v as usize].coords));
                parry3d_f64::shape::Triangle::new(a, b, c)
                    .distance_to_local_point(parry::to_vec(&p.coords), true)
                    < 1e-12
            };
            for (a, b) in plain.iter().zip(&out.contacts) {
                let same = a.link == b.link
                    && (a.triangle == b.triangle
                        || (on(a.triangle, &b.point) && on(b.triangle, &a.point)))
                    && a.mu == b.mu
                    && (a.point - b.point).norm() < 1e-12
                    && (a.hand_point - b.hand_point).norm() < 1e-12
                    && (a.normal.into_inner() - b.normal.into_inner()).norm() < 1e-9
                    && (a.separation - b.separation).abs() < 1e-12;
                assert!(same, "{a:?} != {b:?}");
            }
            compared += 1;
        }
        assert!(compared > 20, "{compared} ok grasps compared");
    }
}

#[test]
fn contact_manifolds_match_parry_for_triangles_around_the_threshold() {
    // The contact search skips the manifold of a triangle whose separating-axis bound is
    // at least the threshold. Against parry's own manifold of the same pair, with
    // triangles placed from touching to twice the threshold off a box link's and a hull
    // link's faces, the points must be the same.
    use parry3d_f64::math::Vector as PVec;
    use parry3d_f64::query::{ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher};
    use parry3d_f64::shape::{ConvexPolyhedron, Cuboid, Triangle};
    let sim = barrett();
    let mut stream = crate::stream::Stream::new(5, 3, 0);
    let mut next = || stream.next_f64();
    let (mut beyond, mut with_points) = (0, 0);
    for name in ["f1_proximal", "f1_distal"] {
        let l = link(&sim, name);
        let link_shape = &sim.shapes[l][0];
        let geometry = &sim.hand().links()[l].shapes[0].geometry;
        let reference: Box<dyn parry3d_f64::shape::Shape> = match geometry {
            crate::hand::Geometry::Box { half_extents } => {
                Box::new(Cuboid::new(parry::to_vec(half_extents)))
            }
            crate::hand::Geometry::ConvexHull { points } => {
                let pts: Vec<PVec> = points.iter().map(|p| parry::to_vec(&p.coords)).collect();
                Box::new(ConvexPolyhedron::from_convex_hull(&pts).unwrap())
            }
            _ => unreachable!(),
        };
        for _ in 0..400 {
            // A link pose, then a small triangle just outside one of the shape's faces
            // (along a random outward direction from the shape's centre).
            let axis = Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5);
            let pose = Isometry3::new(
                Vector3::new(next(), next(), next()) * 0.05,
                axis.normalize() * (next() * PI),
            );
            let frame = pose * link_shape.local;
            let dir = Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize();
            let support = reference.as_support_map().unwrap();
            let far = support.local_support_point(parry::to_vec(&(frame.rotation.inverse() * dir)));
            let on = frame * Point3::new(far.x, far.y, far.z);
            let gap = next() * 2.0 * TAU;
            let c = on + dir * gap;
            let (u, v) = (
                dir.cross(&Vector3::x()).normalize(),
                dir.cross(&Vector3::y()).normalize(),
            );
            let size = (1.0 + 4.0 * next()) * MM;
            let tilt = (next() - 0.5) * 0.2;
            let corners = [
                c + u * size,
                c + (v * 0.9 - u * 0.5) * size + dir * tilt * size,
                c - (v * 0.9 + u * 0.5) * size - dir * tilt * size,
            ];
            let mesh = TriMesh {
                vertices: corners.to_vec(),
                triangles: vec![[0, 1, 2]],
            };
            let Ok(object) = GraspObject::new(&mesh) else {
                continue;
            };
            let mut ours = Vec::new();
            parry::manifold_contacts(&pose, link_shape, &object.shape, TAU, None, &mut ours)
                .unwrap();
            let tri = Triangle::new(
                parry::to_vec(&corners[0].coords),
                parry::to_vec(&corners[1].coords),
                parry::to_vec(&corners[2].coords),
            );
            let mut manifold: ContactManifold<(), ()> = ContactManifold::with_data(0, 0, ());
            DefaultQueryDispatcher
                .contact_manifold_convex_convex(
                    &parry::to_pose(&frame).inverse(),
                    &*reference,
                    &tri,
                    None,
                    None,
                    TAU,
                    &mut manifold,
                )
                .unwrap();
            let theirs: Vec<(f64, Point3<f64>)> = manifold
                .points
                .iter()
                .filter(|p| !p.dist.is_nan() && p.dist < TAU)
                .map(|p| {
                    (
                        p.dist,
                        Point3::new(p.local_p2.x, p.local_p2.y, p.local_p2.z),
                    )
                })
                .collect();
            let got: Vec<(f64, Point3<f64>)> = ours
                .iter()
                .map(|c| (c.separation, c.object_point))
                .collect();
            // The same points up to round-off (hulls take the vertex GJK's direction),
            // each repeated possibly a different number of times by a degenerate feature
            // pair (the caller's duplicate merging removes repeats).
            let near = |(d, p): &(f64, Point3<f64>), (e, q): &(f64, Point3<f64>)| {
                (d - e).abs() < 1e-12 && (p - q).norm() < 1e-12
            };
            for g in &got {
                assert!(
                    theirs.iter().any(|t| near(g, t)),
                    "{name}: gap {gap}: {got:?} vs {theirs:?}"
                );
            }
            for t in &theirs {
                assert!(
                    got.iter().any(|g| near(g, t)),
                    "{name}: gap {gap}: {got:?} vs {theirs:?}"
                );
            }
            if theirs.is_empty() {
                beyond += 1;
            } else {
                with_points += 1;
            }
        }
    }
    // Both sides of the threshold were met.
    assert!(
        with_points > 100 && beyond > 100,
        "{with_points} with points, {beyond} beyond"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn random_poses_and_soups_never_panic(
        pos in proptest::array::uniform3(-0.2..0.2f64),
        rot in proptest::array::uniform3(-PI..PI),
        spread in 0.0..1.0f64,
        soup in proptest::collection::vec(proptest::array::uniform3(-0.05..0.05f64), 3..30),
    ) {
        let n = soup.len() as u32;
        let mesh = TriMesh {
            vertices: soup.iter().map(|p| Point3::new(p[0], p[1], p[2])).collect(),
            triangles: (0..n).map(|i| [i, (i * 7 + 1) % n, (i * 13 + 2) % n]).collect(),
        };
        let Ok(object) = GraspObject::new(&mesh) else { return Ok(()); };
        let sim = barrett();
        let pregrasp = Pregrasp {
            pose: Pose {
                position: Point3::new(pos[0], pos[1], pos[2]),
                orientation: UnitQuaternion::from_euler_angles(rot[0], rot[1], rot[2]),
            },
            spread,
            target: Point3::origin(),
        };
        let out = sim.simulate(&object, &pregrasp).unwrap();
        prop_assert!(out.contacts.iter().all(|c| c.separation < TAU));
        if out.status != GraspStatus::Ok {
            prop_assert!(out.contacts.is_empty());
        }
    }
}

// ------------------------------------------------------------------ performance note

/// The shared analytic sphere, centre as an array.
fn uv_sphere(c: [f64; 3], r: f64, naz: u32, nlat: u32) -> TriMesh {
    crate::objects::uv_sphere(Point3::from(c), r, naz, nlat)
}

#[test]
fn the_link_pairs_box_gap_is_the_face_axis_test_and_a_lower_bound() {
    // `box_gap` takes the face axes of the classic rotation-matrix form of the box-box
    // separating-axis test. Against the test written out with normalised axes, for
    // Barrett link boxes (a box and a hull's bounding box) in random poses, it must give
    // the same gap, and never more than GJK's distance between the shapes.
    let sim = barrett();
    let (pa_id, pb_id) = (link(&sim, "f1_proximal"), link(&sim, "f3_distal"));
    let (sa, sb) = (&sim.shapes[pa_id][0], &sim.shapes[pb_id][0]);
    let mut stream = crate::stream::Stream::new(9, 1, 0);
    let mut next = || stream.next_f64();
    let reference = |la: &Isometry3<f64>, lb: &Isometry3<f64>| {
        let frame = |l: &Isometry3<f64>, s: &parry::LinkShape| {
            let iso = l * s.local;
            let (c, h) = s.local_box;
            let axes = [Vector3::x(), Vector3::y(), Vector3::z()].map(|e| iso.rotation * e);
            let centre = iso * Point3::new(c.x, c.y, c.z);
            (centre.coords, axes, [h.x, h.y, h.z])
        };
        // No edge-pair axis (none has a sine of at least infinity); 0 where no axis
        // separates.
        crate::testing::box_axis_gap(&frame(la, sa), &frame(lb, sb), f64::INFINITY).max(0.0)
    };
    let (mut apart, mut tight) = (0, 0);
    for k in 0..2000 {
        let random_pose = |next: &mut dyn FnMut() -> f64| {
            let axis = Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5);
            Isometry3::new(
                Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 0.2,
                axis.normalize() * (next() * PI),
            )
        };
        let la = random_pose(&mut next);
        let mut lb = random_pose(&mut next);
        if k % 4 == 0 {
            // Some pairs nearly parallel, where the edge axes degenerate.
            lb.rotation = la.rotation * UnitQuaternion::from_euler_angles(1e-5, 0.0, 2e-5);
        }
        let gap = parry::box_gap(&la, sa, &lb, sb);
        let want = reference(&la, &lb);
        assert!((gap - want).abs() < 1e-12, "pair {k}: {gap} vs {want}");
        let d = parry::distance_between(&la, sa, &lb, sb).unwrap();
        assert!(
            gap <= d + 1e-12,
            "pair {k}: gap {gap} above the distance {d}"
        );
        if d > 0.0 {
            apart += 1;
            tight += usize::from(gap >= 0.5 * d);
        }
    }
    // Far apart, the gap is the bound the closing phase steps by: near the distance.
    assert!(apart > 1000 && tight * 10 > apart * 9, "{tight} of {apart}");
}

#[test]
fn a_links_own_hinge_distances_are_those_of_its_posed_axis() {
    // link_motion takes the distance of each shape vertex from the link's own joint axis
    // from a table built once. In posed hands, the axis found from the parent's pose and
    // the joint origin must give the same distances.
    let sim = barrett();
    let mesh = cuboid([-0.02, -0.02, 0.1], [0.02, 0.02, 0.14]);
    let object = GraspObject::new(&mesh).unwrap();
    let dofs = [0.3, 0.0, 0.0, 0.0];
    let joints = sim.hand().joint_values(&dofs).unwrap();
    let mut closing = CloseState::new(&sim, &object.shape, Isometry3::identity(), &joints, &dofs);
    let mut checked = 0;
    for s in [0.0, 0.7, 1.9] {
        let poses = closing.poses(s);
        for (l, own) in sim.own.iter().enumerate() {
            let Some(own) = own else { continue };
            let j = &sim.hand().joints()[own.joint];
            let frame = poses[l].inverse() * poses[j.parent] * j.origin;
            let axis = frame.rotation * j.axis.into_inner();
            let origin = Point3::from(frame.translation.vector);
            let mut k = 0;
            for shape in &sim.shapes[l] {
                // The bounding points written out: corners, or a round shape's sphere.
                let points: Vec<(Point3<f64>, f64)> = if shape.corners.is_empty() {
                    vec![(shape.centre, shape.radius)]
                } else {
                    shape.corners.iter().map(|c| (*c, 0.0)).collect()
                };
                for (p, pad) in points {
                    let want = axis.cross(&(p - origin)).norm() + pad;
                    assert!((own.dist[k] - want).abs() < 1e-12, "link {l} vertex {k}");
                    k += 1;
                    checked += 1;
                }
            }
            assert_eq!(k, own.dist.len());
            assert_eq!(own.max, own.dist.iter().copied().fold(0.0, f64::max));
        }
    }
    // Every link but the palm hangs from a revolute joint: 2 knuckles and 3 proximal
    // boxes (8 corners), 3 distal hulls (16 points), at 3 times.
    assert_eq!(sim.own.iter().filter(|o| o.is_some()).count(), 8);
    assert_eq!(checked, 3 * (5 * 8 + 3 * 16));
}

#[test]
fn hull_face_planes_bound_the_hull_and_spare_only_far_triangles() {
    // The contacts phase skips a triangle wholly beyond one of a hull's face planes by
    // the threshold: every plane must hold the hull and touch it along a face, and a
    // triangle it rules out must be at least the threshold away (parry's distance).
    let sim = barrett();
    let distal = sim.hand().link_index("f2_distal").unwrap();
    let shape = &sim.shapes[distal][0];
    assert!(shape.faces.len() >= 8, "{} faces", shape.faces.len());
    for &(n, offset) in &shape.faces {
        assert!((n.norm() - 1.0).abs() < 1e-12);
        let on = shape
            .corners
            .iter()
            .filter(|c| (n.dot(&c.coords) - offset).abs() < 1e-9)
            .count();
        assert!(on >= 3, "a plane through {on} corners");
        assert!(
            shape
                .corners
                .iter()
                .all(|c| n.dot(&c.coords) <= offset + 1e-12)
        );
    }
    let link = Isometry3::new(
        Vector3::new(0.01, 0.02, -0.03),
        Vector3::new(0.3, -1.1, 0.7),
    );
    let world = shape.faces_at(&link);
    let mut seed = 7u64;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let centre = link * shape.centre;
    let (mut spared, mut near) = (0, 0);
    for _ in 0..3000 {
        let mut corner = || {
            let v = Vector3::new(uniform(), uniform(), uniform()).normalize();
            centre
                + v * (shape.radius * (0.6 + 0.5 * uniform().abs()))
                + Vector3::new(uniform(), uniform(), uniform()) * 4e-3
        };
        let tri = [corner(), corner(), corner()];
        let triangle = parry3d_f64::shape::Triangle::new(
            parry::to_vec(&tri[0].coords),
            parry::to_vec(&tri[1].coords),
            parry::to_vec(&tri[2].coords),
        );
        let rules_out = parry::beyond_a_face(&world, &triangle, TAU);
        let exact = parry3d_f64::query::distance(
            &parry::to_pose(&(link * shape.local)),
            shape.dyn_shape(),
            &parry3d_f64::math::Pose::IDENTITY,
            &triangle,
        )
        .unwrap()
        .distance;
        if rules_out {
            spared += 1;
            assert!(exact >= TAU - 1e-12, "ruled out at {exact}");
        } else if exact < 2e-3 {
            near += 1;
        }
    }
    assert!(spared > 100 && near > 10, "{spared} spared, {near} near");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// The hull contact manifold built on the vertex GJK is parry's (points, separations
    /// and normal within 1e-9) for the Barrett distal hull near a triangle, from
    /// touching to beyond the prediction, whatever direction GJK starts from, unless the
    /// directions pick different tied features (then the same contacts after merging);
    /// where it declines, the shapes touch.
    #[test]
    fn the_hull_manifold_is_parrys(
        angles in prop::array::uniform3(-3.2f64..3.2),
        normal in prop::array::uniform2(-3.2f64..3.2),
        gap in -1e-5f64..3e-4,
        corners in prop::array::uniform3(prop::array::uniform2(-6e-3f64..6e-3)),
        tilt in prop::array::uniform3(-2e-4f64..2e-4),
        seed in prop::option::of(prop::array::uniform3(-1.0f64..1.0)),
    ) {
        use parry3d_f64::math::{Pose as PPose, Rotation, Vector as PVec};
        use parry3d_f64::query::{ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher};
        use parry3d_f64::shape::{ConvexPolyhedron, Triangle};
        let hand = Hand::builtin("barrett").unwrap();
        let distal = hand.link_index("f1_distal").unwrap();
        let crate::hand::Geometry::ConvexHull { points } = &hand.links()[distal].shapes[0].geometry else {
            panic!("the distal link is a hull");
        };
        let local: Vec<PVec> = points.iter().map(|p| parry::to_vec(&p.coords)).collect();
        let hull = ConvexPolyhedron::from_convex_hull(&local).unwrap();
        let pose = PPose::from_parts(
            PVec::new(0.01, -0.02, 0.03),
            Rotation::from_rotation_x(angles[0]) * Rotation::from_rotation_y(angles[1]) * Rotation::from_rotation_z(angles[2]),
        );
        let world: Vec<PVec> = local.iter().map(|&v| pose * v).collect();
        // A triangle `gap` below the hull's lowest vertex along a random direction.
        let n = PVec::new(normal[0].cos() * normal[1].cos(), normal[0].sin() * normal[1].cos(), normal[1].sin());
        let low = world.iter().copied().fold(world[0], |a, b| if b.dot(n) < a.dot(n) { b } else { a });
        let (e1, e2) = n.any_orthonormal_pair();
        let at = |k: usize| low - n * (gap + tilt[k]) + e1 * corners[k][0] + e2 * corners[k][1];
        let tri = Triangle::new(at(0), at(1), at(2));
        prop_assume!(tri.normal().is_some());
        let mut mine: ContactManifold<(), ()> = ContactManifold::with_data(0, 0, ());
        // Whatever GJK starts from (the caller passes the closing phase's direction).
        let seed = seed.map(|[x, y, z]| PVec::new(x, y, z));
        let done = parry::hull_triangle_manifold(&pose, &hull, &world, &tri, seed, &mut None, TAU, &mut mine);
        let mut theirs: ContactManifold<(), ()> = ContactManifold::with_data(0, 0, ());
        DefaultQueryDispatcher
            .contact_manifold_convex_convex(&pose.inverse(), &hull, &tri, None, None, TAU, &mut theirs)
            .unwrap();
        if !done {
            let d = parry3d_f64::query::distance(&pose, &hull, &PPose::IDENTITY, &tri).unwrap().distance;
            prop_assert!(d < 1e-9, "declined at distance {d}");
            return Ok(());
        }
        let kept = |m: &ContactManifold<(), ()>| m.points.iter().filter(|p| p.dist < TAU).copied().collect::<Vec<_>>();
        let (a, b) = (kept(&mine), kept(&theirs));
        if !a.is_empty() {
            prop_assert!((mine.local_n1 - theirs.local_n1).length() < 1e-9);
        }
        // Where the two directions (equal to 1e-9) still pick different hull features,
        // the features tie along them (a face edge-on to the direction: its two sides
        // differ by round-off), and either is a valid patch: then each point need only
        // lie within the merge radius of one of the other on both bodies, which the
        // caller's duplicate merging makes the same contact.
        use parry3d_f64::shape::{PolygonalFeature, PolygonalFeatureMap};
        let feature = |n: PVec| {
            let mut f = PolygonalFeature::default();
            hull.local_support_feature(n, &mut f);
            f.fid
        };
        let tied = feature(mine.local_n1) != feature(theirs.local_n1);
        let (reach, apart) = if tied { (DEFAULT_MERGE_RADIUS, TAU) } else { (1e-9, 1e-9) };
        // The same points (a degenerate feature pair may repeat one a different number
        // of times, which the caller's duplicate merging removes).
        let near = |p: &parry3d_f64::query::TrackedContact<()>, q: &parry3d_f64::query::TrackedContact<()>| {
            (p.local_p1 - q.local_p1).length() < reach
                && (p.local_p2 - q.local_p2).length() < reach
                && (p.dist - q.dist).abs() < apart
        };
        for p in &a {
            prop_assert!(b.iter().any(|q| near(p, q)), "{p:?} not in parry's {b:?} (tied {tied})");
        }
        for q in &b {
            prop_assert!(a.iter().any(|p| near(p, q)), "parry's {q:?} not in {a:?} (tied {tied})");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// The box contact manifold (parry's separating axes, `patch`'s clipping) is parry's
    /// `contact_manifold_cuboid_triangle` (points, separations and normal within 1e-9, in
    /// parry's order) for a box near a triangle, from slightly overlapping to beyond the
    /// prediction, over faces, edges and corners.
    #[test]
    fn the_box_manifold_is_parrys(
        half in prop::array::uniform3(1e-3f64..2e-2),
        angles in prop::array::uniform3(-3.2f64..3.2),
        normal in prop::array::uniform2(-3.2f64..3.2),
        gap in -1e-5f64..3e-4,
        corners in prop::array::uniform3(prop::array::uniform2(-2e-2f64..2e-2)),
        tilt in prop::array::uniform3(-2e-4f64..2e-4),
    ) {
        use parry3d_f64::math::{Pose as PPose, Rotation, Vector as PVec};
        use parry3d_f64::query::{ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher};
        use parry3d_f64::shape::{Cuboid, SupportMap, Triangle};
        let cuboid = Cuboid::new(PVec::new(half[0], half[1], half[2]));
        let pose = PPose::from_parts(
            PVec::new(0.01, -0.02, 0.03),
            Rotation::from_rotation_x(angles[0]) * Rotation::from_rotation_y(angles[1]) * Rotation::from_rotation_z(angles[2]),
        );
        // A triangle `gap` below the box's lowest point along a random direction.
        let n = PVec::new(normal[0].cos() * normal[1].cos(), normal[0].sin() * normal[1].cos(), normal[1].sin());
        let low = pose * cuboid.local_support_point(pose.rotation.inverse() * -n);
        let (e1, e2) = n.any_orthonormal_pair();
        let at = |k: usize| low - n * (gap + tilt[k]) + e1 * corners[k][0] + e2 * corners[k][1];
        let tri = Triangle::new(at(0), at(1), at(2));
        prop_assume!(tri.normal().is_some());
        let mut mine = Vec::new();
        parry::cuboid_triangle_contacts(&pose, &cuboid, &tri, TAU, |normal, x, y, g| {
            mine.push((normal, x, y, g));
        });
        let mut theirs: ContactManifold<(), ()> = ContactManifold::with_data(0, 0, ());
        DefaultQueryDispatcher
            .contact_manifold_convex_convex(&pose.inverse(), &cuboid, &tri, None, None, TAU, &mut theirs)
            .map_err(|e| TestCaseError::fail(format!("parry's box manifold: {e:?}")))?;
        let theirs_n = (pose.rotation * theirs.local_n1).normalize();
        let kept: Vec<_> = theirs.points.iter().filter(|p| p.dist < TAU).collect();
        prop_assert_eq!(mine.len(), kept.len(), "{:?} vs {:?}", mine, kept);
        for ((normal, x, y, g), q) in mine.iter().zip(&kept) {
            prop_assert!((*x - pose * q.local_p1).length() < 1e-9, "{x:?} vs {q:?}");
            prop_assert!((*y - q.local_p2).length() < 1e-9, "{y:?} vs {q:?}");
            prop_assert!((g - q.dist).abs() < 1e-9, "{g} vs {q:?}");
            prop_assert!((parry::to_vec(normal) - theirs_n).length() < 1e-9, "{normal:?} vs {theirs_n:?}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The approach orders its casts by `cast_lower_bound`, and skips a shape whose bound
    /// reaches the earliest hit: the bound must never exceed the exact cast, for every
    /// Barrett link shape (boxes, hulls, the palm's cylinder) at any pose and direction.
    #[test]
    fn the_cast_lower_bound_never_passes_the_cast(
        pos in prop::array::uniform3(-0.15f64..0.15),
        rot in prop::array::uniform3(-PI..PI),
        dir in prop::array::uniform3(-1.0f64..1.0),
        which in 0usize..3,
    ) {
        let Some(dir) = Vector3::new(dir[0], dir[1], dir[2]).try_normalize(1e-6) else {
            return Ok(());
        };
        let mesh = match which {
            0 => uv_sphere([0.0; 3], 0.04, 40, 21),
            1 => cuboid(mm([-30.0, -20.0, -45.0]), mm([30.0, 20.0, 45.0])),
            _ => z_cylinder(0.0, 0.0, 0.03, -0.06, 0.06, 32),
        };
        let object = GraspObject::new(&mesh).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let sim = barrett();
        let link = Isometry3::from_parts(
            Vector3::new(pos[0], pos[1], pos[2]).into(),
            UnitQuaternion::from_euler_angles(rot[0], rot[1], rot[2]),
        );
        let gap = 0.25 * TAU;
        for s in sim.shapes.iter().flatten() {
            let bound = parry::cast_lower_bound(&link, s, &dir, &object.shape, gap);
            let hit = parry::cast_linear(&link, s, &dir, &object.shape, 1.0, gap)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            // The cast stops within its tolerance of the target gap, a little early.
            if let Some(t) = hit {
                prop_assert!(bound <= t + 1e-6, "bound {bound} past the hit {t}");
            }
        }
    }
}

#[test]
fn the_cast_lower_bound_is_tight_head_on() -> Result<(), GraspError> {
    // Each Barrett shape, centred on the x axis and moving along it onto a 40 mm ball,
    // meets the ball where its bounding box meets the ball's box, up to the shape's own
    // rounding off its box (the bound is no use if it is far below the hit).
    let sim = barrett();
    let object = GraspObject::new(&uv_sphere([0.0; 3], 0.04, 100, 51))?;
    let gap = 0.25 * TAU;
    let dir = Vector3::x();
    let mut tight = 0;
    for s in sim.shapes.iter().flatten() {
        let centre = s.centre;
        let link = Isometry3::translation(-0.2 - centre.x, -centre.y, -centre.z);
        let bound = parry::cast_lower_bound(&link, s, &dir, &object.shape, gap);
        let Some(hit) = parry::cast_linear(&link, s, &dir, &object.shape, 1.0, gap)? else {
            panic!("head on, every shape meets the ball");
        };
        assert!(bound <= hit + 1e-6, "bound {bound} past the hit {hit}");
        assert!(bound > 0.0, "bound {bound}");
        if hit - bound < 1e-3 {
            tight += 1;
        }
    }
    assert!(
        tight * 2 >= sim.shapes.iter().flatten().count(),
        "{tight} tight"
    );
    Ok(())
}

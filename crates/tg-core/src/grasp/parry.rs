//! The one place that talks to parry: nalgebra <-> glam conversions, the object's
//! parry `TriMesh`, the link shapes, and the few queries the policy needs.
//!
//! parry 0.31 is glam-based (`Pose` = rotation + translation, `Vector` = `DVec3`);
//! the rest of tg-core is nalgebra. Every query here works in the object frame (the
//! object's pose is the identity) and returns nalgebra types.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::partitioning::BvhNode;
use parry3d_f64::query::gjk::{GJKResult, VoronoiSimplex};
use parry3d_f64::query::{
    self, ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher, QueryDispatcher,
    ShapeCastOptions, TrackedContact,
};
use parry3d_f64::shape::{
    Ball, Capsule, ConvexPolyhedron, Cuboid, Cylinder, PackedFeatureId, PolygonalFeature,
    PolygonalFeatureMap, Shape as ParryShape, SharedShape, SupportMap, TriMesh, TriMeshFlags,
    Triangle,
};

use super::tree::{Node, SurfaceTree, Visit};
use super::{GraspError, gjk, hinge, patch};
use crate::hand::{Geometry, Shape};
use crate::mesh;

/// An nalgebra isometry as a parry pose.
pub(super) fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        to_vec(&iso.translation.vector),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

/// A parry pose as an nalgebra isometry.
#[cfg(test)]
pub(super) fn to_iso(pose: &Pose) -> Isometry3<f64> {
    let r = pose.rotation;
    Isometry3::from_parts(
        nalgebra::Translation3::new(pose.translation.x, pose.translation.y, pose.translation.z),
        nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

/// An nalgebra vector as a glam vector.
pub(super) fn to_vec(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// A glam vector as an nalgebra point.
fn to_point(v: Vector) -> Point3<f64> {
    Point3::new(v.x, v.y, v.z)
}

/// A glam vector as an nalgebra vector.
fn to_vector(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// The vertices of the convex hull of `points` (interior and duplicate points dropped),
/// or `None` when they span no volume.
pub(crate) fn hull_vertices(points: &[Point3<f64>]) -> Option<Vec<Point3<f64>>> {
    let pts: Vec<Vector> = points.iter().map(|p| to_vec(&p.coords)).collect();
    let hull = ConvexPolyhedron::from_convex_hull(&pts)?;
    Some(hull.points().iter().map(|&v| to_point(v)).collect())
}

/// The object as parry sees it, built once per object.
pub(super) struct ObjectShape {
    mesh: TriMesh,
    /// Per parry triangle: its unit normal and plane offset (`None` if degenerate),
    /// computed once so the searches' per-triangle bounds need no square root.
    planes: Vec<Option<(Vector, f64)>>,
    /// The slab-bounded tree over the parry triangles for distance and contact searches.
    tree: SurfaceTree,
    /// Parry triangle index -> index in the caller's mesh (degenerate triangles are dropped).
    triangle_of: Vec<usize>,
    /// Every edge is shared by exactly two triangles, so "inside" is meaningful.
    closed: bool,
}

impl ObjectShape {
    /// Validates `tri` and builds the parry mesh: degenerate triangles dropped (and
    /// remembered, so reported triangle indices are the caller's), wound outward, with
    /// pseudo-normals (`ORIENTED`) for inside tests and duplicate vertices merged.
    pub(super) fn new(tri: &mesh::TriMesh) -> Result<Self, GraspError> {
        if let Some(i) = tri
            .vertices
            .iter()
            .position(|v| !v.iter().all(|c| c.is_finite()))
        {
            return Err(GraspError::BadMesh(format!("vertex {i} is not finite")));
        }
        let n = tri.vertices.len();
        let mut kept: Vec<[u32; 3]> = Vec::with_capacity(tri.triangles.len());
        let mut triangle_of = Vec::with_capacity(tri.triangles.len());
        for (t, idx) in tri.triangles.iter().enumerate() {
            let corner = |k: usize| tri.vertices.get(idx[k] as usize);
            let (Some(a), Some(b), Some(c)) = (corner(0), corner(1), corner(2)) else {
                return Err(GraspError::BadMesh(format!(
                    "triangle {t} has a vertex index out of range (mesh has {n} vertices)"
                )));
            };
            // parry drops (or mis-handles) triangles with repeated corners; dropping them
            // here keeps its triangle indices aligned with `triangle_of`.
            let area2 = (b - a).cross(&(c - a)).norm();
            if a == b || b == c || a == c || !(area2 > 0.0 && area2.is_finite()) {
                continue;
            }
            kept.push(*idx);
            triangle_of.push(t);
        }
        if kept.is_empty() {
            return Err(GraspError::BadMesh(
                "the mesh has no triangle with a positive area".into(),
            ));
        }
        let closed = is_closed(&tri.vertices, &kept);
        if closed && signed_volume(&tri.vertices, &kept) < 0.0 {
            // Inside tests need outward winding; the indices (not the triangles) flip.
            for t in &mut kept {
                t.swap(1, 2);
            }
        }
        let vertices: Vec<Vector> = tri.vertices.iter().map(|p| to_vec(&p.coords)).collect();
        let count = kept.len();
        let flags = TriMeshFlags::ORIENTED
            | TriMeshFlags::MERGE_DUPLICATE_VERTICES
            | TriMeshFlags::DELETE_DEGENERATE_TRIANGLES;
        let mesh = TriMesh::with_flags(vertices, kept, flags)
            .map_err(|e| GraspError::BadMesh(format!("parry rejected the mesh: {e}")))?;
        if mesh.num_triangles() != count {
            return Err(GraspError::BadMesh(format!(
                "parry kept {} of {count} triangles",
                mesh.num_triangles()
            )));
        }
        let planes = (0..count as u32)
            .map(|id| {
                let t = mesh.triangle(id);
                (t.b - t.a)
                    .cross(t.c - t.a)
                    .try_normalize()
                    .map(|n| (n, t.a.dot(n)))
            })
            .collect();
        let corners: Vec<[Vector; 3]> = (0..count as u32)
            .map(|id| {
                let t = mesh.triangle(id);
                [t.a, t.b, t.c]
            })
            .collect();
        let tree = SurfaceTree::new(&corners);
        Ok(Self {
            mesh,
            planes,
            tree,
            triangle_of,
            closed,
        })
    }

    /// The unit normal and plane offset of parry triangle `id`, if not degenerate.
    fn plane(&self, id: u32) -> Option<(Vector, f64)> {
        self.planes.get(id as usize).copied().flatten()
    }

    /// The caller's index of parry triangle `t`.
    fn triangle(&self, t: u32) -> usize {
        self.triangle_of
            .get(t as usize)
            .copied()
            .unwrap_or(usize::MAX)
    }

    /// The largest `dir . x` over the object's bounding box (`dir` in the object frame).
    pub(super) fn support(&self, dir: &Vector3<f64>) -> f64 {
        let aabb = self.mesh.local_aabb();
        let pick = |lo: f64, hi: f64, d: f64| if d >= 0.0 { hi * d } else { lo * d };
        pick(aabb.mins.x, aabb.maxs.x, dir.x)
            + pick(aabb.mins.y, aabb.maxs.y, dir.y)
            + pick(aabb.mins.z, aabb.maxs.z, dir.z)
    }

    /// Whether every edge of the mesh is shared by exactly two triangles.
    pub(super) fn is_closed(&self) -> bool {
        self.closed
    }

    /// [`hinge::least_turn`] against this object's triangles.
    pub(super) fn least_turn(
        &self,
        profile: &hinge::Profile,
        rotation: [[f64; 3]; 3],
        translation: [f64; 3],
        with_axis: bool,
        least: f64,
        limit: f64,
    ) -> (f64, Option<u32>) {
        let n = self.mesh.num_triangles() as u32;
        hinge::least_turn(
            profile,
            rotation,
            translation,
            with_axis,
            &self.tree,
            |id| {
                (id < n).then(|| {
                    let t = self.mesh.triangle(id);
                    [t.a, t.b, t.c]
                })
            },
            least,
            limit,
        )
    }
}

/// Whether every undirected edge (on welded positions) belongs to exactly two triangles.
fn is_closed(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> bool {
    // Weld by exact position so split vertices of one surface count as one.
    let mut order: Vec<u32> = (0..vertices.len() as u32).collect();
    let key = |i: u32| {
        vertices
            .get(i as usize)
            .map_or([0u64; 3], |p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
    };
    order.sort_by_key(|&i| (key(i), i));
    let mut weld = vec![0u32; vertices.len()];
    let mut rep = 0u32;
    for (k, &i) in order.iter().enumerate() {
        if k == 0 || key(i) != key(order[k - 1]) {
            rep = i;
        }
        if let Some(w) = weld.get_mut(i as usize) {
            *w = rep;
        }
    }
    let w = |i: u32| weld.get(i as usize).copied().unwrap_or(i);
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(triangles.len() * 3);
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (w(t[k]), w(t[(k + 1) % 3]));
            edges.push((a.min(b), a.max(b)));
        }
    }
    edges.sort_unstable();
    let mut k = 0;
    while k < edges.len() {
        let mut m = k + 1;
        while m < edges.len() && edges[m] == edges[k] {
            m += 1;
        }
        if m - k != 2 {
            return false;
        }
        k = m;
    }
    true
}

/// The signed volume enclosed by the triangles (positive when wound outward).
fn signed_volume(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> f64 {
    let at = |i: u32| {
        vertices
            .get(i as usize)
            .map_or_else(Vector3::zeros, |p| p.coords)
    };
    triangles
        .iter()
        .map(|t| at(t[0]).dot(&at(t[1]).cross(&at(t[2]))) / 6.0)
        .sum()
}

/// One convex collision shape of a link, converted for parry.
pub(super) struct LinkShape {
    /// The parry shape frame in the link frame.
    pub local: Isometry3<f64>,
    shape: SharedShape,
    /// Bounding-sphere centre in the link frame.
    pub centre: Point3<f64>,
    /// Bounding-sphere radius.
    pub radius: f64,
    /// The shape's bounding box in its parry frame: centre and half extents.
    pub(super) local_box: (Vector, Vector),
    /// The vertices of a box or convex hull in the link frame (empty for round shapes):
    /// a convex function of the point, such as the distance to an axis, peaks at one.
    pub corners: Vec<Point3<f64>>,
    /// A convex hull's face planes in the link frame, as (unit outward normal, offset):
    /// the hull lies where `n . x <= offset` for each (empty for other shapes, whose
    /// faces, if any, are among the axes every bound already tests).
    pub(super) faces: Vec<(Vector3<f64>, f64)>,
}

impl LinkShape {
    /// Converts a hand shape; `key` names it in errors.
    pub(super) fn new(shape: &Shape, key: &str) -> Result<Self, GraspError> {
        let (extra, parry): (Isometry3<f64>, SharedShape) = match &shape.geometry {
            Geometry::Box { half_extents } => (
                Isometry3::identity(),
                SharedShape::new(Cuboid::new(to_vec(half_extents))),
            ),
            Geometry::Sphere { radius } => {
                (Isometry3::identity(), SharedShape::new(Ball::new(*radius)))
            }
            Geometry::Cylinder {
                radius,
                half_length,
            } => (
                // parry's cylinder runs along its y axis, ours along z: turn y onto z.
                Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2),
                SharedShape::new(Cylinder::new(*half_length, *radius)),
            ),
            Geometry::Capsule { a, b, radius } => (
                Isometry3::identity(),
                SharedShape::new(Capsule::new(to_vec(&a.coords), to_vec(&b.coords), *radius)),
            ),
            Geometry::ConvexHull { points } => {
                let pts: Vec<Vector> = points.iter().map(|p| to_vec(&p.coords)).collect();
                let hull = ConvexPolyhedron::from_convex_hull(&pts).ok_or_else(|| {
                    GraspError::BadHand(format!("{key}: parry cannot build its convex hull"))
                })?;
                (Isometry3::identity(), SharedShape::new(hull))
            }
        };
        let local = shape.pose * extra;
        let sphere = parry.compute_local_bounding_sphere();
        let aabb = parry.compute_local_aabb();
        let local_box = ((aabb.mins + aabb.maxs) * 0.5, (aabb.maxs - aabb.mins) * 0.5);
        let corners = if let Some(c) = parry.as_cuboid() {
            let h = c.half_extents;
            (0..8)
                .map(|k| {
                    let sign = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
                    local * Point3::new(sign(1) * h.x, sign(2) * h.y, sign(4) * h.z)
                })
                .collect()
        } else if let Some(hull) = parry.as_convex_polyhedron() {
            hull.points().iter().map(|&v| local * to_point(v)).collect()
        } else {
            Vec::new()
        };
        let faces = parry
            .as_convex_polyhedron()
            .map(|hull| {
                hull.faces()
                    .iter()
                    .filter_map(|f| (local.rotation * to_vector(f.normal)).try_normalize(1e-12))
                    .map(|n| {
                        let offset = corners
                            .iter()
                            .map(|c| n.dot(&c.coords))
                            .fold(f64::NEG_INFINITY, f64::max);
                        (n, offset)
                    })
                    .collect()
            })
            .unwrap_or_default();
        Ok(Self {
            local_box,
            corners,
            faces,
            local,
            centre: local * to_point(sphere.center),
            radius: sphere.radius,
            shape: parry,
        })
    }

    /// The points whose distance from an axis, plus their pad, bounds that of every
    /// point of the shape (a convex function peaks at a vertex): the corners with pad 0,
    /// or for round shapes the bounding-sphere centre with its radius.
    pub(super) fn bounding_points(&self) -> impl Iterator<Item = (Point3<f64>, f64)> + '_ {
        let round = self
            .corners
            .is_empty()
            .then_some((self.centre, self.radius));
        self.corners.iter().map(|c| (*c, 0.0)).chain(round)
    }

    /// A convex hull's face planes (see [`Self::faces`]) with its link frame at `link`
    /// (object frame).
    pub(super) fn faces_at(&self, link: &Isometry3<f64>) -> Vec<(Vector, f64)> {
        self.faces
            .iter()
            .map(|(n, offset)| {
                let n = link.rotation * n;
                (to_vec(&n), offset + n.dot(&link.translation.vector))
            })
            .collect()
    }

    /// The parry shape (in its own frame, `local` in the link frame).
    pub(super) fn dyn_shape(&self) -> &dyn ParryShape {
        &*self.shape
    }

    /// The separating-axis bounds of the shape at `pose`; `corners` are its vertices
    /// there ([`Posed::corners`]).
    fn extents<'a>(
        &self,
        pose: &Pose,
        support: &dyn SupportMap,
        hint: Option<Vector>,
        corners: &'a [Vector],
    ) -> Extents<'a> {
        let cuboid = self.shape.as_cuboid();
        // A box's projections are analytic; a hull's are one pass over its vertices.
        let vertices = if cuboid.is_some() { &[][..] } else { corners };
        Extents::new(pose, support, cuboid, vertices, self.local_box, hint)
    }
}

/// A parry query failed (an unsupported shape pair; not expected for our shapes).
fn unsupported(what: &str) -> GraspError {
    GraspError::Query(what.to_string())
}

/// Whether the shape at `link` (link frame in the object frame) overlaps the object:
/// it meets a triangle, or (closed meshes only) lies inside the solid.
pub(super) fn overlaps(
    link: &Isometry3<f64>,
    s: &LinkShape,
    object: &ObjectShape,
) -> Result<bool, GraspError> {
    let pose = to_pose(&(link * s.local));
    let hit = query::intersection_test(&pose, s.dyn_shape(), &Pose::IDENTITY, &object.mesh)
        .map_err(|_| unsupported("intersection test"))?;
    if hit.intersecting {
        return Ok(true);
    }
    if object.closed {
        // A shape that meets no triangle is either wholly inside or wholly outside, so
        // any one of its points decides. Its point farthest out from the object's box
        // centre is usually outside the box, which proves "outside" for the price of a
        // support query; only otherwise is the point-in-mesh test needed.
        use parry3d_f64::query::PointQuery;
        let aabb = object.mesh.local_aabb();
        let centre = to_vec(&(link * s.centre).coords);
        let out = (centre - aabb.center())
            .try_normalize()
            .unwrap_or(Vector::X);
        let probe = s
            .dyn_shape()
            .as_support_map()
            .map_or(centre, |support| support.support_point(&pose, out));
        if probe.cmplt(aabb.mins).any() || probe.cmpgt(aabb.maxs).any() {
            return Ok(false);
        }
        return Ok(object.mesh.contains_point(&Pose::IDENTITY, probe));
    }
    Ok(false)
}

/// The travel along the unit `dir` (object frame) after which the shape comes within
/// `gap` of the object, if that happens within `max_travel`: parry's exact linear shape
/// cast against each candidate triangle, the candidates found best first in the mesh's
/// tree with separating-axis (slab) bounds on the time of impact.
pub(super) fn cast_linear(
    link: &Isometry3<f64>,
    s: &LinkShape,
    dir: &Vector3<f64>,
    object: &ObjectShape,
    max_travel: f64,
    gap: f64,
) -> Result<Option<f64>, GraspError> {
    let pose = to_pose(&(link * s.local));
    let shape = s.dyn_shape();
    let vel = to_vec(dir);
    let Some(support) = shape.as_support_map() else {
        let options = ShapeCastOptions {
            max_time_of_impact: max_travel,
            target_distance: gap,
            stop_at_penetration: true,
            compute_impact_geometry_on_penetration: false,
        };
        let hit = query::cast_shapes(
            &pose,
            vel,
            shape,
            &Pose::IDENTITY,
            Vector::ZERO,
            &object.mesh,
            options,
        )
        .map_err(|_| unsupported("shape cast"))?;
        return Ok(hit
            .map(|h| h.time_of_impact)
            .filter(|t| t.is_finite() && *t <= max_travel));
    };
    let posed = Posed::new(link, s);
    let extents = s.extents(&pose, support, None, posed.corners());
    let mesh = &object.mesh;
    let n = mesh.num_triangles() as u32;
    let vertices = posed.polytope();
    let sweep = Sweep::new(&extents, vel, gap);
    let best = mesh.bvh().find_best(
        max_travel,
        |node: &BvhNode, best| sweep.entry_time_box(node.mins(), node.maxs(), best),
        |id, best| {
            if id >= n {
                return None;
            }
            let t = mesh.triangle(id);
            let plane = object.plane(id);
            if sweep.entry_time_triangle(&extents, &t, plane, support, &pose, vel, best) >= best {
                return None;
            }
            if let Some(v) = vertices {
                return gjk::cast(v, vel, &[t.a, t.b, t.c], gap, best);
            }
            let options = ShapeCastOptions {
                max_time_of_impact: best,
                target_distance: gap,
                stop_at_penetration: true,
                compute_impact_geometry_on_penetration: false,
            };
            // The triangle is static in the object frame; the shape moves at `vel`.
            DefaultQueryDispatcher
                .cast_shapes(&pose, vel, &t, shape, options)
                .ok()
                .flatten()
                .map(|h| h.time_of_impact)
                .filter(|toi| toi.is_finite())
        },
    );
    Ok(best.map(|(_, t)| t).filter(|t| *t <= max_travel))
}

/// A lower bound on the travel along the unit `dir` before the shape comes within `gap`
/// of the object (`f64::MAX`: never): its slab entry time into the object's box. Cheap
/// enough to order the approach's casts, so that the earliest hit usually comes first
/// and bounds the others (descending the surface tree a few levels ordered no better).
pub(super) fn cast_lower_bound(
    link: &Isometry3<f64>,
    s: &LinkShape,
    dir: &Vector3<f64>,
    object: &ObjectShape,
    gap: f64,
) -> f64 {
    let pose = to_pose(&(link * s.local));
    let Some(support) = s.dyn_shape().as_support_map() else {
        return 0.0;
    };
    let posed = Posed::new(link, s);
    let extents = s.extents(&pose, support, None, posed.corners());
    let aabb = object.mesh.local_aabb();
    Sweep::new(&extents, to_vec(dir), gap).entry_time_box(aabb.mins, aabb.maxs, f64::MAX)
}

/// Whether the triangle lies wholly at least `prediction` beyond one of a hull's face
/// planes `faces` ([`LinkShape::faces_at`]): then it is at least that far from the hull,
/// which spares the contacts phase its GJK.
pub(super) fn beyond_a_face(faces: &[(Vector, f64)], t: &Triangle, prediction: f64) -> bool {
    face_gap(faces, t, prediction).0 >= prediction
}

/// The farthest the triangle lies wholly beyond one of a hull's face planes `faces`
/// (a lower bound on their distance; 0 if none), stopping once it reaches `enough`, with
/// the index of the face that reached it (the count if none did).
/// A hull's side faces are not among the axes of its [`Extents`], and near contact
/// they are what rules out most triangles of a smooth patch that pass those axes
/// (measured: 86% of the near GJK calls on the bench's sphere find nothing better).
pub(super) fn face_gap(faces: &[(Vector, f64)], t: &Triangle, enough: f64) -> (f64, usize) {
    let mut gap = 0.0f64;
    for (k, &(n, offset)) in faces.iter().enumerate() {
        let low = below(below(t.a.dot(n), t.b.dot(n)), t.c.dot(n));
        gap = above(gap, low - offset);
        if gap >= enough {
            return (gap, k);
        }
    }
    (gap, faces.len())
}

/// The contact manifold of a box (at `pose`, object frame) with a triangle, as parry's
/// `contact_manifold_cuboid_triangle` builds it: the separating-axis test over the box's
/// faces, the triangle's normal and the edge pairs picks the normal, and the box's face
/// along it is clipped against the triangle ([`patch`], with parry's features). Calls
/// `point(normal, on_box, on_triangle, gap)` (object frame, the normal unit from the box
/// into the object) for each point with `gap < prediction`; nothing where the shapes are
/// farther apart than `prediction` along an axis. The tests are parry's, done in the box
/// frame with the triangle placed once (parry places it, or the support directions,
/// for each): the same axes and points up to round-off, 1% fewer instructions per
/// Barrett grasp on the bench's sphere.
pub(super) fn cuboid_triangle_contacts(
    pose: &Pose,
    cuboid: &Cuboid,
    t: &Triangle,
    prediction: f64,
    mut point: impl FnMut(Vector3<f64>, Vector, Vector, f64),
) {
    // Everything in the box's frame, where its support along any axis is `h . |u|`: the
    // triangle is placed there once (parry's routines each place it or the support
    // directions again) and every test reads its corners.
    let pos12 = pose.inverse();
    let corners = [pos12 * t.a, pos12 * t.b, pos12 * t.c];
    let [a, b, c] = corners;
    let h = cuboid.half_extents;
    // The box's faces: the triangle's extent along each axis against the box's.
    let mut faces = (-f64::MAX, Vector::ZERO);
    for i in 0..3 {
        let (lo, hi) = (
            below(below(a[i], b[i]), c[i]),
            above(above(a[i], b[i]), c[i]),
        );
        // Along -e_i the triangle's support toward e_i is its highest corner.
        for (sep, sign) in [(-hi - h[i], -1.0), (lo - h[i], 1.0)] {
            if sep > faces.0 {
                faces = (sep, axis_unit(i) * sign);
            }
        }
    }
    if faces.0 > prediction {
        return;
    }
    // The triangle's normal, turned to face the box (from the triangle towards it).
    let mut normal = (-f64::MAX, Vector::ZERO);
    if let Some(n) = (b - a).cross(c - a).try_normalize() {
        let n = if a.dot(n) <= 0.0 { n } else { -n };
        // The box's corner lowest along n, against the triangle's plane.
        normal = (-(h.dot(n.abs())) - a.dot(n), n);
    }
    if normal.0 > prediction {
        return;
    }
    // The nine edge pairs: e_k x edge, both senses.
    let mut edges = (-f64::MAX, Vector::X);
    for (e, (p, q)) in [(b - a, (a, c)), (c - b, (a, c)), (a - c, (a, b))] {
        for k in 0..3 {
            let axis = axis_unit(k).cross(e);
            let n2 = axis.length_squared();
            if n2 <= f64::EPSILON {
                continue;
            }
            let inv = 1.0 / n2.sqrt();
            let reach = h.dot(axis.abs()) * inv;
            let (lo, hi) = (
                below(p.dot(axis), q.dot(axis)) * inv,
                above(p.dot(axis), q.dot(axis)) * inv,
            );
            if lo - reach > edges.0 {
                edges = (lo - reach, axis * inv);
            }
            if -hi - reach > edges.0 {
                edges = (-hi - reach, -axis * inv);
            }
        }
    }
    if edges.0 > prediction {
        return;
    }
    let n1 = if normal.0 > faces.0 && normal.0 > edges.0 {
        -normal.1
    } else if edges.0 > faces.0 {
        edges.1
    } else {
        faces.1
    };
    let Some(world) = to_vector(pose.rotation * n1).try_normalize(1e-12) else {
        return;
    };
    let face = cuboid.support_face(n1);
    let a = patch::Feature {
        corners: face.vertices.get(..face.num_vertices).unwrap_or(&[]),
    };
    patch::patch(a, patch::Feature { corners: &corners }, n1, |x, y, gap| {
        if gap < prediction && !gap.is_nan() {
            point(world, *pose * x, *pose * y, gap);
        }
    });
}

/// The unit vector along coordinate axis `i` (0, 1, 2).
fn axis_unit(i: usize) -> Vector {
    match i {
        0 => Vector::X,
        1 => Vector::Y,
        _ => Vector::Z,
    }
}

/// The contact manifold of a convex-hull shape (at `pose`, object frame; `vertices` its
/// vertices there) with a triangle, as parry's polygonal-feature manifold builds it
/// (`contact_manifold_pfm_pfm`: the two support features along the separating direction,
/// clipped, plus the closest pair itself) but with the separating direction from the
/// vertex GJK, started from `seed` (from the triangle towards the hull: the link's last
/// separating direction from the closing phase, near the answer, saves 0.7-1.7% of the
/// instructions per grasp on the sphere and mug over a fixed axis; the contacts are the
/// same up to round-off, except that where a face lies parallel to the triangle GJK may
/// pick another of the face's closest pairs), or from `start` where it holds a simplex
/// (the last call's, on a neighbouring triangle of the patch: 0.6-1.8% fewer instructions
/// per grasp on the mug and sphere), its triangle corners moved to this triangle's
/// nearest (they index the triangle, so unmoved they would name arbitrary corners here:
/// moved, 1.2% fewer instructions on the sphere), which it then holds this call's, with
/// this triangle's corners. Returns false,
/// leaving `manifold` untouched, where the shapes touch or overlap: parry's routine (with
/// its penetration depth) takes those.
#[allow(clippy::too_many_arguments)]
pub(super) fn hull_triangle_manifold(
    pose: &Pose,
    hull: &ConvexPolyhedron,
    vertices: &[Vector],
    t: &Triangle,
    seed: Option<Vector>,
    start: &mut Option<(gjk::Simplex, [Vector; 3])>,
    prediction: f64,
    manifold: &mut ContactManifold<(), ()>,
) -> bool {
    let corners = [t.a, t.b, t.c];
    let warm = start.map(|(s, old)| s.moved(&old, &corners));
    let (found, last) = gjk::closest(vertices, &corners, seed, warm, prediction);
    if let Some(last) = last {
        *start = Some((last, corners));
    }
    let (pa, pb) = match found {
        gjk::Gjk::Beyond(_) => return true,
        gjk::Gjk::Overlap => return false,
        gjk::Gjk::Closest(pa, pb) => (pa, pb),
    };
    // Shape 1 is the hull in its own frame, shape 2 the triangle in the object frame.
    let pos12 = pose.inverse();
    let (p1, p2_1) = (pos12 * pa, pos12 * pb);
    let Some(n1) = (p2_1 - p1).try_normalize() else {
        return false;
    };
    let n2 = pose.rotation * -n1;
    let (mut f1, mut f2) = (PolygonalFeature::default(), PolygonalFeature::default());
    hull.local_support_feature_toward(n1, p1, &mut f1);
    t.local_support_feature_toward(n2, pb, &mut f2);
    if f1.num_vertices == 2 && f2.num_vertices == 2 {
        PolygonalFeature::contacts(&pos12, pose, n1, n2, &f1, &f2, manifold, false);
    } else {
        let corners2 = f2.vertices.map(|v| pos12 * v);
        let a = patch::Feature {
            corners: f1.vertices.get(..f1.num_vertices).unwrap_or(&[]),
        };
        let b = patch::Feature {
            corners: corners2.get(..f2.num_vertices).unwrap_or(&[]),
        };
        patch::patch(a, b, n1, |x, y, gap| {
            manifold.points.push(TrackedContact::new(
                x,
                *pose * y,
                PackedFeatureId::UNKNOWN,
                PackedFeatureId::UNKNOWN,
                gap,
            ));
        });
    }
    manifold.points.push(TrackedContact::new(
        p1,
        pb,
        PackedFeatureId::UNKNOWN,
        PackedFeatureId::UNKNOWN,
        (p2_1 - p1).dot(n1),
    ));
    manifold.local_n1 = n1;
    manifold.local_n2 = n2;
    true
}

/// Corners a posed shape keeps on the stack (a Barrett hull has 16; larger URDF hulls
/// spill to the heap). Every query builds one and moves it, so it is no larger than
/// needed: 16 rather than 32 saved 0.2-0.3% of the instructions per grasp.
const STACK_CORNERS: usize = 16;

/// A link shape's vertices (box or hull corners) in the object frame, computed once per
/// query for its bounds and the vertex GJK: on the stack when they fit, else on the heap.
struct Posed {
    buf: [Vector; STACK_CORNERS],
    spill: Vec<Vector>,
    count: usize,
}

impl Posed {
    /// The corners of `s` with its link frame at `link` (none for round shapes).
    fn new(link: &Isometry3<f64>, s: &LinkShape) -> Self {
        let at = to_pose(link);
        let mut posed = Self {
            buf: [Vector::ZERO; STACK_CORNERS],
            spill: Vec::new(),
            count: s.corners.len(),
        };
        if posed.count <= posed.buf.len() {
            for (slot, c) in posed.buf.iter_mut().zip(&s.corners) {
                *slot = at * to_vec(&c.coords);
            }
        } else {
            posed.spill = s.corners.iter().map(|c| at * to_vec(&c.coords)).collect();
        }
        posed
    }

    /// The corners (empty for round shapes).
    fn corners(&self) -> &[Vector] {
        if self.spill.is_empty() {
            self.buf.get(..self.count).unwrap_or(&[])
        } else {
            &self.spill
        }
    }

    /// The corners, if the shape has any (the vertex GJK applies).
    fn polytope(&self) -> Option<&[Vector]> {
        Some(self.corners()).filter(|c| !c.is_empty())
    }
}

/// The time window `(enter, leave)` in which an interval `[lo, hi]` moving at `v` per
/// unit time overlaps the static `[b_lo, b_hi]`; `inv` is `1 / v` (any value where `v`
/// is 0), so that a cast's search, whose speeds are fixed, multiplies instead of dividing.
fn slab_window(lo: f64, hi: f64, v: f64, inv: f64, b_lo: f64, b_hi: f64) -> (f64, f64) {
    if v > 0.0 {
        ((b_lo - hi) * inv, (b_hi - lo) * inv)
    } else if v < 0.0 {
        ((b_hi - lo) * inv, (b_lo - hi) * inv)
    } else if lo <= b_hi && hi >= b_lo {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        (f64::INFINITY, f64::NEG_INFINITY)
    }
}

/// `1 / v`, or 0 where `v` is 0 (see [`slab_window`]).
fn reciprocal(v: f64) -> f64 {
    if v == 0.0 { 0.0 } else { 1.0 / v }
}

/// Where an [`Extents`] keeps its hint axis, after the three world and three shape axes.
const HINT: usize = 6;

/// Separating-axis bounds of one convex shape: its extent along the world axes and its
/// own frame's axes. The gap between two sets' extents along any unit axis is a lower
/// bound on their distance, and the shape's own axes make it tight for its faces, where
/// the axis-aligned box of a rotated link is loose.
struct Extents<'a> {
    /// For a box: its centre and half-axis vectors, which give exact projections in a
    /// few flops where a support query costs a virtual call and two rotations.
    cuboid: Option<(Vector, [Vector; 3])>,
    /// A box holding the shape (the box itself for a cuboid): centre and half-axis
    /// vectors, for cheap first bounds along arbitrary axes.
    bbox: (Vector, [Vector; 3]),
    /// For a convex hull: its vertices in the object frame, so a projection is one pass
    /// over them instead of two support queries.
    vertices: &'a [Vector],
    axes: [Vector; 7],
    lo: [f64; 7],
    hi: [f64; 7],
    /// How many of the axes are used (6, or 7 with a hint).
    count: usize,
}

impl<'a> Extents<'a> {
    /// The extents along the world and shape axes, and along `hint` (a unit vector, e.g.
    /// the last separating direction of this pair, which makes the bound nearly exact
    /// for a convex neighbourhood of the object) if given.
    fn new(
        pose: &Pose,
        shape: &dyn SupportMap,
        cuboid: Option<&Cuboid>,
        vertices: &'a [Vector],
        local_box: (Vector, Vector),
        hint: Option<Vector>,
    ) -> Self {
        let r = pose.rotation;
        let (bc, bh) = local_box;
        let bbox = (
            *pose * bc,
            [
                r * Vector::X * bh.x,
                r * Vector::Y * bh.y,
                r * Vector::Z * bh.z,
            ],
        );
        let cuboid = cuboid.map(|c| {
            let h = c.half_extents;
            (
                pose.translation,
                [
                    r * Vector::X * h.x,
                    r * Vector::Y * h.y,
                    r * Vector::Z * h.z,
                ],
            )
        });
        let mut axes = [
            Vector::X,
            Vector::Y,
            Vector::Z,
            r * Vector::X,
            r * Vector::Y,
            r * Vector::Z,
            Vector::Z,
        ];
        let mut count = 6;
        if let Some(h) = hint.and_then(|h| h.try_normalize()) {
            axes[HINT] = h;
            count = HINT + 1;
        }
        let mut out = Self {
            cuboid,
            bbox,
            vertices,
            axes,
            lo: [0.0; 7],
            hi: [0.0; 7],
            count,
        };
        // Along the world axes a hull's extent is its vertices' box, in one pass.
        let hull_box = (out.cuboid.is_none() && !vertices.is_empty()).then(|| {
            let (mut lo, mut hi) = (Vector::INFINITY, Vector::NEG_INFINITY);
            for v in vertices {
                lo = Vector::new(
                    if v.x < lo.x { v.x } else { lo.x },
                    if v.y < lo.y { v.y } else { lo.y },
                    if v.z < lo.z { v.z } else { lo.z },
                );
                hi = Vector::new(
                    if v.x > hi.x { v.x } else { hi.x },
                    if v.y > hi.y { v.y } else { hi.y },
                    if v.z > hi.z { v.z } else { hi.z },
                );
            }
            (lo, hi)
        });
        for (k, &u) in axes.iter().enumerate().take(count) {
            let (lo, hi) = if out.cuboid.is_some() {
                out.project(shape, pose, u)
            } else if (3..6).contains(&k) {
                // A shape's local box is its exact extent along its own axes.
                out.project_box(u)
            } else if let (true, Some((lo, hi))) = (k < 3, hull_box) {
                (lo[k], hi[k])
            } else {
                out.project(shape, pose, u)
            };
            out.lo[k] = lo;
            out.hi[k] = hi;
        }
        out
    }

    /// Makes the unit `u` the hint axis (replacing any), with the shape's extent along it.
    fn set_hint(&mut self, shape: &dyn SupportMap, pose: &Pose, u: Vector) {
        let (lo, hi) = self.project(shape, pose, u);
        self.axes[HINT] = u;
        self.lo[HINT] = lo;
        self.hi[HINT] = hi;
        self.count = HINT + 1;
    }

    /// The interval `(min, max)` of `x . u` over the shape (`shape` at `pose`).
    fn project(&self, shape: &dyn SupportMap, pose: &Pose, u: Vector) -> (f64, f64) {
        match &self.cuboid {
            Some((c, [a, b, e])) => {
                let mid = c.dot(u);
                let reach = a.dot(u).abs() + b.dot(u).abs() + e.dot(u).abs();
                (mid - reach, mid + reach)
            }
            None if !self.vertices.is_empty() => {
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for v in self.vertices {
                    let h = v.x * u.x + v.y * u.y + v.z * u.z;
                    // Plain selects (not f64::min's NaN handling): no NaN reaches here.
                    lo = if h < lo { h } else { lo };
                    hi = if h > hi { h } else { hi };
                }
                (lo, hi)
            }
            None => (
                shape.support_point(pose, -u).dot(u),
                shape.support_point(pose, u).dot(u),
            ),
        }
    }

    /// The interval of `x . u` over the shape's bounding box (holds the shape's interval).
    fn project_box(&self, u: Vector) -> (f64, f64) {
        let (c, [a, b, e]) = &self.bbox;
        let mid = c.dot(u);
        let reach = a.dot(u).abs() + b.dot(u).abs() + e.dot(u).abs();
        (mid - reach, mid + reach)
    }

    /// A lower bound on the distance to the triangles of a tree node (0 if none found),
    /// stopping once the bound reaches `enough`: the world axes against the node's
    /// axis-aligned box, then the hint against the tighter of the node's oriented box and
    /// cap (where it keeps one), then the shape's own axes against the oriented box. The
    /// cap (a square root and a few branches per axis) pays along the hint, which is near
    /// the contact normal, but not along the shape's axes: without it there, wall time
    /// per Barrett grasp -2% on the sphere, -1.2% mug, -1.1% hammer, -2.6% wine bottle
    /// (without it along the hint, +16% on the sphere). Most nodes a search meets
    /// are not pruned and pay for every test, so a test stays only where it prunes more
    /// than it costs (measured on the grasp timing, instructions per grasp on the sphere,
    /// mug, hammer and wine bottle): the node's two in-plane box axes almost never
    /// prune; along the link's axes the axis-aligned box is rarely tighter than the
    /// oriented one; the hint prunes most near contact, so it comes first; and the
    /// node's slab normal pruned almost nothing, against the link's bounding box or
    /// exactly (the exact test alone cost 3-4.5%; the other three changes together
    /// 2.6-4.9%).
    fn gap_to_node(&self, node: &Node, enough: f64) -> f64 {
        let mut gap = 0.0f64;
        for k in 0..3 {
            gap = above(gap, self.lo[k] - node.maxs[k]);
            gap = above(gap, node.mins[k] - self.hi[k]);
        }
        if gap >= enough {
            return gap;
        }
        let (mid, half) = (&node.mid, &node.half);
        for k in (3..self.count.min(7)).rev() {
            let u = self.axes[k];
            let e = [
                node.axes[0].dot(u),
                node.axes[1].dot(u),
                node.axes[2].dot(u),
            ];
            let o_mid = e[0] * mid[0] + e[1] * mid[1] + e[2] * mid[2];
            let o_reach = e[0].abs() * half[0] + e[1].abs() * half[1] + e[2].abs() * half[2];
            let mut n_lo = o_mid - o_reach;
            let mut n_hi = o_mid + o_reach;
            if k == HINT
                && let Some((c_lo, c_hi)) = node.cap.map(|c| c.project(u, e[0]))
            {
                n_lo = above(n_lo, c_lo);
                n_hi = below(n_hi, c_hi);
            }
            gap = above(gap, self.lo[k] - n_hi);
            gap = above(gap, n_lo - self.hi[k]);
            if gap >= enough {
                return gap;
            }
        }
        gap
    }

    /// A lower bound on the distance from the shape to the triangle (0 if none found);
    /// for a box the triangle's normal is one more axis. It stops as soon as the bound
    /// reaches `enough` (the caller prunes from there on).
    fn gap_to_triangle(&self, t: &Triangle, plane: Option<(Vector, f64)>, enough: f64) -> f64 {
        let mut gap = 0.0f64;
        // The hint first, then the shape's own axes, then the world axes: near contact the
        // hint rules out most triangles, and stopping at the first axis that reaches
        // `enough` saved 3-10% of the instructions per grasp on the sphere, mug, hammer
        // and wine bottle over taking the largest gap of all seven.
        for k in (0..self.count).rev() {
            let u = self.axes[k];
            let (pa, pb, pc) = (t.a.dot(u), t.b.dot(u), t.c.dot(u));
            gap = above(gap, self.lo[k] - above(above(pa, pb), pc));
            gap = above(gap, below(below(pa, pb), pc) - self.hi[k]);
            if gap >= enough {
                return gap;
            }
        }
        // Only a box's extent along the normal is exact and cheap (its bounding box is
        // itself). A hull's takes a pass over its vertices and a round shape's two
        // support queries, and there the axis cost more than it pruned: without it, 5%
        // fewer instructions per grasp on the sphere and 1-2% on the mug, hammer and wine
        // bottle (a hull's face planes, which the distance search tries next, rule out
        // most of what it did, and no longer shorten the steps by ruling out below the
        // best).
        if let (Some((n, offset)), Some(_)) = (plane, &self.cuboid) {
            let (lo, hi) = self.project_box(n);
            gap = above(gap, above(lo - offset, offset - hi));
        }
        gap
    }
}

/// A linear cast's slab bounds, fixed for its whole search: per separating axis of the
/// shape's [`Extents`], the shape's interval grown by the target gap and its speed along
/// the axis with the reciprocal, so that each window costs two products, not two
/// divisions.
struct Sweep {
    axes: [Vector; 7],
    /// The axes' absolute components, for a box's reach along them.
    abs_axes: [Vector; 7],
    lo: [f64; 7],
    hi: [f64; 7],
    speed: [f64; 7],
    inverse: [f64; 7],
    count: usize,
    gap: f64,
}

impl Sweep {
    /// The sweep of the shape of `extents` at `vel` (object frame) with target `gap`.
    fn new(extents: &Extents<'_>, vel: Vector, gap: f64) -> Self {
        let count = extents.count.min(7);
        let speed: [f64; 7] = std::array::from_fn(|k| vel.dot(extents.axes[k]));
        Self {
            axes: extents.axes,
            abs_axes: extents.axes.map(Vector::abs),
            lo: std::array::from_fn(|k| extents.lo[k] - gap),
            hi: std::array::from_fn(|k| extents.hi[k] + gap),
            speed,
            inverse: speed.map(reciprocal),
            count,
            gap,
        }
    }

    /// The time window `(enter, leave)` in which the shape's interval along axis `k`
    /// overlaps the static `[b_lo, b_hi]`.
    fn window(&self, k: usize, b_lo: f64, b_hi: f64) -> (f64, f64) {
        let (lo, hi, v, inv) = (self.lo[k], self.hi[k], self.speed[k], self.inverse[k]);
        slab_window(lo, hi, v, inv, b_lo, b_hi)
    }

    /// A lower bound on when the shape comes within the gap of the box `[mins, maxs]`
    /// (`f64::MAX`: never), or any value of at least `best` once it is clear the box
    /// cannot beat it. The world axes, first, take the box's own bounds.
    fn entry_time_box(&self, mins: Vector, maxs: Vector, best: f64) -> f64 {
        let mut w = Windows::new();
        for k in 0..3.min(self.count) {
            w.meet(self.window(k, mins[k], maxs[k]));
        }
        if let Some(t) = w.settled(best) {
            return t;
        }
        let c = (mins + maxs) * 0.5;
        let h = (maxs - mins) * 0.5;
        // Each axis can only raise the entry or lower the exit, so the first that settles
        // the box (empty window, or entry past the best) ends it: a pruned box returns a
        // bound still at least the best, and a kept one the same value as taking all.
        for k in 3..self.count {
            let u = self.axes[k];
            let a = self.abs_axes[k];
            let reach = h.x * a.x + h.y * a.y + h.z * a.z;
            let mid = c.dot(u);
            w.meet(self.window(k, mid - reach, mid + reach));
            if let Some(t) = w.settled(best) {
                return t;
            }
        }
        w.enter
    }

    /// A lower bound on when the shape comes within the gap of the triangle; its normal
    /// (the shape's extent along it from `extents`) is one more axis, tried only where
    /// the others leave the bound under `best` (the projection is the costly part).
    #[allow(clippy::too_many_arguments)]
    fn entry_time_triangle(
        &self,
        extents: &Extents<'_>,
        t: &Triangle,
        plane: Option<(Vector, f64)>,
        support: &dyn SupportMap,
        pose: &Pose,
        vel: Vector,
        best: f64,
    ) -> f64 {
        let mut w = Windows::new();
        for k in 0..self.count {
            let u = self.axes[k];
            let (pa, pb, pc) = (t.a.dot(u), t.b.dot(u), t.c.dot(u));
            w.meet(self.window(k, below(below(pa, pb), pc), above(above(pa, pb), pc)));
        }
        if let Some(t) = w.settled(best) {
            return t;
        }
        if let Some((n, offset)) = plane {
            let gap = self.gap;
            let (lo, hi) = extents.project(support, pose, n);
            let v = vel.dot(n);
            w.meet(slab_window(
                lo - gap,
                hi + gap,
                v,
                reciprocal(v),
                offset,
                offset,
            ));
            if w.empty() {
                return f64::MAX;
            }
        }
        w.enter
    }
}

/// The intersection of slab windows met so far: the latest entry and earliest exit.
struct Windows {
    enter: f64,
    leave: f64,
}

impl Windows {
    fn new() -> Self {
        Self {
            enter: 0.0,
            leave: f64::INFINITY,
        }
    }

    /// Narrows to the window `(enter, leave)`.
    fn meet(&mut self, (a, b): (f64, f64)) {
        self.enter = above(self.enter, a);
        self.leave = below(self.leave, b);
    }

    /// Whether no time is left in every window (never meets).
    fn empty(&self) -> bool {
        self.enter > self.leave || self.enter.is_nan()
    }

    /// The bound once it is settled: `f64::MAX` when empty, the entry once it reaches
    /// `best`; `None` while more windows could still matter.
    fn settled(&self, best: f64) -> Option<f64> {
        if self.empty() {
            Some(f64::MAX)
        } else if self.enter >= best {
            Some(self.enter)
        } else {
            None
        }
    }
}

/// The larger of `a` and `b`, `a` where either is NaN: a plain select, cheaper than
/// `f64::max`, and a NaN never raises a lower bound.
#[inline(always)]
fn above(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// The smaller of `a` and `b`, `a` where either is NaN (see [`above`]).
#[inline(always)]
fn below(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// Above [`RELAXED_ABOVE`], [`distance_to_object`] is within this factor of the distance.
const RELAX: f64 = 2.0;

/// Above this distance (m) [`distance_to_object`] is only within a factor [`RELAX`].
const RELAXED_ABOVE: f64 = 2e-3;

/// Between [`Exactness::contact_below`] and [`RELAXED_ABOVE`], [`distance_to_object`]
/// returns at least this fraction of the distance's excess over [`Exactness::target`].
const NEAR_FRACTION: f64 = 0.8;

/// The closest points of a link shape and the object: (on the object, on the link).
pub(super) type Closest = (Point3<f64>, Point3<f64>);

/// A lower bound on the distance between a link shape and the object (0 when they touch
/// or overlap), capped at `cap` (`cap` itself when nothing is nearer), with the closest
/// points and the closest triangle when they were found. How close the bound is to the
/// distance is `exactness` (within the target gap near contact, relaxed away from it),
/// which is all conservative advancement needs and lets the search prune most of the mesh.
///
/// The object's surface tree is searched nearer child first; a subtree (or triangle) is
/// pruned when a separating-axis bound reaches the level [`Exactness::floor`] of the best
/// distance so far. The result is the smaller of the best distance and the smallest
/// bound anything was pruned at: every triangle is at least one of them, and it is at
/// least the final level (usually well above it). The search starts from the distance
/// to `warm` (the pair's last closest triangle, usually still the closest, with the vertex
/// GJK's last simplex on it, which usually holds the closest feature already), and `hint`
/// (object frame) is one more axis for the bounds: the pair's last separating direction
/// keeps the search to a few triangles when a face lies almost tangent.
pub(super) fn distance_to_object(
    link: &Isometry3<f64>,
    s: &LinkShape,
    object: &ObjectShape,
    cap: f64,
    hint: Option<&Vector3<f64>>,
    warm: Option<(u32, Option<gjk::Simplex>)>,
    exactness: Exactness,
) -> Result<Found, GraspError> {
    let pose = to_pose(&(link * s.local));
    let shape = s.dyn_shape();
    let Some(support) = shape.as_support_map() else {
        let d = query::distance(&pose, shape, &Pose::IDENTITY, &object.mesh)
            .map_err(|_| unsupported("distance"))?;
        return Ok(Found {
            d: d.distance.min(cap),
            ..Found::default()
        });
    };
    let posed = Posed::new(link, s);
    let extents =
        std::cell::RefCell::new(s.extents(&pose, support, hint.map(to_vec), posed.corners()));
    let mesh = &object.mesh;
    let n = mesh.num_triangles() as u32;
    let closest = std::cell::Cell::new(None);
    let simplex = std::cell::Cell::new(None);
    // GJK starts from the latest separating direction (object to link) when there is
    // one: the support point of the difference there is already the likely closest pair.
    let direction = std::cell::Cell::new(hint.map(to_vec));
    let vertices = posed.polytope();
    // A hull's face planes in the object frame, placed when a triangle first needs them;
    // the face that last ruled a triangle out moves to the front (it usually rules out
    // the next ones too).
    let faces = std::cell::RefCell::new(Vec::new());
    let found_at = |p_obj: Vector, p_link: Vector, best: f64| {
        let d = (p_link - p_obj).length();
        (d < best).then(|| {
            closest.set(Some((to_point(p_obj), to_point(p_link))));
            // The new best's direction becomes the search's extra axis: the
            // near-best neighbours of a smooth patch lie just beyond it along it.
            if let Some(u) = (p_link - p_obj).try_normalize() {
                direction.set(Some(u));
                extents.borrow_mut().set_hint(support, &pose, u);
            }
            d
        })
    };
    let gjk = |id: u32, best: f64, start: Option<gjk::Simplex>| {
        let t = mesh.triangle(id);
        if let Some(v) = vertices {
            let (found, last) = gjk::closest(v, &[t.a, t.b, t.c], direction.get(), start, best);
            return match found {
                gjk::Gjk::Closest(p_link, p_obj) => {
                    let d = found_at(p_obj, p_link, best);
                    if d.is_some() {
                        simplex.set(last);
                    }
                    d
                }
                gjk::Gjk::Beyond(_) => None,
                gjk::Gjk::Overlap => {
                    closest.set(None);
                    simplex.set(None);
                    Some(0.0)
                }
            };
        }
        match query::details::closest_points_support_map_support_map_with_params(
            &pose,
            &t,
            support,
            best,
            &mut VoronoiSimplex::new(),
            direction.get(),
        ) {
            GJKResult::ClosestPoints(p_obj, p_link, _) => found_at(p_obj, p_link, best),
            GJKResult::Intersection => {
                closest.set(None);
                Some(0.0)
            }
            _ => None,
        }
    };
    let warm_best = warm
        .filter(|&(id, _)| id < n)
        .and_then(|(id, start)| gjk(id, cap, start).map(|d| (id, d)));
    let warm = warm.map(|(id, _)| id);
    let start = warm_best.map_or(cap, |(_, d)| d);
    // Until a triangle is found the cap itself is the level: "at least the cap" is exact.
    let level = |best: f64| {
        if best >= cap {
            cap
        } else {
            exactness.floor(best)
        }
    };
    let found = object.tree.find_best(
        start,
        level,
        |node: &Node, cut| extents.borrow().gap_to_node(node, cut),
        |id, best| {
            if id >= n {
                return Visit::AtLeast(f64::INFINITY);
            }
            if Some(id) == warm {
                // Costed before the search: at least the best.
                return Visit::AtLeast(best);
            }
            let t = mesh.triangle(id);
            let cut = level(best);
            let gap = extents.borrow().gap_to_triangle(&t, object.plane(id), cut);
            if gap >= cut {
                return Visit::AtLeast(gap);
            }
            if !s.faces.is_empty() {
                let mut faces = faces.borrow_mut();
                if faces.is_empty() {
                    *faces = s.faces_at(link);
                }
                let (beyond, k) = face_gap(&faces, &t, best);
                // Only a face proving the triangle at least `best` away rules it out:
                // that is all GJK would prove, so the result is unchanged, where ruling
                // out at the pruning level would return bounds below `best` and shorten
                // the steps (1.5% more instructions per grasp on the built-in mug).
                if beyond >= best {
                    faces.swap(0, k);
                    return Visit::AtLeast(beyond);
                }
            }
            // GJK gives up on a triangle it proves at least `best` away.
            gjk(id, best, simplex.get()).map_or(Visit::AtLeast(best), Visit::Cost)
        },
    );
    let skipped = found.skipped;
    let best = found.best.or(warm_best);
    // Every pruned subtree had a bound at least the level of the final best (or the cap).
    let witness = best.and(closest.get());
    Ok(match best {
        // Every triangle is at least the best found or the bound it was skipped at, and
        // those bounds were at least the pruning level of the best.
        Some((id, d)) if d < cap => {
            debug_assert!(skipped >= exactness.floor(d), "{skipped} < level of {d}");
            Found {
                d: d.min(skipped),
                closest: witness,
                tri: Some(id),
                simplex: best.and(simplex.get()),
            }
        }
        _ => Found {
            d: cap,
            tri: best.map(|(id, _)| id),
            ..Found::default()
        },
    })
}

/// What [`distance_to_object`] found.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Found {
    /// The distance bound.
    pub d: f64,
    /// The closest points (object, link), when known.
    pub closest: Option<Closest>,
    /// The closest triangle (parry index), when known.
    pub tri: Option<u32>,
    /// The vertex GJK's final simplex on that triangle, to start the next query from.
    pub simplex: Option<gjk::Simplex>,
}

/// How exact [`distance_to_object`] must be: within `target` (the caller's
/// conservative-advancement target gap) up to `contact_below` (where the caller decides
/// contacts); above it, at least a fraction [`NEAR_FRACTION`] of the excess over `target`
/// (so each step keeps that fraction of its exact length) and at least `contact_below`;
/// above [`RELAXED_ABOVE`], half the distance.
#[derive(Debug, Clone, Copy)]
pub(super) struct Exactness {
    /// Up to this distance (m) the bound is within `target` of the distance.
    pub contact_below: f64,
    /// The caller's target gap (m), below `contact_below`.
    pub target: f64,
}

impl Exactness {
    /// The distance lower bound that a search finding `best` may return (non-decreasing
    /// and at most `best`); subtrees whose bound reaches it are pruned, so away from
    /// contact a search stops at the first near-best triangle.
    fn floor(&self, best: f64) -> f64 {
        let relaxed_above = RELAXED_ABOVE.max(self.contact_below);
        if best <= self.contact_below {
            (best - self.target).max(0.0)
        } else if best <= relaxed_above {
            (self.target + NEAR_FRACTION * (best - self.target)).max(self.contact_below)
        } else {
            (best / RELAX).max(relaxed_above)
        }
    }
}

/// A lower bound on the distance between two link shapes: the largest gap between their
/// bounding boxes along the boxes' six face normals (0 if none separates them). Costs
/// about a tenth of [`distance_between`] and is near the distance when the boxes are
/// far apart. The nine edge-pair axes of the full box test, over half its work, rarely
/// gave the larger gap for the pairs it is used on: without them, 1.5-1.7% fewer
/// instructions per grasp on the sphere and mug, though more pairs come close enough
/// to need GJK.
pub(super) fn box_gap(
    la: &Isometry3<f64>,
    a: &LinkShape,
    lb: &Isometry3<f64>,
    b: &LinkShape,
) -> f64 {
    // Each box as centre, unit axes (rotation matrix columns) and half extents.
    let frame = |l: &Isometry3<f64>, s: &LinkShape| {
        let iso = l * s.local;
        let (c, h) = s.local_box;
        let m = iso.rotation.to_rotation_matrix().into_inner();
        let axes: [Vector3<f64>; 3] = std::array::from_fn(|i| m.column(i).into_owned());
        (iso * Point3::new(c.x, c.y, c.z), axes, [h.x, h.y, h.z])
    };
    let (ca, ua, ha) = frame(la, a);
    let (cb, ub, hb) = frame(lb, b);
    let between = cb - ca;
    // The face axes of the classic box test, as gaps: r[i][j] = a_i . b_j, t in a's axes.
    let r: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| ua[i].dot(&ub[j])));
    let t: [f64; 3] = std::array::from_fn(|i| ua[i].dot(&between));
    let mut gap = 0.0f64;
    for i in 0..3 {
        let reach_b = hb[0] * r[i][0].abs() + hb[1] * r[i][1].abs() + hb[2] * r[i][2].abs();
        gap = above(gap, t[i].abs() - ha[i] - reach_b);
    }
    for j in 0..3 {
        let reach_a = ha[0] * r[0][j].abs() + ha[1] * r[1][j].abs() + ha[2] * r[2][j].abs();
        gap = above(gap, ub[j].dot(&between).abs() - reach_a - hb[j]);
    }
    gap
}

/// The distance between two link shapes (0 when they touch or overlap), by GJK.
pub(super) fn distance_between(
    la: &Isometry3<f64>,
    a: &LinkShape,
    lb: &Isometry3<f64>,
    b: &LinkShape,
) -> Result<f64, GraspError> {
    let (pa, pb) = (to_pose(&(la * a.local)), to_pose(&(lb * b.local)));
    match (
        a.dyn_shape().as_support_map(),
        b.dyn_shape().as_support_map(),
    ) {
        (Some(sa), Some(sb)) => Ok(query::details::distance_support_map_support_map(
            &pa.inv_mul(&pb),
            sa,
            sb,
        )),
        _ => query::distance(&pa, a.dyn_shape(), &pb, b.dyn_shape())
            .map(|d| d.distance)
            .map_err(|_| unsupported("distance")),
    }
}

/// Closest points of a near pair: (point on the first, point on the second, unit normal
/// from the first towards the second, signed distance), all in the object frame.
pub(super) type Witness = (Point3<f64>, Point3<f64>, Vector3<f64>, f64);

/// The witness of a link shape near the object, within `prediction`.
pub(super) fn witness_object(
    link: &Isometry3<f64>,
    s: &LinkShape,
    object: &ObjectShape,
    prediction: f64,
) -> Result<Option<Witness>, GraspError> {
    let pose = to_pose(&(link * s.local));
    let c = query::contact(
        &pose,
        s.dyn_shape(),
        &Pose::IDENTITY,
        &object.mesh,
        prediction,
    )
    .map_err(|_| unsupported("contact"))?;
    Ok(c.map(|c| {
        (
            to_point(c.point1),
            to_point(c.point2),
            to_vector(c.normal1),
            c.dist,
        )
    }))
}

/// The witness of two link shapes within `prediction`.
pub(super) fn witness_between(
    la: &Isometry3<f64>,
    a: &LinkShape,
    lb: &Isometry3<f64>,
    b: &LinkShape,
    prediction: f64,
) -> Result<Option<Witness>, GraspError> {
    let c = query::contact(
        &to_pose(&(la * a.local)),
        a.dyn_shape(),
        &to_pose(&(lb * b.local)),
        b.dyn_shape(),
        prediction,
    )
    .map_err(|_| unsupported("contact"))?;
    Ok(c.map(|c| {
        (
            to_point(c.point1),
            to_point(c.point2),
            to_vector(c.normal1),
            c.dist,
        )
    }))
}

/// One raw contact point of a link shape with the object, object frame.
#[derive(Debug, Clone, Copy)]
pub(super) struct RawContact {
    /// On the object's surface.
    pub object_point: Point3<f64>,
    /// On the link's surface.
    pub hand_point: Point3<f64>,
    /// Unit, from the link into the object.
    pub normal: Vector3<f64>,
    /// The caller's triangle index.
    pub triangle: usize,
    /// Signed separation (negative: penetration).
    pub separation: f64,
}

/// Every contact-manifold point of a link shape with the object closer than `prediction`:
/// a face lying on the object gives its clipped patch, not one point. `hint` (object
/// frame, e.g. the link's last separating direction) is one more separating axis for the
/// search: near a contact it is about the contact normal, which rules out most triangles
/// that a tilted face's own axes let through (a triangle it rules out is farther than
/// `prediction`, so it changes no contact).
pub(super) fn manifold_contacts(
    link: &Isometry3<f64>,
    s: &LinkShape,
    object: &ObjectShape,
    prediction: f64,
    hint: Option<&Vector3<f64>>,
    out: &mut Vec<RawContact>,
) -> Result<(), GraspError> {
    let shape_pose = link * s.local;
    let pose = to_pose(&shape_pose);
    let shape = s.dyn_shape();
    let Some(support) = shape.as_support_map() else {
        return Err(unsupported("contact manifolds of a non-convex link shape"));
    };
    let posed = Posed::new(link, s);
    let extents = s.extents(&pose, support, hint.map(to_vec), posed.corners());
    let mesh = &object.mesh;
    let pos12 = pose.inverse();
    // Hulls take parry's polygonal features along the vertex GJK's direction, boxes
    // parry's separating-axis normal and faces; both are clipped by `patch` (round
    // shapes go through parry's routines).
    let hull = s.shape.as_convex_polyhedron();
    let cuboid = s.shape.as_cuboid();
    let vertices = posed.polytope();
    let faces = s.faces_at(link);
    // The triangles the bounds cannot rule out (these tests depend on nothing else, so
    // they run as the tree yields them); room for a touching link's usual candidates.
    let n = mesh.num_triangles() as u32;
    let mut near: Vec<u32> = Vec::with_capacity(64);
    object.tree.for_each_near(
        |node| extents.gap_to_node(node, prediction) < prediction,
        |id| {
            if id < n {
                let t = mesh.triangle(id);
                if extents.gap_to_triangle(&t, object.plane(id), prediction) < prediction
                    && !beyond_a_face(&faces, &t, prediction)
                {
                    near.push(id);
                }
            }
        },
    );
    // In triangle order, so the caller's stable sort breaks ties the same whatever the tree.
    near.sort_unstable();
    // Each hull GJK starts from the last one's simplex: the link's closest feature to
    // neighbouring triangles of a patch is usually the same.
    let mut start = None;
    let mut reused: ContactManifold<(), ()> = ContactManifold::with_data(0, 0, ());
    for id in near {
        let t = mesh.triangle(id);
        if let Some(cuboid) = cuboid {
            cuboid_triangle_contacts(&pose, cuboid, &t, prediction, |normal, x, y, gap| {
                out.push(RawContact {
                    object_point: to_point(y),
                    hand_point: to_point(x),
                    normal,
                    triangle: object.triangle(id),
                    separation: gap,
                });
            });
            continue;
        }
        // Our hull routine fills a cleared manifold from scratch each time (its buffer kept:
        // one allocation per link, not per triangle); parry's routine gets a fresh one,
        // since it reads what a manifold holds and would make results history-dependent.
        let mut fresh: ContactManifold<(), ()>;
        let done = match (vertices, hull) {
            (Some(v), Some(h)) => {
                let seed = hint.map(to_vec);
                reused.points.clear();
                reused.local_n1 = Vector::ZERO;
                reused.local_n2 = Vector::ZERO;
                hull_triangle_manifold(&pose, h, v, &t, seed, &mut start, prediction, &mut reused)
            }
            _ => false,
        };
        let manifold = if done {
            &mut reused
        } else {
            fresh = ContactManifold::with_data(0, id, ());
            DefaultQueryDispatcher
                .contact_manifold_convex_convex(
                    &pos12, shape, &t, None, None, prediction, &mut fresh,
                )
                .map_err(|_| unsupported("contact manifolds"))?;
            &mut fresh
        };
        let normal = shape_pose.rotation * to_vector(manifold.local_n1);
        let Some(normal) = normal.try_normalize(1e-12) else {
            continue;
        };
        for p in &manifold.points {
            if p.dist.is_nan() || p.dist >= prediction {
                continue;
            }
            out.push(RawContact {
                object_point: to_point(p.local_p2),
                hand_point: shape_pose * to_point(p.local_p1),
                normal,
                triangle: object.triangle(id),
                separation: p.dist,
            });
        }
    }
    Ok(())
}

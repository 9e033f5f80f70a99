//! Use-location geometry U_g: how much the surface around a use point looks like an edge.
//!
//! Thesis 4.3.1 and 5.3.3.1 ("use local geometry"): take the vertices of every
//! triangle that shares at least one vertex with the triangle of the use point, fit a
//! quadratic surface to them in the frame of the surface normal, read the two
//! principal curvatures as the eigenvalues λ1 ≥ λ2 of the surface's Hessian, and
//! score the point with U_g = (λ1 − λ2)² (1/m²). A sphere or a plane scores 0, a
//! cylinder of radius R scores 1/R², a sharp edge scores far more.
//!
//! **The fit.** In a frame with origin at the use point, z along the given normal
//! and any orthonormal x, y in the tangent plane, the vertices are fitted in the
//! least-squares sense by
//! `z = (a x² + 2 b x y + c y²) / 2 + d x + e y + f`.
//! Its Hessian is `[[a, b], [b, c]]`; when the surface is tangent to the plane at
//! the origin (d = e = f = 0) the Hessian's eigenvalues are exactly the principal
//! curvatures there. The linear and constant terms are kept because the given
//! normal (typically the flat triangle's) is only approximately the normal of the
//! smooth surface through the vertices, and the use point lies on a chord, not on
//! that surface: without them a tilted patch would bias the quadratic terms (a
//! plane seen from a 10° tilted frame would get a spurious curvature). Where the
//! fitted gradient (d, e) is not zero the exact curvature of the graph differs from
//! the Hessian's eigenvalues by a factor 1 + O(d² + e²); we follow the thesis and
//! report the Hessian's eigenvalues. Only when the neighbourhood cannot determine
//! all six coefficients (fewer than six vertices, or vertices in a degenerate
//! position) does the fit drop d, e, f and fit a quadric tangent to the plane at
//! the use point ([`Fit::TangentQuadric`]).
//!
//! **Sign.** The curvatures are the Hessian's eigenvalues of the height measured
//! along the given normal: with an outward normal a convex surface bends away from
//! it and gets negative values (a sphere of radius R: k1 = k2 = −1/R; a cylinder:
//! k1 = 0, k2 = −1/R), a concave one positive values. U_g does not depend on the
//! sign (nor on which way the normal points).
//!
//! **Resolution.** The neighbourhood reaches about two mesh spacings h from the use
//! triangle, so a geometrically sharp edge reads like a cylinder of radius of a
//! few h (U_g of order 1/h²): U_g ranks edges by sharpness at the mesh's
//! resolution, it does not measure a true edge radius below it.
//!
//! **At a physical scale.** [`patch_geometry`] fits the same quadric to the surface
//! within a given radius of the use point (area-weighted, in the patch's mean-normal
//! frame) instead of the one-ring's vertices: it reads the shape, not the mesh, and a
//! wedge by its angle. The generator uses it by default (2 mm, see [`crate::task`] for
//! why the one-ring could not tell a knife's cutting edge from its spine or handle).

use nalgebra::{Matrix3, Matrix6, Point3, SMatrix, SVector, Vector3, Vector6};

use crate::TriMesh;

/// How many neighbourhood vertex slots a call keeps on the stack before it allocates.
const STACK_SLOTS: usize = 192;

/// The smallest accepted ratio of a Cholesky pivot to its diagonal entry.
///
/// The ratio is 1 − R² of one basis column regressed on the previous ones: it does
/// not change with the scale of a column, so one threshold tells "rank-deficient"
/// from "small" at any mesh size, far above the ~1e-15 of round-off.
const PIVOT_RATIO_MIN: f64 = 1e-9;

/// Why the local geometry at a use point could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CurvatureError {
    /// The triangle index is not a triangle of the mesh.
    #[error("triangle {triangle} is out of range (the mesh has {count} triangles)")]
    TriangleOutOfRange {
        /// The index given.
        triangle: usize,
        /// How many triangles the mesh has.
        count: usize,
    },
    /// The use point or the normal has a NaN or infinite coordinate.
    #[error("non-finite {what}: the use point and normal must be finite")]
    NonFiniteInput {
        /// Which input (`"point"` or `"normal"`).
        what: &'static str,
    },
    /// The normal has zero length, so it gives no direction.
    #[error("the normal has zero length")]
    ZeroNormal,
    /// The adjacency was built from a mesh of another size.
    #[error(
        "vertex-triangle adjacency was built for {adj_vertices} vertices and {adj_triangles} \
         triangles, but the mesh has {mesh_vertices} and {mesh_triangles}"
    )]
    AdjacencyMismatch {
        /// Vertices the adjacency was built for.
        adj_vertices: usize,
        /// Triangles the adjacency was built for.
        adj_triangles: usize,
        /// Vertices of the mesh given.
        mesh_vertices: usize,
        /// Triangles of the mesh given.
        mesh_triangles: usize,
    },
    /// A triangle of the neighbourhood names a missing vertex or a non-finite position.
    #[error("triangle {triangle} has an invalid vertex {vertex} (out of range or non-finite)")]
    InvalidVertex {
        /// The triangle holding the reference.
        triangle: usize,
        /// The vertex index.
        vertex: usize,
    },
    /// The neighbourhood's vertices cannot determine even a tangent quadric.
    #[error(
        "cannot fit a quadric: {neighbours} neighbourhood vertices in degenerate position \
         (at least 3 not collinear in the tangent plane are needed)"
    )]
    Degenerate {
        /// The distinct vertices found.
        neighbours: usize,
    },
    /// The patch radius is not a positive finite length.
    #[error("patch radius {0} m is not a positive finite length")]
    BadRadius(f64),
    /// The fit gave a non-finite value (coordinates too large to square).
    #[error("the quadric fit overflowed (coordinates too large)")]
    NonFiniteResult,
}

/// Which quadric the fit used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fit {
    /// The full quadric with linear and constant terms (six coefficients).
    Full,
    /// The fallback quadric through the use point, tangent to the plane of the normal.
    TangentQuadric,
}

/// The local shape of the surface around a use point (thesis 5.3.3.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalGeometry {
    /// The larger principal curvature (1/m): the larger Hessian eigenvalue of the height along the normal.
    pub k1: f64,
    /// The smaller principal curvature (1/m); convex surfaces are negative with an outward normal.
    pub k2: f64,
    /// U_g = (k1 − k2)² in 1/m² (thesis 5.3.3.1, (λ1 − λ2)²).
    pub u_g: f64,
    /// How many points the fit used (distinct vertices, or a patch's area samples).
    pub neighbours: usize,
    /// Root-mean-square distance along the normal of the vertices from the fitted quadric (m).
    pub residual_m: f64,
    /// Which quadric was fitted.
    pub fit: Fit,
}

/// For every vertex of a mesh, the triangles that use it (CSR layout).
///
/// Build it once per mesh with [`VertexTriangles::new`]; it is read-only afterwards.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct VertexTriangles {
    /// `triangles[offsets[v]..offsets[v + 1]]` are the triangles of vertex `v`.
    offsets: Vec<usize>,
    /// The triangle indices of all vertices, concatenated.
    triangles: Vec<u32>,
    /// The mesh's triangle count, to catch an adjacency used with another mesh.
    triangle_count: usize,
}

impl VertexTriangles {
    /// Builds the adjacency of `mesh` in O(vertices + triangles).
    ///
    /// References to vertices that do not exist are skipped (the fit reports them),
    /// as are triangles whose index does not fit in `u32` (beyond any real mesh).
    pub fn new(mesh: &TriMesh) -> Self {
        let n = mesh.vertices.len();
        let mut offsets = vec![0usize; n + 1];
        let indexed = || {
            mesh.triangles
                .iter()
                .enumerate()
                .filter_map(|(t, tri)| u32::try_from(t).ok().map(|t| (t, tri)))
        };
        for (_, tri) in indexed() {
            for &v in tri {
                // Counts go one slot up so the prefix sum below gives start offsets.
                if let Some(c) = offsets.get_mut(v as usize + 1) {
                    *c += 1;
                }
            }
        }
        for i in 1..offsets.len() {
            offsets[i] += offsets[i - 1];
        }
        let total = offsets.last().copied().unwrap_or(0);
        let mut triangles = vec![0u32; total];
        let mut cursor = offsets.clone();
        for (t, tri) in indexed() {
            for &v in tri {
                if let Some(slot) = cursor.get_mut(v as usize)
                    && let Some(dst) = triangles.get_mut(*slot)
                {
                    *dst = t;
                    *slot += 1;
                }
            }
        }
        Self {
            offsets,
            triangles,
            triangle_count: mesh.triangles.len(),
        }
    }

    /// The triangles that use vertex `v` (empty for a vertex that does not exist).
    pub fn triangles_of(&self, v: usize) -> &[u32] {
        match (self.offsets.get(v), self.offsets.get(v + 1)) {
            (Some(&start), Some(&end)) => self.triangles.get(start..end).unwrap_or(&[]),
            _ => &[],
        }
    }

    /// The number of vertices the adjacency covers.
    pub fn vertex_count(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// The number of triangles of the mesh it was built from.
    pub fn triangle_count(&self) -> usize {
        self.triangle_count
    }
}

/// The local geometry (principal curvatures and U_g) of `mesh` at a use point.
///
/// `triangle` is the triangle the use point `point` lies on (metres, object frame),
/// `normal` the outward surface normal there (any non-zero length; typically the
/// triangle's `area_normal`). `adj` must be built from this mesh. The neighbourhood
/// is every vertex of every triangle sharing a vertex with `triangle` (thesis
/// 5.3.3.1). No heap allocation unless the three corners together have more than
/// 64 incident triangles.
pub fn local_geometry(
    mesh: &TriMesh,
    adj: &VertexTriangles,
    triangle: usize,
    point: &Point3<f64>,
    normal: &Vector3<f64>,
) -> Result<LocalGeometry, CurvatureError> {
    if adj.vertex_count() != mesh.vertices.len() || adj.triangle_count() != mesh.triangles.len() {
        return Err(CurvatureError::AdjacencyMismatch {
            adj_vertices: adj.vertex_count(),
            adj_triangles: adj.triangle_count(),
            mesh_vertices: mesh.vertices.len(),
            mesh_triangles: mesh.triangles.len(),
        });
    }
    let corners = *mesh
        .triangles
        .get(triangle)
        .ok_or(CurvatureError::TriangleOutOfRange {
            triangle,
            count: mesh.triangles.len(),
        })?;
    if !point.coords.iter().all(|x| x.is_finite()) {
        return Err(CurvatureError::NonFiniteInput { what: "point" });
    }
    if !normal.iter().all(|x| x.is_finite()) {
        return Err(CurvatureError::NonFiniteInput { what: "normal" });
    }
    // Dividing by the largest component first keeps the norm from overflowing.
    let largest = normal.amax();
    if largest == 0.0 {
        return Err(CurvatureError::ZeroNormal);
    }
    let frame = Frame::new(point, &(normal / largest).normalize());

    for &v in &corners {
        if v as usize >= mesh.vertices.len() {
            return Err(CurvatureError::InvalidVertex {
                triangle,
                vertex: v as usize,
            });
        }
    }
    let slots: usize = 3 * corners
        .iter()
        .map(|&c| adj.triangles_of(c as usize).len())
        .sum::<usize>();
    let mut stack = [0u32; STACK_SLOTS];
    let mut heap = Vec::new();
    let buffer: &mut [u32] = if slots <= STACK_SLOTS {
        stack.get_mut(..slots).unwrap_or(&mut [])
    } else {
        heap.resize(slots, 0);
        &mut heap
    };
    let mut filled = 0;
    for &c in &corners {
        for &t in adj.triangles_of(c as usize) {
            let t = t as usize;
            let tri = mesh
                .triangles
                .get(t)
                .ok_or(CurvatureError::TriangleOutOfRange {
                    triangle: t,
                    count: mesh.triangles.len(),
                })?;
            for &v in tri {
                let valid = mesh
                    .vertices
                    .get(v as usize)
                    .is_some_and(|p| p.coords.iter().all(|x| x.is_finite()));
                if !valid {
                    return Err(CurvatureError::InvalidVertex {
                        triangle: t,
                        vertex: v as usize,
                    });
                }
                if let Some(slot) = buffer.get_mut(filled) {
                    *slot = v;
                    filled += 1;
                }
            }
        }
    }
    let candidates = buffer.get_mut(..filled).unwrap_or(&mut []);
    candidates.sort_unstable();
    let mut distinct = 0;
    for i in 0..candidates.len() {
        if distinct == 0 || candidates[i] != candidates[distinct - 1] {
            candidates[distinct] = candidates[i];
            distinct += 1;
        }
    }
    let vertices = candidates.get(..distinct).unwrap_or(&[]);

    // Local coordinates are divided by the neighbourhood's radius so that the normal
    // equations hold numbers of order one at any mesh scale.
    let radius = vertices
        .iter()
        .filter_map(|&v| mesh.vertices.get(v as usize))
        .fold(0.0f64, |r, p| r.max((p - point).amax()));
    if !radius.is_finite() {
        return Err(CurvatureError::NonFiniteResult);
    }
    if radius == 0.0 {
        return Err(CurvatureError::Degenerate {
            neighbours: vertices.len(),
        });
    }
    let scale = 1.0 / radius;

    let points = || {
        vertices.iter().map(|&v| {
            let (phi, w) = frame.basis(mesh, v, scale);
            (phi, w, 1.0)
        })
    };
    fit_quadric(points, radius, vertices.len())
}

/// The local geometry of `mesh` at a use point from the surface within `radius_m` of it.
///
/// The same quadric fit and U_g as [`local_geometry`] (thesis 5.3.3.1), with two
/// changes that make it measure the surface rather than its tessellation:
/// - **the neighbourhood is a ball**: the connected piece of surface within `radius_m`
///   of `point` that holds `triangle` (triangles reached through shared vertices while
///   they come within the radius), integrated by area, exactly for the fit: triangles
///   wholly in the ball by a degree-4 rule, triangles across its boundary as signed
///   fan triangles and disc sectors about the ball's foot in their plane;
/// - **the frame is the patch's mean normal** (the area-weighted sum of its triangle
///   normals, turned to agree with `normal`), so that at a wedge the height is measured
///   along the bisector and the two faces read as the sharp ridge they are (in one
///   face's own frame the other face folds back under it and a wedge reads blunt).
///
/// So U_g does not depend on the mesh's resolution: a cylinder of radius R > `radius_m`
/// scores about 1/R², a plane and a sphere 0, and a wedge edge of opening angle θ
/// about (c(θ) / `radius_m`)² with c growing as the wedge sharpens; a piece of surface
/// that is flat within the ball scores 0 however finely it is meshed. Cost: 6 weighted
/// points per triangle inside, up to about 200 per triangle across the boundary
/// (25 to 90 us on the built-in objects at 2 mm); allocates.
pub fn patch_geometry(
    mesh: &TriMesh,
    adj: &VertexTriangles,
    triangle: usize,
    point: &Point3<f64>,
    normal: &Vector3<f64>,
    radius_m: f64,
) -> Result<LocalGeometry, CurvatureError> {
    if adj.vertex_count() != mesh.vertices.len() || adj.triangle_count() != mesh.triangles.len() {
        return Err(CurvatureError::AdjacencyMismatch {
            adj_vertices: adj.vertex_count(),
            adj_triangles: adj.triangle_count(),
            mesh_vertices: mesh.vertices.len(),
            mesh_triangles: mesh.triangles.len(),
        });
    }
    if triangle >= mesh.triangles.len() {
        return Err(CurvatureError::TriangleOutOfRange {
            triangle,
            count: mesh.triangles.len(),
        });
    }
    if !point.coords.iter().all(|x| x.is_finite()) {
        return Err(CurvatureError::NonFiniteInput { what: "point" });
    }
    if !normal.iter().all(|x| x.is_finite()) {
        return Err(CurvatureError::NonFiniteInput { what: "normal" });
    }
    if !(radius_m.is_finite() && radius_m > 0.0) {
        return Err(CurvatureError::BadRadius(radius_m));
    }
    let largest = normal.amax();
    if largest == 0.0 {
        return Err(CurvatureError::ZeroNormal);
    }
    let given = (normal / largest).normalize();

    // The patch: breadth first through shared vertices, in a fixed order.
    let corners_of = |t: usize| -> Result<[Point3<f64>; 3], CurvatureError> {
        let tri = mesh
            .triangles
            .get(t)
            .ok_or(CurvatureError::TriangleOutOfRange {
                triangle: t,
                count: mesh.triangles.len(),
            })?;
        let mut out = [Point3::origin(); 3];
        for (slot, &v) in out.iter_mut().zip(tri) {
            *slot = *mesh
                .vertices
                .get(v as usize)
                .filter(|p| p.coords.iter().all(|x| x.is_finite()))
                .ok_or(CurvatureError::InvalidVertex {
                    triangle: t,
                    vertex: v as usize,
                })?;
        }
        Ok(out)
    };
    let mut seen: std::collections::HashSet<usize> = std::collections::HashSet::new();
    let mut queue = std::collections::VecDeque::from([triangle]);
    seen.insert(triangle);
    let mut samples: Vec<(Point3<f64>, f64)> = Vec::new();
    let mut normal_sum = Vector3::zeros();
    while let Some(t) = queue.pop_front() {
        let [a, b, c] = corners_of(t)?;
        if t != triangle && distance_to_triangle(point, &a, &b, &c) > radius_m {
            continue;
        }
        let area_normal = (b - a).cross(&(c - a)) * 0.5;
        let area = area_normal.norm();
        if area > 0.0 {
            let before = samples.len();
            sample_in_ball(point, radius_m, [a, b, c], &mut samples);
            let inside: f64 = samples
                .get(before..)
                .map_or(0.0, |s| s.iter().map(|x| x.1).sum());
            normal_sum += area_normal * (inside / area);
        }
        if let Some(tri) = mesh.triangles.get(t) {
            for &v in tri {
                for &u in adj.triangles_of(v as usize) {
                    let u = u as usize;
                    if seen.len() < PATCH_MAX_TRIANGLES && seen.insert(u) {
                        queue.push_back(u);
                    }
                }
            }
        }
    }
    let ez = match normal_sum.try_normalize(1e-300) {
        Some(n) if n.dot(&given) >= 0.0 => n,
        Some(n) => -n,
        None => given,
    };
    let frame = Frame::new(point, &ez);
    let scale = 1.0 / radius_m;
    let points = || {
        samples.iter().map(|(q, weight)| {
            let d = (q - frame.origin) * scale;
            let (u, v, w) = (d.dot(&frame.ex), d.dot(&frame.ey), d.dot(&frame.ez));
            (
                Vector6::new(0.5 * u * u, u * v, 0.5 * v * v, u, v, 1.0),
                w,
                *weight * scale * scale,
            )
        })
    };
    fit_quadric(points, radius_m, samples.len())
}

/// At most this many triangles are visited for one patch, so no mesh can make it slow.
const PATCH_MAX_TRIANGLES: usize = 50_000;

/// The 6-point triangle rule exact for polynomials of degree 4 (Dunavant 1985): weights
/// (summing to 1) and barycentric points.
const DEGREE_4_RULE: [(f64, [f64; 3]); 6] = [
    (
        0.223_381_589_678_011,
        [
            0.108_103_018_168_070,
            0.445_948_490_915_965,
            0.445_948_490_915_965,
        ],
    ),
    (
        0.223_381_589_678_011,
        [
            0.445_948_490_915_965,
            0.108_103_018_168_070,
            0.445_948_490_915_965,
        ],
    ),
    (
        0.223_381_589_678_011,
        [
            0.445_948_490_915_965,
            0.445_948_490_915_965,
            0.108_103_018_168_070,
        ],
    ),
    (
        0.109_951_743_655_322,
        [
            0.816_847_572_980_459,
            0.091_576_213_509_771,
            0.091_576_213_509_771,
        ],
    ),
    (
        0.109_951_743_655_322,
        [
            0.091_576_213_509_771,
            0.816_847_572_980_459,
            0.091_576_213_509_771,
        ],
    ),
    (
        0.109_951_743_655_322,
        [
            0.091_576_213_509_771,
            0.091_576_213_509_771,
            0.816_847_572_980_459,
        ],
    ),
];

/// Adds to `out` weighted points that integrate the part of `tri` within `r` of `p`
/// exactly for polynomials of degree 4 (the fit's normal equations on a flat piece;
/// the angular rule of a boundary arc to about 1e-10).
///
/// The ball meets the triangle's plane in a disc about `c`, the foot of `p`. A triangle
/// wholly inside takes the degree-4 rule. Otherwise the integral over triangle and disc
/// is the signed sum, over the three edges, of the integral over the fan triangle
/// (c, edge) and the disc (valid because the disc is star-shaped about c): a piece of the
/// edge inside the disc gives the whole fan triangle (the degree-4 rule, signed area), a
/// piece outside gives the disc's sector between its end rays (a polar product rule).
/// Weights can be negative; they sum to the area inside the ball.
fn sample_in_ball(
    p: &Point3<f64>,
    r: f64,
    tri: [Point3<f64>; 3],
    out: &mut Vec<(Point3<f64>, f64)>,
) {
    let [a, b, c] = tri;
    let area_normal = (b - a).cross(&(c - a)) * 0.5;
    let area = area_normal.norm();
    if area.is_nan() || area <= 0.0 {
        return;
    }
    let n = area_normal / area;
    let r2 = r * r;
    if [a, b, c].iter().all(|v| (v - p).norm_squared() <= r2) {
        push_rule(&tri, area, out);
        return;
    }
    let height = (p - a).dot(&n);
    if height.abs() >= r {
        return;
    }
    let rho = (r2 - height * height).sqrt();
    let centre = p - n * height;
    for (u, v) in [(a, b), (b, c), (c, a)] {
        // |u + t (v - u) - centre|^2 = rho^2: the piece t in [t_in, t_out] is inside.
        let d = v - u;
        let f = u - centre;
        let (qa, qb, qc) = (
            d.norm_squared(),
            2.0 * f.dot(&d),
            f.norm_squared() - rho * rho,
        );
        let disc = qb * qb - 4.0 * qa * qc;
        let (t_in, t_out) = if qa > 0.0 && disc > 0.0 {
            let root = disc.sqrt();
            (
                ((-qb - root) / (2.0 * qa)).clamp(0.0, 1.0),
                ((-qb + root) / (2.0 * qa)).clamp(0.0, 1.0),
            )
        } else {
            (1.0, 1.0)
        };
        let at = |t: f64| u + d * t;
        if t_in >= t_out {
            push_sector(&centre, &n, rho, &u, &v, out);
            continue;
        }
        if t_in > 0.0 {
            push_sector(&centre, &n, rho, &u, &at(t_in), out);
        }
        let (qi, qo) = (at(t_in), at(t_out));
        let signed = (qi - centre).cross(&(qo - centre)).dot(&n) * 0.5;
        if signed != 0.0 {
            push_rule(&[centre, qi, qo], signed, out);
        }
        if t_out < 1.0 {
            push_sector(&centre, &n, rho, &qo, &v, out);
        }
    }
}

/// The degree-4 rule on `tri`, weighted by `area` (signed where the caller needs it).
fn push_rule(tri: &[Point3<f64>; 3], area: f64, out: &mut Vec<(Point3<f64>, f64)>) {
    let [a, b, c] = tri;
    for (w, [wa, wb, wc]) in DEGREE_4_RULE {
        out.push((
            Point3::from(a.coords * wa + b.coords * wb + c.coords * wc),
            area * w,
        ));
    }
}

/// The sector of the disc (centre, unit normal `n`, radius `rho`) between the rays to
/// `from` and `to` (signed by the turn about `n`, under half a turn): Gauss-Legendre in
/// the radius (3 points, exact for the degree-5 integrand) and in the angle.
fn push_sector(
    centre: &Point3<f64>,
    n: &Vector3<f64>,
    rho: f64,
    from: &Point3<f64>,
    to: &Point3<f64>,
    out: &mut Vec<(Point3<f64>, f64)>,
) {
    let (f, t) = (from - centre, to - centre);
    let Some(e1) = f.try_normalize(0.0) else {
        return;
    };
    let e2 = n.cross(&e1);
    let sweep = t.dot(&e2).atan2(t.dot(&e1));
    if sweep == 0.0 || !sweep.is_finite() {
        return;
    }
    for (xa, wa) in GAUSS_8 {
        let angle = 0.5 * sweep * (1.0 + xa);
        let dir = e1 * angle.cos() + e2 * angle.sin();
        for (xr, wr) in GAUSS_3 {
            let radius = 0.5 * rho * (1.0 + xr);
            out.push((centre + dir * radius, 0.25 * sweep * wa * rho * wr * radius));
        }
    }
}

/// Gauss-Legendre nodes and weights on [-1, 1], 3 points (exact to degree 5).
const GAUSS_3: [(f64, f64); 3] = [
    (-0.774_596_669_241_483_4, 0.555_555_555_555_555_6),
    (0.0, 0.888_888_888_888_889),
    (0.774_596_669_241_483_4, 0.555_555_555_555_555_6),
];

/// Gauss-Legendre nodes and weights on [-1, 1], 8 points (exact to degree 15; an arc's
/// trigonometric integrand of degree 4 over a third of a turn to about 2e-11).
const GAUSS_8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

/// Distance from `p` to the triangle `abc` (its closest point by Voronoi regions).
fn distance_to_triangle(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> f64 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.norm();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return bp.norm();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let t = d1 / (d1 - d3);
        return (p - (a + ab * t)).norm();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return cp.norm();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let t = d2 / (d2 - d6);
        return (p - (a + ac * t)).norm();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * t)).norm();
    }
    let denom = va + vb + vc;
    if denom.abs() < f64::MIN_POSITIVE {
        // A degenerate triangle: the nearest of its corners bounds nothing better.
        return ap.norm().min(bp.norm()).min(cp.norm());
    }
    let (v, w) = (vb / denom, vc / denom);
    (p - (a + ab * v + ac * w)).norm()
}

/// Fits the quadric to weighted points `(basis, height, weight)` in units of `radius`
/// and reads the principal curvatures off its Hessian (thesis 5.3.3.1).
fn fit_quadric<I: Iterator<Item = (Vector6<f64>, f64, f64)>>(
    points: impl Fn() -> I,
    radius: f64,
    count: usize,
) -> Result<LocalGeometry, CurvatureError> {
    let scale = 1.0 / radius;
    let mut normal_matrix = Matrix6::<f64>::zeros();
    let mut rhs = Vector6::<f64>::zeros();
    let mut total_weight = 0.0;
    for (phi, w, weight) in points() {
        normal_matrix += phi * phi.transpose() * weight;
        rhs += phi * (w * weight);
        total_weight += weight;
    }

    let (fit, coefficients) = match solve_spd(&normal_matrix, &rhs).filter(|_| count >= 6) {
        Some(beta) => (Fit::Full, beta),
        None => {
            let block: Matrix3<f64> = normal_matrix.fixed_view::<3, 3>(0, 0).into_owned();
            let top: Vector3<f64> = rhs.fixed_rows::<3>(0).into_owned();
            let beta = solve_spd(&block, &top)
                .filter(|_| count >= 3)
                .ok_or(CurvatureError::Degenerate { neighbours: count })?;
            let mut full = Vector6::zeros();
            full.fixed_rows_mut::<3>(0).copy_from(&beta);
            (Fit::TangentQuadric, full)
        }
    };

    let squared: f64 = points()
        .map(|(phi, w, weight)| weight * (w - phi.dot(&coefficients)).powi(2))
        .sum();
    let residual_m = if total_weight > 0.0 {
        // max: a patch's weights can be negative (signed sectors), so round-off can
        // take an exact zero residual just below it.
        (squared / total_weight).max(0.0).sqrt() * radius
    } else {
        f64::NAN
    };

    // Back to metres: w = z/r, u = x/r, so z = (A/r) x²/2 + ...; the Hessian is [[a, b], [b, c]].
    let a = coefficients[0] * scale;
    let b = coefficients[1] * scale;
    let c = coefficients[2] * scale;
    let mean = 0.5 * (a + c);
    let half_gap = (0.5 * (a - c)).hypot(b);
    let geometry = LocalGeometry {
        k1: mean + half_gap,
        k2: mean - half_gap,
        // thesis 5.3.3.1: U_g = (λ1 − λ2)², with λ1 − λ2 = 2·half_gap.
        u_g: 4.0 * half_gap * half_gap,
        neighbours: count,
        residual_m,
        fit,
    };
    if [geometry.k1, geometry.k2, geometry.u_g, geometry.residual_m]
        .iter()
        .all(|x| x.is_finite())
    {
        Ok(geometry)
    } else {
        Err(CurvatureError::NonFiniteResult)
    }
}

/// A right-handed orthonormal frame at the use point with z along the normal.
struct Frame {
    origin: Point3<f64>,
    ex: Vector3<f64>,
    ey: Vector3<f64>,
    ez: Vector3<f64>,
}

impl Frame {
    /// The frame at `origin` with z along the unit vector `ez` and an arbitrary tangent x.
    fn new(origin: &Point3<f64>, ez: &Vector3<f64>) -> Self {
        // The world axis least aligned with the normal keeps the cross product well conditioned.
        let helper = if ez.x.abs() < 0.6 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let ex = helper.cross(ez).normalize();
        let ey = ez.cross(&ex);
        Self {
            origin: *origin,
            ex,
            ey,
            ez: *ez,
        }
    }

    /// The fit's basis `[u²/2, u v, v²/2, u, v, 1]` and height `w` of vertex `v`, in units of `1/scale`.
    ///
    /// The vertex was checked to exist and be finite before.
    fn basis(&self, mesh: &TriMesh, v: u32, scale: f64) -> (Vector6<f64>, f64) {
        let p = mesh
            .vertices
            .get(v as usize)
            .map_or(Vector3::zeros(), |p| (p - self.origin) * scale);
        let (u, w_v, w) = (p.dot(&self.ex), p.dot(&self.ey), p.dot(&self.ez));
        (
            Vector6::new(0.5 * u * u, u * w_v, 0.5 * w_v * w_v, u, w_v, 1.0),
            w,
        )
    }
}

/// Solves the symmetric positive-definite system `a x = b`, or `None` when `a` is (nearly) singular.
fn solve_spd<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
) -> Option<SVector<f64, N>> {
    let cholesky = a.cholesky()?;
    let l = cholesky.l_dirty();
    let well_posed = (0..N).all(|j| {
        let pivot = l[(j, j)] * l[(j, j)];
        a[(j, j)] > 0.0 && pivot > PIVOT_RATIO_MIN * a[(j, j)]
    });
    well_posed.then(|| cholesky.solve(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::HashMap;

    /// A small deterministic generator, so "random" test points are reproducible.
    struct SplitMix(u64);

    impl SplitMix {
        fn next_f64(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64
        }

        fn below(&mut self, n: usize) -> usize {
            ((self.next_f64() * n as f64) as usize).min(n - 1)
        }
    }

    /// A uniformly random point of triangle `t` (square-root barycentric map).
    fn point_on(mesh: &TriMesh, t: usize, rng: &mut SplitMix) -> Point3<f64> {
        let [a, b, c] = mesh.corners(t);
        let s = rng.next_f64().sqrt();
        let r = rng.next_f64();
        Point3::from(a.coords * (1.0 - s) + b.coords * (s * (1.0 - r)) + c.coords * (s * r))
    }

    /// Flips every triangle whose normal points towards `centre` (right for convex solids).
    fn orient_outward(mut mesh: TriMesh, centre: impl Fn(&Point3<f64>) -> Point3<f64>) -> TriMesh {
        for t in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(t);
            let centroid = Point3::from((a.coords + b.coords + c.coords) / 3.0);
            if mesh.area_normal(t).dot(&(centroid - centre(&centroid))) < 0.0 {
                mesh.triangles[t].swap(1, 2);
            }
        }
        mesh
    }

    /// An icosphere of radius `r`: an icosahedron subdivided `levels` times, vertices on the sphere.
    fn icosphere(r: f64, levels: usize) -> TriMesh {
        let phi = 0.5 * (1.0 + 5f64.sqrt());
        let mut vertices = Vec::new();
        for &s1 in &[-1.0, 1.0] {
            for &s2 in &[-1.0, 1.0] {
                vertices.push(Point3::new(s1, s2 * phi, 0.0));
                vertices.push(Point3::new(0.0, s1, s2 * phi));
                vertices.push(Point3::new(s2 * phi, 0.0, s1));
            }
        }
        // The faces are the triples of mutually adjacent vertices (edge length 2).
        let adjacent = |i: usize, j: usize| ((vertices[i] - vertices[j]).norm() - 2.0).abs() < 1e-9;
        let mut triangles = Vec::new();
        for i in 0..12 {
            for j in i + 1..12 {
                for k in j + 1..12 {
                    if adjacent(i, j) && adjacent(j, k) && adjacent(i, k) {
                        triangles.push([i as u32, j as u32, k as u32]);
                    }
                }
            }
        }
        assert_eq!(triangles.len(), 20);
        for _ in 0..levels {
            let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
            let mut midpoint = |a: u32, b: u32, vertices: &mut Vec<Point3<f64>>| {
                *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let m = nalgebra::center(&vertices[a as usize], &vertices[b as usize]);
                    vertices.push(m);
                    (vertices.len() - 1) as u32
                })
            };
            let mut next = Vec::with_capacity(triangles.len() * 4);
            for &[a, b, c] in &triangles {
                let ab = midpoint(a, b, &mut vertices);
                let bc = midpoint(b, c, &mut vertices);
                let ca = midpoint(c, a, &mut vertices);
                next.extend_from_slice(&[[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            }
            triangles = next;
        }
        let vertices = vertices
            .iter()
            .map(|p| Point3::from(p.coords.normalize() * r))
            .collect();
        orient_outward(
            TriMesh {
                vertices,
                triangles,
            },
            |_| Point3::origin(),
        )
    }

    /// A latitude-longitude sphere of radius `r` with `rings` latitude bands and `sectors` meridians.
    fn uv_sphere(r: f64, rings: usize, sectors: usize) -> TriMesh {
        let mut vertices = vec![Point3::new(0.0, 0.0, r), Point3::new(0.0, 0.0, -r)];
        for i in 1..rings {
            let theta = std::f64::consts::PI * i as f64 / rings as f64;
            for j in 0..sectors {
                let phi = std::f64::consts::TAU * j as f64 / sectors as f64;
                vertices.push(Point3::new(
                    r * theta.sin() * phi.cos(),
                    r * theta.sin() * phi.sin(),
                    r * theta.cos(),
                ));
            }
        }
        let ring = |i: usize, j: usize| (2 + (i - 1) * sectors + j % sectors) as u32;
        let mut triangles = Vec::new();
        for j in 0..sectors {
            triangles.push([0, ring(1, j), ring(1, j + 1)]);
            triangles.push([1, ring(rings - 1, j + 1), ring(rings - 1, j)]);
            for i in 1..rings - 1 {
                triangles.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
                triangles.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
            }
        }
        orient_outward(
            TriMesh {
                vertices,
                triangles,
            },
            |_| Point3::origin(),
        )
    }

    /// A closed prism along x over the convex cross-section `outline` (y, z), with fan caps.
    fn prism(outline: &[(f64, f64)], length: f64, segments: usize) -> TriMesh {
        let m = outline.len();
        let mut vertices = Vec::new();
        for i in 0..=segments {
            let x = length * i as f64 / segments as f64;
            vertices.extend(outline.iter().map(|&(y, z)| Point3::new(x, y, z)));
        }
        let at = |i: usize, j: usize| (i * m + j % m) as u32;
        let mut triangles = Vec::new();
        for i in 0..segments {
            for j in 0..m {
                triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        let (cy, cz) = outline
            .iter()
            .fold((0.0, 0.0), |(y, z), &(a, b)| (y + a, z + b));
        let (cy, cz) = (cy / m as f64, cz / m as f64);
        for (i, x) in [(0, 0.0), (segments, length)] {
            vertices.push(Point3::new(x, cy, cz));
            let centre = (vertices.len() - 1) as u32;
            for j in 0..m {
                triangles.push([centre, at(i, j), at(i, j + 1)]);
            }
        }
        orient_outward(
            TriMesh {
                vertices,
                triangles,
            },
            move |p| {
                if p.x <= 1e-12 * length || p.x >= length * (1.0 - 1e-12) {
                    // Cap triangles: push their normals out along the axis.
                    Point3::new(length / 2.0, p.y, p.z)
                } else {
                    Point3::new(p.x, cy, cz)
                }
            },
        )
    }

    /// A closed cylinder of radius `r` along x, `sectors` around and `segments` along.
    fn cylinder(r: f64, length: f64, sectors: usize, segments: usize) -> TriMesh {
        let outline: Vec<_> = (0..sectors)
            .map(|j| {
                let a = std::f64::consts::TAU * j as f64 / sectors as f64;
                (r * a.cos(), r * a.sin())
            })
            .collect();
        prism(&outline, length, segments)
    }

    /// A triangle outline (y, z) with every side cut into `pieces`.
    fn subdivided_triangle(corners: [(f64, f64); 3], pieces: usize) -> Vec<(f64, f64)> {
        let mut outline = Vec::new();
        for k in 0..3 {
            let (a, b) = (corners[k], corners[(k + 1) % 3]);
            for s in 0..pieces {
                let t = s as f64 / pieces as f64;
                outline.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
            }
        }
        outline
    }

    /// An `n` x `n` grid of squares of side `h` in the plane z = 0, in-plane jittered by `jitter * h`.
    fn plane(n: usize, h: f64, jitter: f64, rng: &mut SplitMix) -> TriMesh {
        let mut vertices = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                let dx = (rng.next_f64() - 0.5) * jitter * h;
                let dy = (rng.next_f64() - 0.5) * jitter * h;
                vertices.push(Point3::new(i as f64 * h + dx, j as f64 * h + dy, 0.0));
            }
        }
        let at = |i: usize, j: usize| (i * (n + 1) + j) as u32;
        let mut triangles = Vec::new();
        for i in 0..n {
            for j in 0..n {
                triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        TriMesh {
            vertices,
            triangles,
        }
    }

    /// The geometry at a random point of triangle `t`, with the triangle's own normal.
    fn at_random_point(
        mesh: &TriMesh,
        adj: &VertexTriangles,
        t: usize,
        rng: &mut SplitMix,
    ) -> LocalGeometry {
        let p = point_on(mesh, t, rng);
        local_geometry(mesh, adj, t, &p, &mesh.area_normal(t)).unwrap()
    }

    #[test]
    fn adjacency_lists_every_incident_triangle_once() {
        let mesh = icosphere(1.0, 2);
        let adj = VertexTriangles::new(&mesh);
        assert_eq!(adj.vertex_count(), mesh.vertices.len());
        assert_eq!(adj.triangle_count(), mesh.triangles.len());
        let mut total = 0;
        for v in 0..mesh.vertices.len() {
            let list = adj.triangles_of(v);
            total += list.len();
            // Icosphere valences are 5 (original vertices) or 6.
            assert!(list.len() == 5 || list.len() == 6, "valence {}", list.len());
            for &t in list {
                assert!(mesh.triangles[t as usize].contains(&(v as u32)));
            }
        }
        assert_eq!(total, 3 * mesh.triangles.len());
        assert!(adj.triangles_of(mesh.vertices.len()).is_empty());
    }

    #[test]
    fn sphere_is_umbilic_everywhere() {
        for (r, mesh) in [(0.05, icosphere(0.05, 4)), (2.0, uv_sphere(2.0, 40, 80))] {
            let adj = VertexTriangles::new(&mesh);
            let mut rng = SplitMix(7);
            for _ in 0..400 {
                let t = rng.below(mesh.triangles.len());
                let g = at_random_point(&mesh, &adj, t, &mut rng);
                assert_eq!(g.fit, Fit::Full);
                // Outward normal: the sphere bends away from it, so both are −1/R.
                assert!((g.k1 * r + 1.0).abs() < 0.05, "k1 = {} at R = {r}", g.k1);
                assert!((g.k2 * r + 1.0).abs() < 0.05, "k2 = {} at R = {r}", g.k2);
                assert!(g.u_g < 0.05 / (r * r), "U_g = {} at R = {r}", g.u_g);
            }
        }
    }

    #[test]
    fn pole_fans_beyond_the_stack_buffer_still_fit() {
        // 120 triangles meet at each pole: more candidate slots than the stack holds.
        let r = 1.0;
        let mesh = uv_sphere(r, 60, 120);
        let adj = VertexTriangles::new(&mesh);
        let t = (0..mesh.triangles.len())
            .find(|&t| mesh.triangles[t].contains(&0))
            .unwrap();
        assert!(3 * adj.triangles_of(0).len() > STACK_SLOTS);
        let p = point_on(&mesh, t, &mut SplitMix(3));
        let g = local_geometry(&mesh, &adj, t, &p, &mesh.area_normal(t)).unwrap();
        assert!(g.neighbours > 120);
        assert!((g.k1 * r + 1.0).abs() < 0.05 && (g.k2 * r + 1.0).abs() < 0.05);
        assert!(g.u_g < 0.05 / (r * r), "U_g = {}", g.u_g);
    }

    #[test]
    fn cylinder_side_scores_inverse_radius_squared() {
        let (r, length) = (0.04, 0.3);
        let mesh = cylinder(r, length, 64, 76);
        let adj = VertexTriangles::new(&mesh);
        let mut rng = SplitMix(11);
        let mut tested = 0;
        while tested < 300 {
            let t = rng.below(mesh.triangles.len());
            let [a, b, c] = mesh.corners(t);
            let x = (a.x + b.x + c.x) / 3.0;
            if x < 0.25 * length || x > 0.75 * length {
                continue;
            }
            tested += 1;
            let g = at_random_point(&mesh, &adj, t, &mut rng);
            let expected = 1.0 / (r * r);
            assert!(
                (g.u_g - expected).abs() < 0.1 * expected,
                "U_g = {} vs {expected}",
                g.u_g
            );
            // Convex with an outward normal: flat along the axis, −1/R around it.
            assert!(g.k1.abs() < 0.05 / r, "k1 = {}", g.k1);
            assert!((g.k2 * r + 1.0).abs() < 0.05, "k2 = {}", g.k2);
        }
    }

    #[test]
    fn plane_is_flat_even_from_a_tilted_normal() {
        let mut rng = SplitMix(5);
        let flat = plane(20, 0.01, 0.6, &mut rng);
        let rotation = nalgebra::Rotation3::from_euler_angles(0.3, -1.1, 2.0);
        let mesh = TriMesh {
            vertices: flat
                .vertices
                .iter()
                .map(|p| rotation * p + Vector3::new(0.2, -0.4, 1.0))
                .collect(),
            triangles: flat.triangles.clone(),
        };
        let adj = VertexTriangles::new(&mesh);
        let normal = rotation * Vector3::z();
        let tilt = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 0.2);
        for _ in 0..100 {
            let t = rng.below(mesh.triangles.len());
            let p = point_on(&mesh, t, &mut rng);
            for n in [normal, -normal, rotation * (tilt * Vector3::z())] {
                let g = local_geometry(&mesh, &adj, t, &p, &n).unwrap();
                assert!(g.k1.abs() < 1e-8 && g.k2.abs() < 1e-8, "{g:?}");
                assert!(g.u_g < 1e-12 && g.residual_m < 1e-12, "{g:?}");
            }
        }
    }

    #[test]
    fn sharp_wedge_edges_score_far_above_their_faces_and_a_thin_cylinder() {
        // The thesis' neighbourhood reaches about two mesh spacings h from the use
        // triangle, so an edge meshed at spacing h reads like a cylinder of radius
        // of a few h: here h = 2.6 mm, and the edge beats a cylinder of 5 h = 13 mm.
        let r = 0.013;
        let thin = cylinder(r, 0.06, 64, 60);
        let thin_adj = VertexTriangles::new(&thin);
        let mut rng = SplitMix(13);
        let t = (0..thin.triangles.len())
            .find(|&t| (0.025..0.035).contains(&thin.corners(t)[0].x))
            .unwrap();
        let thin_u = at_random_point(&thin, &thin_adj, t, &mut rng).u_g;
        assert!((thin_u * r * r - 1.0).abs() < 0.1, "thin cylinder {thin_u}");

        for apex_deg in [30.0f64, 90.0] {
            // A wedge along x with its apex edge at y = z = 0, 50 mm deep, sides cut in 20.
            let half = (apex_deg / 2.0).to_radians();
            let depth = 0.05;
            let outline = subdivided_triangle(
                [
                    (0.0, 0.0),
                    (depth, depth * half.tan()),
                    (depth, -depth * half.tan()),
                ],
                20,
            );
            let mesh = prism(&outline, 0.1, 40);
            let adj = VertexTriangles::new(&mesh);
            let mid = |t: usize| {
                let [a, b, c] = mesh.corners(t);
                Point3::from((a.coords + b.coords + c.coords) / 3.0)
            };
            let touches_edge = |t: usize| mesh.corners(t).iter().any(|p| p.y.abs() < 1e-12);
            let central = |t: usize| (0.03..0.07).contains(&mid(t).x);
            let edge: Vec<f64> = (0..mesh.triangles.len())
                .filter(|&t| touches_edge(t) && central(t) && mid(t).y < 0.01)
                .map(|t| at_random_point(&mesh, &adj, t, &mut rng).u_g)
                .collect();
            // Face triangles whose neighbourhood stays on one flat side.
            let face: Vec<f64> = (0..mesh.triangles.len())
                .filter(|&t| central(t) && (0.015..0.035).contains(&mid(t).y))
                .map(|t| at_random_point(&mesh, &adj, t, &mut rng).u_g)
                .collect();
            assert!(edge.len() >= 40 && face.len() >= 40);
            let weakest_edge = edge.iter().copied().fold(f64::INFINITY, f64::min);
            let strongest_face = face.iter().copied().fold(0.0, f64::max);
            assert!(
                strongest_face < 1e-6,
                "{apex_deg}°: a flat face scores {strongest_face}"
            );
            assert!(
                weakest_edge > thin_u,
                "{apex_deg}°: edge {weakest_edge} vs cylinder {thin_u}"
            );
        }
    }

    #[test]
    fn too_few_vertices_fall_back_or_fail() {
        // A lone triangle: three vertices pin a tangent quadric (flat here), not six terms.
        let single = TriMesh {
            vertices: vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
            ],
            triangles: vec![[0, 1, 2]],
        };
        let adj = VertexTriangles::new(&single);
        let p = Point3::new(0.2, 0.2, 0.0);
        let g = local_geometry(&single, &adj, 0, &p, &Vector3::z()).unwrap();
        assert_eq!(g.fit, Fit::TangentQuadric);
        assert_eq!(g.neighbours, 3);
        assert!(g.u_g.abs() < 1e-20);
        // Seen edge-on, the same triangle's vertices are collinear: nothing to fit.
        assert_eq!(
            local_geometry(&single, &adj, 0, &p, &Vector3::x()),
            Err(CurvatureError::Degenerate { neighbours: 3 })
        );
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mesh = icosphere(1.0, 1);
        let adj = VertexTriangles::new(&mesh);
        let p = point_on(&mesh, 0, &mut SplitMix(1));
        let n = mesh.area_normal(0);
        let count = mesh.triangles.len();
        assert_eq!(
            local_geometry(&mesh, &adj, count, &p, &n),
            Err(CurvatureError::TriangleOutOfRange {
                triangle: count,
                count
            })
        );
        let nan = Point3::new(f64::NAN, 0.0, 0.0);
        assert_eq!(
            local_geometry(&mesh, &adj, 0, &nan, &n),
            Err(CurvatureError::NonFiniteInput { what: "point" })
        );
        let inf = Vector3::new(0.0, f64::INFINITY, 0.0);
        assert_eq!(
            local_geometry(&mesh, &adj, 0, &p, &inf),
            Err(CurvatureError::NonFiniteInput { what: "normal" })
        );
        assert_eq!(
            local_geometry(&mesh, &adj, 0, &p, &Vector3::zeros()),
            Err(CurvatureError::ZeroNormal)
        );
        // A huge but finite normal is only a direction.
        let huge = n.normalize() * 1e300;
        assert!(local_geometry(&mesh, &adj, 0, &p, &huge).is_ok());
        let other = icosphere(1.0, 2);
        assert!(matches!(
            local_geometry(&other, &adj, 0, &p, &n),
            Err(CurvatureError::AdjacencyMismatch { .. })
        ));
        // Hand-built meshes may name missing vertices or hold NaN positions.
        let mut broken = mesh.clone();
        broken.triangles[1] = [0, 1, 9999];
        let broken_adj = VertexTriangles::new(&broken);
        let with_zero = (0..broken.triangles.len())
            .find(|&t| t != 1 && broken.triangles[t].contains(&0))
            .unwrap();
        assert!(matches!(
            local_geometry(&broken, &broken_adj, with_zero, &p, &n),
            Err(CurvatureError::InvalidVertex { vertex: 9999, .. })
        ));
        assert!(matches!(
            local_geometry(&broken, &broken_adj, 1, &p, &n),
            Err(CurvatureError::InvalidVertex { vertex: 9999, .. })
        ));
        let mut poisoned = mesh.clone();
        let v = poisoned.triangles[0][0] as usize;
        poisoned.vertices[v].x = f64::NAN;
        let poisoned_adj = VertexTriangles::new(&poisoned);
        assert!(matches!(
            local_geometry(&poisoned, &poisoned_adj, 0, &p, &n),
            Err(CurvatureError::InvalidVertex { .. })
        ));
    }

    /// U_g of the ball patch at `p`, with the nearest triangle as the use triangle.
    fn patch_at(mesh: &TriMesh, adj: &VertexTriangles, p: &Point3<f64>, radius: f64) -> f64 {
        let dist = |t: usize| {
            let [a, b, c] = mesh.corners(t);
            distance_to_triangle(p, &a, &b, &c)
        };
        let t = (0..mesh.triangles.len())
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))
            .unwrap();
        patch_geometry(mesh, adj, t, p, &mesh.area_normal(t), radius)
            .unwrap()
            .u_g
    }

    #[test]
    fn patch_is_flat_on_a_plane_and_nearly_umbilic_on_a_sphere() {
        let mut rng = SplitMix(21);
        let flat = plane(20, 0.01, 0.6, &mut rng);
        let adj = VertexTriangles::new(&flat);
        for _ in 0..20 {
            let p = Point3::new(
                0.05 + 0.1 * rng.next_f64(),
                0.05 + 0.1 * rng.next_f64(),
                0.0,
            );
            let u = patch_at(&flat, &adj, &p, 0.02);
            assert!(u * 0.02 * 0.02 < 1e-12, "plane {u}");
        }
        let r = 0.05;
        let ball = icosphere(r, 4);
        let adj = VertexTriangles::new(&ball);
        for k in 0..20 {
            let t = (k * 97) % ball.triangles.len();
            let p = point_on(&ball, t, &mut rng);
            let u = patch_at(&ball, &adj, &p, 0.01);
            assert!(u * r * r < 0.05, "sphere {u} vs 1/R^2 = {}", 1.0 / (r * r));
        }
    }

    #[test]
    fn patch_cylinder_scores_inverse_radius_squared_at_any_resolution() {
        let r = 0.01;
        for sectors in [24, 96, 384] {
            let mesh = cylinder(r, 0.06, sectors, 30);
            let adj = VertexTriangles::new(&mesh);
            for k in 0..8 {
                let a = 0.37 + 0.71 * k as f64;
                let p = Point3::new(0.03, r * a.cos(), r * a.sin());
                let u = patch_at(&mesh, &adj, &p, 0.003);
                // 24 facets are 2.6 mm wide, near the patch's size; finer ones converge
                // to 1 + O(radius^2 / R^2) (1.035 here).
                let tol = if sectors < 96 { 0.2 } else { 0.05 };
                assert!(
                    (u * r * r - 1.0).abs() < tol,
                    "{sectors} sectors: {}",
                    u * r * r
                );
            }
        }
    }

    #[test]
    fn patch_wedge_reads_by_its_angle_not_by_its_mesh() {
        // Wedges along x with the apex edge at y = z = 0, as in the one-ring test above,
        // their sides cut in 4 (pieces 12.5 mm wide) or 64 (0.8 mm) across.
        let radius = 0.002;
        let edge_u_g = |apex_deg: f64, pieces: usize| {
            let half = (apex_deg / 2.0f64).to_radians();
            let depth = 0.05;
            let corners = [
                (0.0, 0.0),
                (depth, depth * half.tan()),
                (depth, -depth * half.tan()),
            ];
            let mesh = prism(&subdivided_triangle(corners, pieces), 0.1, 40);
            let adj = VertexTriangles::new(&mesh);
            patch_at(&mesh, &adj, &Point3::new(0.0512, 0.0, 0.0), radius)
        };
        let mut sharp_vs_blunt = Vec::new();
        for apex in [20.0, 90.0] {
            let (coarse, fine) = (edge_u_g(apex, 4), edge_u_g(apex, 64));
            assert!(
                (coarse / fine - 1.0).abs() < 0.2,
                "{apex}°: {coarse} (coarse) vs {fine} (fine)"
            );
            sharp_vs_blunt.push(fine);
        }
        // A 20 degree edge scores far above a right angle, and a right angle far above a
        // cylinder of the patch's own radius.
        assert!(
            sharp_vs_blunt[0] > 10.0 * sharp_vs_blunt[1],
            "{sharp_vs_blunt:?}"
        );
        assert!(
            sharp_vs_blunt[1] > 1.0 / (radius * radius),
            "{sharp_vs_blunt:?}"
        );
    }

    #[test]
    fn the_degree_4_rule_integrates_every_monomial_up_to_degree_4_exactly() {
        let fact = |n: u32| (1..=n).map(f64::from).product::<f64>();
        for i in 0..=4u32 {
            for j in 0..=(4 - i) {
                // Over the unit triangle (area 1/2): the integral of u^i v^j is i! j! / (i + j + 2)!.
                let exact = fact(i) * fact(j) / fact(i + j + 2);
                let rule: f64 = DEGREE_4_RULE
                    .iter()
                    .map(|(w, [_, u, v])| 0.5 * w * u.powi(i as i32) * v.powi(j as i32))
                    .sum();
                assert!(
                    (rule - exact).abs() < 1e-14,
                    "u^{i} v^{j}: {rule} vs {exact}"
                );
            }
        }
    }

    /// A function integrated over a patch piece.
    type Integrand<'a> = dyn Fn(&Point3<f64>) -> f64 + 'a;

    /// The integral of `f` by the weighted points of `sample_in_ball`.
    fn ball_integral(
        p: &Point3<f64>,
        r: f64,
        tri: [Point3<f64>; 3],
        f: impl Fn(&Point3<f64>) -> f64,
    ) -> f64 {
        let mut out = Vec::new();
        sample_in_ball(p, r, tri, &mut out);
        out.iter().map(|(q, w)| w * f(q)).sum()
    }

    /// A reference for the same integral: pieces split to 1/2^9 of the triangle, the
    /// degree-4 rule on those wholly inside, the centroid on those across the boundary.
    fn fine_integral(
        p: &Point3<f64>,
        r: f64,
        tri: [Point3<f64>; 3],
        depth: u32,
        f: &impl Fn(&Point3<f64>) -> f64,
    ) -> f64 {
        let [a, b, c] = tri;
        let area = 0.5 * (b - a).cross(&(c - a)).norm();
        if [a, b, c].iter().all(|v| (v - p).norm() <= r) {
            return DEGREE_4_RULE
                .iter()
                .map(|(w, [wa, wb, wc])| {
                    area * w
                        * f(&Point3::from(
                            a.coords * *wa + b.coords * *wb + c.coords * *wc,
                        ))
                })
                .sum();
        }
        let centroid = Point3::from((a.coords + b.coords + c.coords) / 3.0);
        if depth == 0 {
            return if (centroid - p).norm() <= r {
                area * f(&centroid)
            } else {
                0.0
            };
        }
        let (ab, bc, ca) = (
            Point3::from((a.coords + b.coords) / 2.0),
            Point3::from((b.coords + c.coords) / 2.0),
            Point3::from((c.coords + a.coords) / 2.0),
        );
        [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
            .into_iter()
            .map(|piece| fine_integral(p, r, piece, depth - 1, f))
            .sum()
    }

    #[test]
    fn the_ball_integration_is_exact_on_discs_and_agrees_with_fine_splitting() {
        let (r, h) = (0.002, 0.0006);
        let rho2: f64 = r * r - h * h;
        let p = Point3::new(0.0, 0.0, 0.0);
        let big = 10.0 * r;
        // A triangle covering the whole disc: three sectors; its moments about the centre.
        let cover = [
            Point3::new(-big, -big, h),
            Point3::new(big, -big, h),
            Point3::new(0.0, big, h),
        ];
        let pi = std::f64::consts::PI;
        let moments: [(&Integrand<'_>, f64); 4] = [
            (&|_| 1.0, pi * rho2),
            (&|q| q.x * q.x, pi * rho2 * rho2 / 4.0),
            (&|q| q.x.powi(4), pi * rho2.powi(3) / 8.0),
            (&|q| q.x * q.x * q.y * q.y, pi * rho2.powi(3) / 24.0),
        ];
        for (f, exact) in moments {
            let got = ball_integral(&p, r, cover, f);
            assert!((got - exact).abs() < 1e-10 * exact, "{got} vs {exact}");
        }
        // An edge through the centre: the half disc y >= 0.
        let half = [
            Point3::new(-big, 0.0, h),
            Point3::new(big, 0.0, h),
            Point3::new(0.0, big, h),
        ];
        let area = ball_integral(&p, r, half, |_| 1.0);
        assert!((area - pi * rho2 / 2.0).abs() < 1e-11 * area);
        let first = ball_integral(&p, r, half, |q| q.y);
        let exact = 2.0 * rho2.powf(1.5) / 3.0;
        assert!((first - exact).abs() < 1e-11 * exact, "{first} vs {exact}");
        // Random triangles about the size of the ball, across its boundary.
        let mut rng = SplitMix(5);
        let mut crossing = 0;
        for _ in 0..40 {
            let mut corner = || {
                Point3::new(
                    (rng.next_f64() - 0.5) * 3.0 * r,
                    (rng.next_f64() - 0.5) * 3.0 * r,
                    (rng.next_f64() - 0.5) * 1.5 * r,
                )
            };
            let tri = [corner(), corner(), corner()];
            let scale = 0.5 * (tri[1] - tri[0]).cross(&(tri[2] - tri[0])).norm();
            let inside = tri.iter().filter(|v| v.coords.norm() <= r).count();
            crossing += usize::from(inside > 0 && inside < 3);
            let fs: [&Integrand<'_>; 4] = [&|_| 1.0, &|q| q.x / r, &|q| (q.y / r).powi(2), &|q| {
                (q.x * q.z / (r * r)).powi(2)
            }];
            for f in fs {
                let got = ball_integral(&p, r, tri, f);
                let want = fine_integral(&p, r, tri, 9, &f);
                assert!(
                    (got - want).abs() < 2e-4 * scale,
                    "{got} vs {want} (area {scale})"
                );
            }
        }
        assert!(crossing > 10, "{crossing}");
    }

    #[test]
    fn patch_rejects_a_bad_radius() {
        let mesh = cylinder(0.01, 0.06, 24, 10);
        let adj = VertexTriangles::new(&mesh);
        let p = point_on(&mesh, 3, &mut SplitMix(1));
        for bad in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                patch_geometry(&mesh, &adj, 3, &p, &mesh.area_normal(3), bad),
                Err(CurvatureError::BadRadius(_))
            ));
        }
    }

    /// A random point of a 30 mm cylinder and the same cylinder scaled by `s`.
    struct ScaledCase {
        base: TriMesh,
        adj: VertexTriangles,
        t: usize,
        p: Point3<f64>,
        n: Vector3<f64>,
        scaled: TriMesh,
    }

    fn scaled_case(s: f64, seed: u64) -> ScaledCase {
        let base = cylinder(0.03, 0.2, 40, 30);
        let adj = VertexTriangles::new(&base);
        let mut rng = SplitMix(seed);
        let t = rng.below(base.triangles.len());
        let p = point_on(&base, t, &mut rng);
        let n = base.area_normal(t);
        let scaled = TriMesh {
            vertices: base.vertices.iter().map(|v| v * s).collect(),
            triangles: base.triangles.clone(),
        };
        ScaledCase {
            base,
            adj,
            t,
            p,
            n,
            scaled,
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn scaling_the_mesh_by_s_scales_u_g_by_one_over_s_squared(
            s in 1e-3f64..1e3,
            seed in any::<u64>(),
        ) {
            let ScaledCase { base, adj, t, p, n, scaled } = scaled_case(s, seed);
            let g = local_geometry(&base, &adj, t, &p, &n).unwrap();
            let gs = local_geometry(&scaled, &adj, t, &(p * s), &n).unwrap();
            let close = |x: f64, y: f64, unit: f64| (x - y).abs() <= 1e-9 * unit;
            let unit = 1.0 / 0.03;
            prop_assert!(close(gs.u_g * s * s, g.u_g, unit * unit), "{} vs {}", gs.u_g * s * s, g.u_g);
            prop_assert!(close(gs.k1 * s, g.k1, unit) && close(gs.k2 * s, g.k2, unit));
            prop_assert!(close(gs.residual_m / s, g.residual_m, 0.03));
            prop_assert_eq!(gs.neighbours, g.neighbours);
        }

        #[test]
        fn scaling_the_mesh_and_radius_by_s_scales_the_patch_u_g_by_one_over_s_squared(
            s in 1e-3f64..1e3,
            seed in any::<u64>(),
        ) {
            let ScaledCase { base, adj, t, p, n, scaled } = scaled_case(s, seed);
            let g = patch_geometry(&base, &adj, t, &p, &n, 0.004).unwrap();
            let gs = patch_geometry(&scaled, &adj, t, &(p * s), &n, 0.004 * s).unwrap();
            let unit = 1.0 / 0.03;
            prop_assert!((gs.u_g * s * s - g.u_g).abs() <= 1e-6 * unit * unit, "{} vs {}", gs.u_g * s * s, g.u_g);
            prop_assert!((gs.k1 * s - g.k1).abs() <= 1e-6 * unit && (gs.k2 * s - g.k2).abs() <= 1e-6 * unit);
            // Not the point counts: where an edge grazes the ball's boundary, rounding
            // at one scale can add a sector of (nearly) zero sweep that the other lacks;
            // its weights are (nearly) zero, so the integrals above agree regardless.
        }
    }
}

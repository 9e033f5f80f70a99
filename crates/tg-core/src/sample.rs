//! Deterministic maps from points of the unit hypercube to pregrasps and use locations.
//!
//! Thesis 6.4.1 asks for maps that are *uniform* (uniform inputs give uniform
//! outputs in the target space) and *deterministic* (no hidden random draws), so
//! that the data generator (feeding points of a [`crate::stream::Stream`]) and an
//! optimiser (proposing points itself) search the same space.
//!
//! - [`SurfaceSampler`]: a uniform point on the mesh surface from `(s0, s1)`
//!   (thesis 6.4.1.1, eqs. 6.12-6.19).
//! - [`constrained_rotation`]: a uniform rotation whose approach direction lies in
//!   the cone `d_a . n_in >= tau_g` from `(s0, s1, s2)` (thesis 6.4.1.2, eqs. 6.20-6.28).
//! - [`PregraspMapper`]: the two pregrasp parameterisations of thesis 5.3.1.2
//!   ([`Parameterisation::Unbiased`], [`Parameterisation::Minimal`]).
//! - [`UseMapper`]: use locations, uniform on the surface or by direction mapping DM.
//!
//! **Out-of-range inputs.** Every map clamps each input coordinate into `[0, 1]`
//! first; NaN is mapped to 0. No map panics on any input.

use std::f64::consts::{PI, SQRT_2, TAU};

use nalgebra::{Point3, Quaternion, UnitQuaternion, Vector3};

use crate::mesh::TriMesh;

/// The default cone threshold `tau_g` of eq. 5.2: approach directions with `d_a . n_in >= 0.1`.
pub const DEFAULT_TAU_G: f64 = 0.1;

/// The clearance (m) added to the standoff of [`PregraspMapper::default_standoff`].
pub const DEFAULT_CLEARANCE_M: f64 = 0.1;

/// Why a sampler or mapper cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampleError {
    /// The mesh has no triangles to sample.
    #[error("mesh has no triangles")]
    NoTriangles,
    /// A triangle names a vertex the mesh does not have.
    #[error(
        "triangle {triangle} refers to vertex {vertex}, but the mesh has {vertex_count} vertices"
    )]
    BadIndex {
        /// The triangle.
        triangle: usize,
        /// The missing vertex index.
        vertex: u32,
        /// How many vertices there are.
        vertex_count: usize,
    },
    /// The total surface area is zero, negative or not finite.
    #[error("mesh surface area {area} is not a positive finite number")]
    BadArea {
        /// The computed total area.
        area: f64,
    },
    /// A mapper parameter is outside its domain.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The domain it must lie in.
        reason: &'static str,
    },
}

/// Clamps into `[0, 1]`, mapping NaN to 0 (the documented rule for every map input).
#[inline(always)]
fn unit(x: f64) -> f64 {
    // Written with comparisons (not f64::clamp) so that NaN falls to 0.
    if x >= 0.0 {
        if x <= 1.0 { x } else { 1.0 }
    } else {
        0.0
    }
}

/// A point on the mesh surface with its triangle and outward normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// The point, in the mesh frame.
    pub point: Point3<f64>,
    /// The index of its triangle in the mesh's `triangles`.
    pub triangle: usize,
    /// The unit outward normal of that triangle.
    pub normal: Vector3<f64>,
}

/// One triangle as the samplers need it: a corner, the two edges from it, the unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tri {
    v1: Point3<f64>,
    /// `v2 - v1`.
    e2: Vector3<f64>,
    /// `v3 - v1`.
    e3: Vector3<f64>,
    /// Unit outward normal; zero for a degenerate triangle (never sampled nor hit).
    normal: Vector3<f64>,
}

/// Area-weighted uniform sampling of a mesh surface (thesis 6.4.1.1) and ray queries on it.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceSampler {
    tris: Vec<Tri>,
    /// Inclusive prefix sums of the triangle areas: `cum[i] = A_{i+1}` of eq. 6.13.
    cum: Vec<f64>,
    /// The total area `A` (the last prefix sum).
    total: f64,
    /// The last triangle with a non-empty interval `[A_{i-1}, A_i)`: where `s0 = 1` lands.
    last: usize,
    /// Guide table: `guide[k]` is the first triangle `i` with `bucket(cum[i]) >= k`.
    guide: Vec<u32>,
    /// `bucket(x) = floor(x * bucket_scale)`, about one bucket per triangle.
    bucket_scale: f64,
}

impl SurfaceSampler {
    /// Precomputes the cumulative areas of `mesh`; fails on bad indices or a zero or non-finite area.
    pub fn new(mesh: &TriMesh) -> Result<Self, SampleError> {
        if mesh.triangles.is_empty() {
            return Err(SampleError::NoTriangles);
        }
        let n_vertices = mesh.vertices.len();
        let mut tris = Vec::with_capacity(mesh.triangles.len());
        let mut cum = Vec::with_capacity(mesh.triangles.len());
        let mut total = 0.0;
        let mut last = 0;
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let mut corners = [Point3::origin(); 3];
            for (corner, &vi) in corners.iter_mut().zip(tri) {
                *corner = *mesh
                    .vertices
                    .get(vi as usize)
                    .ok_or(SampleError::BadIndex {
                        triangle: t,
                        vertex: vi,
                        vertex_count: n_vertices,
                    })?;
            }
            let [v1, v2, v3] = corners;
            let (e2, e3) = (v2 - v1, v3 - v1);
            let cross = e2.cross(&e3);
            let double_area = cross.norm();
            let normal = if double_area > 0.0 && double_area.is_finite() {
                cross / double_area
            } else {
                Vector3::zeros()
            };
            let before = total;
            total += 0.5 * double_area;
            // Only a triangle that widens the running sum owns a non-empty
            // interval of eq. 6.13 (one far below the sum's rounding does not).
            if total > before {
                last = t;
            }
            cum.push(total);
            tris.push(Tri { v1, e2, e3, normal });
        }
        if !(total.is_finite() && total > 0.0) {
            return Err(SampleError::BadArea { area: total });
        }
        let n = cum.len();
        let bucket_scale = n as f64 / total;
        let bucket = |x: f64| (x * bucket_scale) as usize;
        // u32 entries halve the table; a mesh too large for them (never seen in
        // practice) just goes without it and uses the full binary search.
        let mut guide = Vec::new();
        if let Ok(n32) = u32::try_from(n) {
            guide = vec![n32; bucket(total) + 2];
            let mut k = 0;
            for (i, &c) in (0u32..).zip(&cum) {
                let top = bucket(c).min(guide.len() - 1);
                while k <= top {
                    guide[k] = i;
                    k += 1;
                }
            }
        }
        Ok(Self {
            tris,
            cum,
            total,
            last,
            guide,
            bucket_scale,
        })
    }

    /// The first triangle `i` with `cum[i] > x` (`n` if none): the binary search of eq. 6.13.
    ///
    /// The guide table (Chen and Asau's cutpoint method) narrows the search to the
    /// triangles whose prefix sums share `x`'s bucket, usually one or two; since
    /// `bucket` is monotone, the answer always lies in `guide[k]..=guide[k + 1]`,
    /// so the result is exactly the full binary search's.
    #[inline]
    fn find(&self, x: f64) -> usize {
        let k = (x * self.bucket_scale) as usize;
        match (self.guide.get(k), self.guide.get(k + 1)) {
            (Some(&lo), Some(&hi)) => {
                let (lo, hi) = (lo as usize, (hi as usize + 1).min(self.cum.len()));
                match self.cum.get(lo..hi) {
                    Some(window) => lo + window.partition_point(|&c| c <= x),
                    None => self.cum.partition_point(|&c| c <= x),
                }
            }
            _ => self.cum.partition_point(|&c| c <= x),
        }
    }

    /// Number of triangles (including degenerate ones, which are never sampled).
    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// The total surface area (m^2).
    pub fn area(&self) -> f64 {
        self.total
    }

    /// The uniform surface point of `(s0, s1)` (thesis eqs. 6.13, 6.15, 6.19); inputs are clamped into `[0, 1]`, NaN to 0.
    #[inline]
    pub fn sample(&self, s0: f64, s1: f64) -> SurfacePoint {
        let (s0, s1) = (unit(s0), unit(s1));
        // thesis eq. 6.13: triangle i with s0*A in [A_{i-1}, A_i); zero-area
        // triangles have empty intervals and are skipped by the strict `>`.
        let x = s0 * self.total;
        let i = self.find(x).min(self.last);
        let hi = self.cum.get(i).copied().unwrap_or(self.total);
        let lo = match i.checked_sub(1) {
            Some(p) => self.cum.get(p).copied().unwrap_or(0.0),
            None => 0.0,
        };
        // thesis eq. 6.15; clamped because rounding can push it a hair outside.
        let s0r = unit((x - lo) / (hi - lo));
        let r1 = s0r.sqrt();
        let Some(t) = self.tris.get(i) else {
            // Unreachable: `i <= last < tris.len()` by construction.
            return SurfacePoint {
                point: Point3::origin(),
                triangle: 0,
                normal: Vector3::z(),
            };
        };
        // thesis eq. 6.19, rewritten on the edges from v1:
        // (1 - r1) v1 + r1 s1 v2 + r1 (1 - s1) v3 = v1 + r1 s1 e2 + r1 (1 - s1) e3.
        let point = t.v1 + t.e2 * (r1 * s1) + t.e3 * (r1 * (1.0 - s1));
        SurfacePoint {
            point,
            triangle: i,
            normal: t.normal,
        }
    }

    /// The farthest intersection of the ray `origin + t dir` (`t >= 0`) with the surface, or `None`.
    ///
    /// Brute force over all triangles with the Moller-Trumbore test (both
    /// windings count): O(triangles) per query. `dir` need not be unit.
    pub fn farthest_hit(&self, origin: &Point3<f64>, dir: &Vector3<f64>) -> Option<SurfacePoint> {
        // A small tolerance on the barycentric bounds keeps rays through shared
        // edges and vertices from slipping between two triangles.
        const EPS: f64 = 1e-12;
        let mut best: Option<(f64, usize, f64, f64)> = None;
        for (i, t) in self.tris.iter().enumerate() {
            let p = dir.cross(&t.e3);
            let det = t.e2.dot(&p);
            if det == 0.0 || !det.is_finite() {
                continue;
            }
            let inv = 1.0 / det;
            let s = origin - t.v1;
            let u = s.dot(&p) * inv;
            if !(-EPS..=1.0 + EPS).contains(&u) {
                continue;
            }
            let q = s.cross(&t.e2);
            let v = dir.dot(&q) * inv;
            if !(v >= -EPS && u + v <= 1.0 + EPS) {
                continue;
            }
            let dist = t.e3.dot(&q) * inv;
            if dist >= 0.0 && best.is_none_or(|(b, ..)| dist > b) {
                best = Some((dist, i, u, v));
            }
        }
        let (_, i, u, v) = best?;
        let t = self.tris.get(i)?;
        let (u, v) = (unit(u), unit(v));
        let v = v.min(1.0 - u);
        // On the triangle itself (not origin + dist*dir) so the point lies exactly on the surface.
        Some(SurfacePoint {
            point: t.v1 + t.e2 * u + t.e3 * v,
            triangle: i,
            normal: t.normal,
        })
    }
}

/// Shoemake's uniform rotation with the x/z swap of thesis eq. 6.21, from `(r1, r2, r3)` in `[0, 1]^3`.
///
/// As a quaternion `(w, x, y, z) = (sqrt(1-r1) sin 2 pi r2, sqrt(r1) cos 2 pi r3,
/// sqrt(r1) sin 2 pi r3, sqrt(1-r1) cos 2 pi r2)`, so that the image of `+z` has
/// z component `1 - 2 r1` (eq. 6.24). Inputs are clamped into `[0, 1]`, NaN to 0.
pub fn shoemake_rotation(r1: f64, r2: f64, r3: f64) -> UnitQuaternion<f64> {
    let (r1, r2, r3) = (unit(r1), unit(r2), unit(r3));
    let (a, b) = ((1.0 - r1).sqrt(), r1.sqrt());
    let (s2, c2) = (TAU * r2).sin_cos();
    let (s3, c3) = (TAU * r3).sin_cos();
    // thesis eq. 6.21, components in (w, x, y, z) order (the order eqs. 6.23-6.24 use).
    UnitQuaternion::from_quaternion(Quaternion::new(a * s2, b * c3, b * s3, a * c2))
}

/// The minimal rotation taking `+z` to the direction of `n` (the `R_n` of thesis eq. 6.28).
///
/// `n` need not be unit. For `n` along `-z` it is the half turn about `+x`; a
/// zero or non-finite `n` gives the identity (it is treated as `+z`).
pub fn rotation_from_z(n: &Vector3<f64>) -> UnitQuaternion<f64> {
    let len = n.norm();
    if !(len.is_finite() && len > 0.0) {
        return UnitQuaternion::identity();
    }
    let n = n / len;
    let perp2 = n.x * n.x + n.y * n.y;
    // The half-way quaternion (1 + z.n, z x n); 1 + n_z is rewritten as
    // perp2 / (1 - n_z) for n_z < 0 to avoid cancellation near -z.
    let w = if n.z >= 0.0 {
        1.0 + n.z
    } else {
        perp2 / (1.0 - n.z)
    };
    if w == 0.0 && perp2 == 0.0 {
        return UnitQuaternion::from_quaternion(Quaternion::new(0.0, 1.0, 0.0, 0.0));
    }
    UnitQuaternion::from_quaternion(Quaternion::new(w, -n.y, n.x, 0.0))
}

/// The uniform rotation constrained to the cone `d_a . n_in >= tau_g` (thesis eqs. 6.26, 6.28).
///
/// `R = R_n o S(s0 (1 - tau_g) / 2, s1, s2)`: [`shoemake_rotation`] with `r1`
/// scaled so that `S(+z) . z >= tau_g`, composed with [`rotation_from_z`] of the
/// inward normal. The palm's `+z` is the approach, so `d_a = R z` satisfies
/// `d_a . n_in >= tau_g` (`n_in` normalised here). `s*` are clamped into `[0, 1]`
/// (NaN to 0); `tau_g` is clamped into `[-1, 1]` (NaN gives [`DEFAULT_TAU_G`]).
pub fn constrained_rotation(
    s0: f64,
    s1: f64,
    s2: f64,
    inward_normal: &Vector3<f64>,
    tau_g: f64,
) -> UnitQuaternion<f64> {
    let tau = if tau_g.is_nan() {
        DEFAULT_TAU_G
    } else {
        tau_g.clamp(-1.0, 1.0)
    };
    // thesis eq. 6.25-6.26: r1 in [0, (1 - tau_g)/2] <=> (S z)_z = 1 - 2 r1 >= tau_g.
    let h = shoemake_rotation(unit(s0) * (1.0 - tau) * 0.5, s1, s2);
    rotation_from_z(inward_normal) * h
}

/// A palm pose in the object frame: palm-face centre and orientation (palm `+z` = approach).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// The palm-face centre (m).
    pub position: Point3<f64>,
    /// The palm orientation.
    pub orientation: UnitQuaternion<f64>,
}

impl Pose {
    /// The approach direction: the palm's `+z` axis in the object frame.
    pub fn approach(&self) -> Vector3<f64> {
        self.orientation * Vector3::z()
    }
}

/// A pregrasp: the starting palm pose, the spread DoF and the point aimed at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pregrasp {
    /// The palm pose the approach starts from.
    pub pose: Pose,
    /// The hand's pregrasp DoF (Barrett: finger spread), in `[0, 1]`.
    pub spread: f64,
    /// The aimed surface point (unbiased) or the offset point `P_off` (minimal).
    pub target: Point3<f64>,
}

/// The pregrasp parameterisations of thesis 5.3.1.2, both maps from `[0, 1]^6`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Parameterisation {
    /// `x = (dof, s0, s1, q0, q1, q2)`: surface target, cone-constrained orientation (thesis 6.4.1).
    Unbiased,
    /// `x = (ox, oy, roll, pitch, yaw, dof)`: xy offset from the centre of mass, Euler angles.
    Minimal,
}

impl Parameterisation {
    /// The dimension of the hypercube both parameterisations map from.
    pub const DIM: usize = 6;
}

/// What the pregrasp maps need about one object: its surface, centre of mass, max radius, standoff, `tau_g`.
#[derive(Debug, Clone, PartialEq)]
pub struct PregraspMapper {
    sampler: SurfaceSampler,
    com: Point3<f64>,
    max_radius: f64,
    standoff: f64,
    tau_g: f64,
}

impl PregraspMapper {
    /// A mapper for `mesh` with the default standoff and `tau_g`.
    pub fn new(mesh: &TriMesh, com: Point3<f64>, max_radius: f64) -> Result<Self, SampleError> {
        Self::from_sampler(SurfaceSampler::new(mesh)?, com, max_radius)
    }

    /// A mapper over an existing sampler, with the default standoff and `tau_g`.
    pub fn from_sampler(
        sampler: SurfaceSampler,
        com: Point3<f64>,
        max_radius: f64,
    ) -> Result<Self, SampleError> {
        if !com.iter().all(|c| c.is_finite()) {
            return Err(SampleError::InvalidParameter {
                name: "centre of mass",
                value: com
                    .iter()
                    .copied()
                    .find(|c| !c.is_finite())
                    .unwrap_or(f64::NAN),
                reason: "must be finite",
            });
        }
        if !(max_radius.is_finite() && max_radius > 0.0) {
            return Err(SampleError::InvalidParameter {
                name: "max radius",
                value: max_radius,
                reason: "must be a positive finite length (m)",
            });
        }
        Ok(Self {
            sampler,
            com,
            max_radius,
            standoff: Self::default_standoff(max_radius),
            tau_g: DEFAULT_TAU_G,
        })
    }

    /// `(1 + sqrt 2) max_radius + DEFAULT_CLEARANCE_M`: puts the palm origin of either map at least
    /// the clearance outside the bounding sphere about the centre of mass.
    ///
    /// Unbiased targets lie within `max_radius` of the centre of mass and minimal
    /// offsets within `sqrt 2 max_radius`, so backing off this far along the
    /// approach always starts outside the object. Fingers reaching ahead of the
    /// palm need a larger clearance ([`Self::with_standoff`]).
    pub fn default_standoff(max_radius: f64) -> f64 {
        (1.0 + SQRT_2) * max_radius + DEFAULT_CLEARANCE_M
    }

    /// Sets the back-off distance (m) from the target to the palm along the approach.
    pub fn with_standoff(mut self, standoff: f64) -> Result<Self, SampleError> {
        if !(standoff.is_finite() && standoff >= 0.0) {
            return Err(SampleError::InvalidParameter {
                name: "standoff",
                value: standoff,
                reason: "must be a finite length >= 0 (m)",
            });
        }
        self.standoff = standoff;
        Ok(self)
    }

    /// Sets the cone threshold `tau_g` of eq. 5.2 (in `[-1, 1]`; -1 allows every direction).
    pub fn with_tau_g(mut self, tau_g: f64) -> Result<Self, SampleError> {
        if !(-1.0..=1.0).contains(&tau_g) {
            return Err(SampleError::InvalidParameter {
                name: "tau_g",
                value: tau_g,
                reason: "must lie in [-1, 1]",
            });
        }
        self.tau_g = tau_g;
        Ok(self)
    }

    /// The surface sampler.
    pub fn sampler(&self) -> &SurfaceSampler {
        &self.sampler
    }

    /// The centre of mass (object frame, m).
    pub fn com(&self) -> Point3<f64> {
        self.com
    }

    /// The max radius about the centre of mass (m).
    pub fn max_radius(&self) -> f64 {
        self.max_radius
    }

    /// The back-off distance (m).
    pub fn standoff(&self) -> f64 {
        self.standoff
    }

    /// The cone threshold `tau_g`.
    pub fn tau_g(&self) -> f64 {
        self.tau_g
    }

    /// The pregrasp of `x` under `param`; coordinates are clamped into `[0, 1]`, NaN to 0.
    pub fn map(&self, param: Parameterisation, x: &[f64; 6]) -> Pregrasp {
        match param {
            Parameterisation::Unbiased => self.unbiased(x),
            Parameterisation::Minimal => self.minimal(x),
        }
    }

    /// The unbiased map (thesis 5.3.1.2, 6.4.1): `x = (dof, s0, s1, q0, q1, q2)`.
    ///
    /// Target = [`SurfaceSampler::sample`]`(s0, s1)`; orientation =
    /// [`constrained_rotation`]`(q0, q1, q2, -normal, tau_g)`; palm =
    /// target - standoff * d_a.
    pub fn unbiased(&self, x: &[f64; 6]) -> Pregrasp {
        let [dof, s0, s1, q0, q1, q2] = *x;
        let sp = self.sampler.sample(s0, s1);
        let orientation = constrained_rotation(q0, q1, q2, &(-sp.normal), self.tau_g);
        let approach = orientation * Vector3::z();
        Pregrasp {
            pose: Pose {
                position: sp.point - approach * self.standoff,
                orientation,
            },
            spread: unit(dof),
            target: sp.point,
        }
    }

    /// The minimal map (thesis 5.3.1.2): `x = (ox, oy, roll, pitch, yaw, dof)`.
    ///
    /// `P_off = com + ((2 ox - 1) r, (2 oy - 1) r, 0)` with `r` the max radius (the
    /// object's xy plane through the centre of mass); roll, pitch and yaw are each
    /// `2 pi x - pi` in `[-pi, pi]` and the orientation is `Rz(yaw) Ry(pitch) Rx(roll)`
    /// of the palm from the object frame; palm = `P_off - standoff * d_a`.
    pub fn minimal(&self, x: &[f64; 6]) -> Pregrasp {
        let [ox, oy, roll, pitch, yaw, dof] = *x;
        let r = self.max_radius;
        let target =
            self.com + Vector3::new((2.0 * unit(ox) - 1.0) * r, (2.0 * unit(oy) - 1.0) * r, 0.0);
        let angle = |t: f64| TAU * unit(t) - PI;
        let orientation = UnitQuaternion::from_euler_angles(angle(roll), angle(pitch), angle(yaw));
        let approach = orientation * Vector3::z();
        Pregrasp {
            pose: Pose {
                position: target - approach * self.standoff,
                orientation,
            },
            spread: unit(dof),
            target,
        }
    }
}

/// The unit direction of `(u, v)`, uniform on the sphere: `z = 1 - 2u`, azimuth `2 pi v` (inputs clamped, NaN to 0).
pub fn sphere_direction(u: f64, v: f64) -> Vector3<f64> {
    let (u, v) = (unit(u), unit(v));
    // sqrt(1 - z^2) = 2 sqrt(u (1 - u)), without the cancellation near the poles.
    let rho = 2.0 * (u * (1.0 - u)).sqrt();
    let (s, c) = (TAU * v).sin_cos();
    Vector3::new(rho * c, rho * s, 1.0 - 2.0 * u)
}

/// Use locations of one object: uniform on the surface, or by the direction mapping DM (thesis 5.3.1.2).
#[derive(Debug, Clone, PartialEq)]
pub struct UseMapper {
    sampler: SurfaceSampler,
    com: Point3<f64>,
}

impl UseMapper {
    /// A use mapper over `sampler`, casting DM rays from `com` (must be finite).
    pub fn new(sampler: SurfaceSampler, com: Point3<f64>) -> Result<Self, SampleError> {
        if let Some(&c) = com.iter().find(|c| !c.is_finite()) {
            return Err(SampleError::InvalidParameter {
                name: "centre of mass",
                value: c,
                reason: "must be finite",
            });
        }
        Ok(Self { sampler, com })
    }

    /// The surface sampler.
    pub fn sampler(&self) -> &SurfaceSampler {
        &self.sampler
    }

    /// A use location uniform on the surface (the unbiased use parameterisation).
    pub fn uniform(&self, s0: f64, s1: f64) -> SurfacePoint {
        self.sampler.sample(s0, s1)
    }

    /// DM: the farthest surface point on the ray from the centre of mass along
    /// [`sphere_direction`]`(u, v)`, or `None` if the ray misses.
    ///
    /// Brute force: O(triangles) per call (see [`SurfaceSampler::farthest_hit`]).
    pub fn direction(&self, u: f64, v: f64) -> Option<SurfacePoint> {
        self.sampler
            .farthest_hit(&self.com, &sphere_direction(u, v))
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use proptest::prelude::*;

    use super::*;
    use crate::stream::{Stream, object_id};

    // ---------- test meshes ----------

    /// Orients every triangle of a convex piece so its normal points away from
    /// `centre` (or towards it when `outward` is false, for a cavity).
    fn orient(tris: &mut [[u32; 3]], verts: &[Point3<f64>], centre: Point3<f64>, outward: bool) {
        for t in tris.iter_mut() {
            let [a, b, c] = t.map(|i| verts[i as usize]);
            let n = (b - a).cross(&(c - a));
            let centroid = Point3::from((a.coords + b.coords + c.coords) / 3.0);
            if (n.dot(&(centroid - centre)) > 0.0) != outward {
                t.swap(1, 2);
            }
        }
    }

    /// The axis-aligned box [lo, hi]^3 as 12 triangles, appended to `mesh`.
    fn push_box(mesh: &mut TriMesh, lo: f64, hi: f64, outward: bool) {
        let base = mesh.vertices.len() as u32;
        for k in 0..8 {
            let c = |bit: u32| if k & bit != 0 { hi } else { lo };
            mesh.vertices.push(Point3::new(c(1), c(2), c(4)));
        }
        // Each face: the four corners with one coordinate bit fixed.
        let mut tris = Vec::new();
        for axis in [1u32, 2, 4] {
            for side in [0u32, axis] {
                let others: Vec<u32> = [1u32, 2, 4].into_iter().filter(|&b| b != axis).collect();
                let q = |i: u32, j: u32| base + side + i * others[0] + j * others[1];
                tris.push([q(0, 0), q(1, 0), q(1, 1)]);
                tris.push([q(0, 0), q(1, 1), q(0, 1)]);
            }
        }
        let centre = Point3::new(0.5 * (lo + hi), 0.5 * (lo + hi), 0.5 * (lo + hi));
        orient(&mut tris, &mesh.vertices, centre, outward);
        mesh.triangles.extend(tris);
    }

    fn unit_cube() -> TriMesh {
        let mut m = TriMesh::default();
        push_box(&mut m, 0.0, 1.0, true);
        m
    }

    /// A cube [-1, 1]^3 with a cube cavity [-0.5, 0.5]^3: every ray from the
    /// centre crosses the surface twice.
    fn hollow_cube() -> TriMesh {
        let mut m = TriMesh::default();
        push_box(&mut m, -1.0, 1.0, true);
        push_box(&mut m, -0.5, 0.5, false);
        m
    }

    /// The unit icosphere: an icosahedron subdivided `level` times, projected on the sphere.
    fn icosphere(level: usize) -> TriMesh {
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        let mut verts = Vec::new();
        for a in [-1.0, 1.0] {
            for b in [-phi, phi] {
                verts.push(Vector3::new(0.0, a, b));
                verts.push(Vector3::new(a, b, 0.0));
                verts.push(Vector3::new(b, 0.0, a));
            }
        }
        // Faces are the triples of mutually adjacent vertices (edge length 2).
        let mut tris = Vec::new();
        let adj = |i: usize, j: usize| ((verts[i] - verts[j]).norm_squared() - 4.0).abs() < 1e-9;
        for i in 0..12 {
            for j in i + 1..12 {
                for k in j + 1..12 {
                    if adj(i, j) && adj(j, k) && adj(i, k) {
                        tris.push([i as u32, j as u32, k as u32]);
                    }
                }
            }
        }
        assert_eq!(tris.len(), 20);
        let mut verts: Vec<Vector3<f64>> = verts.iter().map(|v| v.normalize()).collect();
        for _ in 0..level {
            let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
            let mut next = Vec::new();
            for [a, b, c] in tris {
                let mut m = |p: u32, q: u32| {
                    *mid.entry((p.min(q), p.max(q))).or_insert_with(|| {
                        verts.push((verts[p as usize] + verts[q as usize]).normalize());
                        verts.len() as u32 - 1
                    })
                };
                let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
                next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            }
            tris = next;
        }
        let vertices: Vec<Point3<f64>> = verts.into_iter().map(Point3::from).collect();
        orient(&mut tris, &vertices, Point3::origin(), true);
        TriMesh {
            vertices,
            triangles: tris,
        }
    }

    /// Disjoint triangles of areas `areas` (right triangles with legs sqrt(2 a)).
    fn triangles_with_areas(areas: &[f64]) -> TriMesh {
        let mut m = TriMesh::default();
        for (k, &a) in areas.iter().enumerate() {
            let l = (2.0 * a).sqrt();
            let o = Point3::new(10.0 * k as f64, 0.0, 0.0);
            let base = m.vertices.len() as u32;
            m.vertices.extend([
                o,
                o + Vector3::new(l, 0.0, 0.0),
                o + Vector3::new(0.0, l, 0.0),
            ]);
            m.triangles.push([base, base + 1, base + 2]);
        }
        m
    }

    // ---------- statistics helpers ----------

    /// Pearson chi-square of `counts` against `expected` counts.
    fn chi_square(counts: &[u64], expected: &[f64]) -> f64 {
        counts
            .iter()
            .zip(expected)
            .map(|(&c, &e)| (c as f64 - e).powi(2) / e)
            .sum()
    }

    /// Upper chi-square quantile at p = 1e-4 (Wilson-Hilferty approximation).
    fn chi_square_critical(dof: usize) -> f64 {
        let k = dof as f64;
        k * (1.0 - 2.0 / (9.0 * k) + 3.719 * (2.0 / (9.0 * k)).sqrt()).powi(3)
    }

    /// The two-sample Kolmogorov-Smirnov statistic.
    fn ks_statistic(a: &mut [f64], b: &mut [f64]) -> f64 {
        a.sort_by(f64::total_cmp);
        b.sort_by(f64::total_cmp);
        let (mut i, mut j, mut d) = (0, 0, 0.0f64);
        let (n, m) = (a.len() as f64, b.len() as f64);
        while i < a.len() && j < b.len() {
            let x = a[i].min(b[j]);
            while i < a.len() && a[i] <= x {
                i += 1;
            }
            while j < b.len() && b[j] <= x {
                j += 1;
            }
            d = d.max((i as f64 / n - j as f64 / m).abs());
        }
        d
    }

    /// The two-sample KS critical value at alpha = 0.001.
    fn ks_critical(n: usize, m: usize) -> f64 {
        let (n, m) = (n as f64, m as f64);
        1.949 * ((n + m) / (n * m)).sqrt()
    }

    // ---------- surface sampling ----------

    #[test]
    fn guide_table_search_equals_full_binary_search() {
        // Extreme area ratios, runs of zero-area triangles, a zero-area tail.
        let mut areas = Vec::new();
        for k in 0..2000 {
            areas.push(match k % 7 {
                0 => 0.0,
                1 => 1e-12,
                2 => 1e3,
                _ => (k as f64).sqrt() * 1e-3,
            });
        }
        areas.extend([0.0; 5]);
        let sampler = SurfaceSampler::new(&triangles_with_areas(&areas)).unwrap();
        let full = |x: f64| sampler.cum.partition_point(|&c| c <= x);
        let mut xs = vec![0.0, sampler.total, f64::MIN_POSITIVE];
        for &c in &sampler.cum {
            xs.extend([c, c.next_down().max(0.0), c.next_up().min(sampler.total)]);
        }
        let mut s = Stream::new(30, 0, 0);
        xs.extend((0..20_000).map(|_| s.next_f64() * sampler.total));
        for x in xs {
            assert_eq!(sampler.find(x), full(x), "x = {x}");
        }
    }

    #[test]
    fn triangle_hits_follow_areas() {
        // Areas over three orders of magnitude, with a degenerate triangle inside.
        let mut areas: Vec<f64> = (1..=20).map(|k| (k * k) as f64 * 1e-3).collect();
        areas.insert(7, 0.0);
        let sampler = SurfaceSampler::new(&triangles_with_areas(&areas)).unwrap();
        let total: f64 = areas.iter().sum();
        assert!((sampler.area() - total).abs() < 1e-12);
        let n = 200_000;
        let mut counts = vec![0u64; areas.len()];
        let mut naive = vec![0u64; areas.len()];
        let key = crate::stream::stream_key(1, object_id("areas"));
        for i in 0..n {
            let mut s = Stream::from_key(key, i);
            let [s0, s1] = s.unit_point::<2>();
            counts[sampler.sample(s0, s1).triangle] += 1;
            // A sampler that ignores areas: the test below must reject it.
            naive[(s.next_u32() as usize) % areas.len()] += 1;
        }
        assert_eq!(counts[7], 0, "a zero-area triangle was sampled");
        let keep: Vec<usize> = (0..areas.len()).filter(|&k| areas[k] > 0.0).collect();
        let expected: Vec<f64> = keep.iter().map(|&k| n as f64 * areas[k] / total).collect();
        let obs: Vec<u64> = keep.iter().map(|&k| counts[k]).collect();
        let crit = chi_square_critical(keep.len() - 1);
        let chi = chi_square(&obs, &expected);
        assert!(chi < crit, "chi2 {chi} >= {crit}");
        let obs_naive: Vec<u64> = keep.iter().map(|&k| naive[k]).collect();
        assert!(chi_square(&obs_naive, &expected) > crit);
    }

    /// Barycentric coordinates (along e2, along e3) of `p` in the triangle (v1; e2, e3).
    fn barycentric(
        p: &Point3<f64>,
        v1: &Point3<f64>,
        e2: &Vector3<f64>,
        e3: &Vector3<f64>,
    ) -> (f64, f64) {
        let d = p - v1;
        let (a, b, c) = (e2.dot(e2), e2.dot(e3), e3.dot(e3));
        let (x, y) = (d.dot(e2), d.dot(e3));
        let det = a * c - b * b;
        ((c * x - b * y) / det, (a * y - b * x) / det)
    }

    /// The cell (of 16 congruent ones, a 4x4 barycentric grid) holding (u, v).
    fn cell16(u: f64, v: f64) -> usize {
        let (fu, fv) = (4.0 * u, 4.0 * v);
        let (i, j) = (fu.floor().min(3.0) as usize, fv.floor().min(3.0) as usize);
        let upper = (fu - i as f64) + (fv - j as f64) > 1.0;
        (i * 4 + j) * 2 + usize::from(upper)
    }

    #[test]
    fn points_are_uniform_inside_a_triangle() {
        // An obtuse, scaled, tilted triangle.
        let mesh = TriMesh {
            vertices: vec![
                Point3::new(0.1, -0.2, 0.3),
                Point3::new(2.1, 0.3, -0.4),
                Point3::new(-0.4, 0.9, 0.8),
            ],
            triangles: vec![[0, 1, 2]],
        };
        let sampler = SurfaceSampler::new(&mesh).unwrap();
        let [v1, v2, v3] = mesh.corners(0);
        let (e2, e3) = (v2 - v1, v3 - v1);
        let n = 160_000;
        // 4x4 grid cells: 32 slots of which the in-triangle ones (i + j < 4 with
        // the right half) are the 16 congruent sub-triangles.
        let mut counts = vec![0u64; 32];
        let mut wrong = vec![0u64; 32];
        let mut s = Stream::new(5, object_id("triangle"), 0);
        for _ in 0..n {
            let [s0, s1] = s.unit_point::<2>();
            let p = sampler.sample(s0, s1);
            let (u, v) = barycentric(&p.point, &v1, &e2, &e3);
            assert!(
                u >= -1e-12 && v >= -1e-12 && u + v <= 1.0 + 1e-12,
                "({u}, {v})"
            );
            assert!((p.point - v1).dot(&p.normal).abs() < 1e-12, "off the plane");
            counts[cell16(u, v)] += 1;
            // Eq. 6.16 with r1 = s0 instead of sqrt(s0): must be rejected.
            let q = v1 + e2 * (s0 * s1) + e3 * (s0 * (1.0 - s1));
            let (u, v) = barycentric(&q, &v1, &e2, &e3);
            wrong[cell16(u, v)] += 1;
        }
        let inside: Vec<usize> = (0..32)
            .filter(|&c| {
                let (i, j, upper) = (c / 8, (c / 2) % 4, c % 2 == 1);
                i + j < 3 || (i + j == 3 && !upper)
            })
            .collect();
        assert_eq!(inside.len(), 16);
        let outside: u64 = (0..32)
            .filter(|c| !inside.contains(c))
            .map(|c| counts[c])
            .sum();
        assert_eq!(outside, 0);
        let expected = vec![n as f64 / 16.0; 16];
        let obs: Vec<u64> = inside.iter().map(|&c| counts[c]).collect();
        let chi = chi_square(&obs, &expected);
        assert!(chi < chi_square_critical(15), "chi2 {chi}");
        let obs_wrong: Vec<u64> = inside.iter().map(|&c| wrong[c]).collect();
        assert!(chi_square(&obs_wrong, &expected) > chi_square_critical(15));
        // The four midpoint sub-triangles: corners u > 1/2, v > 1/2, 1-u-v > 1/2, and the centre.
        let mut quad = [0u64; 4];
        let mut s = Stream::new(6, object_id("triangle"), 0);
        for _ in 0..40_000 {
            let [s0, s1] = s.unit_point::<2>();
            let (u, v) = barycentric(&sampler.sample(s0, s1).point, &v1, &e2, &e3);
            let k = if u > 0.5 {
                0
            } else if v > 0.5 {
                1
            } else if u + v < 0.5 {
                2
            } else {
                3
            };
            quad[k] += 1;
        }
        assert!(chi_square(&quad, &[10_000.0; 4]) < chi_square_critical(3));
    }

    #[test]
    fn samples_lie_on_the_sampled_triangle_with_outward_normals() {
        let mesh = icosphere(2);
        let sampler = SurfaceSampler::new(&mesh).unwrap();
        let mut s = Stream::new(8, 9, 10);
        for _ in 0..5_000 {
            let [s0, s1] = s.unit_point::<2>();
            let p = sampler.sample(s0, s1);
            let [a, b, c] = mesh.corners(p.triangle);
            let (u, v) = barycentric(&p.point, &a, &(b - a), &(c - a));
            assert!(u >= -1e-12 && v >= -1e-12 && u + v <= 1.0 + 1e-12);
            assert!((p.normal.norm() - 1.0).abs() < 1e-12);
            // Outward on a sphere about the origin.
            assert!(p.normal.dot(&p.point.coords) > 0.9);
        }
    }

    #[test]
    fn inputs_are_clamped_and_nan_goes_to_zero() {
        let sampler = SurfaceSampler::new(&unit_cube()).unwrap();
        assert_eq!(sampler.sample(-0.5, 7.0), sampler.sample(0.0, 1.0));
        assert_eq!(sampler.sample(f64::NAN, f64::NAN), sampler.sample(0.0, 0.0));
        assert_eq!(
            sampler.sample(f64::INFINITY, f64::NEG_INFINITY),
            sampler.sample(1.0, 0.0)
        );
        // s0 = 1 lands on the last triangle with positive area.
        let mut areas = vec![1.0, 2.0, 0.0];
        let sampler = SurfaceSampler::new(&triangles_with_areas(&areas)).unwrap();
        assert_eq!(sampler.sample(1.0, 0.5).triangle, 1);
        assert_eq!(sampler.sample(0.0, 0.5).triangle, 0);
        areas[0] = 0.0;
        let sampler = SurfaceSampler::new(&triangles_with_areas(&areas)).unwrap();
        assert_eq!(sampler.sample(0.0, 0.5).triangle, 1);
        // A triangle too small to change the running sum owns no interval, even at s0 = 1.
        let sampler = SurfaceSampler::new(&triangles_with_areas(&[1.0, 1e-20, 0.0])).unwrap();
        let end = sampler.sample(1.0, 0.5);
        assert_eq!(end.triangle, 0);
        assert!(end.point.iter().all(|c| c.is_finite()));
    }

    #[test]
    fn bad_meshes_are_errors() {
        assert_eq!(
            SurfaceSampler::new(&TriMesh::default()),
            Err(SampleError::NoTriangles)
        );
        let mut m = triangles_with_areas(&[1.0]);
        m.triangles.push([0, 1, 9]);
        assert_eq!(
            SurfaceSampler::new(&m),
            Err(SampleError::BadIndex {
                triangle: 1,
                vertex: 9,
                vertex_count: 3
            })
        );
        let flat = triangles_with_areas(&[0.0, 0.0]);
        assert!(matches!(
            SurfaceSampler::new(&flat),
            Err(SampleError::BadArea { .. })
        ));
        for bad in [f64::NAN, f64::INFINITY] {
            let mut m = unit_cube();
            m.vertices[3].x = bad;
            assert!(matches!(
                SurfaceSampler::new(&m),
                Err(SampleError::BadArea { .. })
            ));
        }
    }

    // ---------- constrained rotations ----------

    #[test]
    fn shoemake_images_of_z_follow_eq_6_24() {
        let mut s = Stream::new(1, 1, 1);
        for _ in 0..1000 {
            let [r1, r2, r3] = s.unit_point::<3>();
            let d = shoemake_rotation(r1, r2, r3) * Vector3::z();
            let rho = 2.0 * (r1 * (1.0 - r1)).sqrt();
            let ang = TAU * (r3 - r2);
            let want = Vector3::new(rho * ang.cos(), rho * ang.sin(), 1.0 - 2.0 * r1);
            assert!((d - want).norm() < 1e-12, "{d} vs {want}");
        }
    }

    #[test]
    fn rotation_from_z_maps_z_to_n() {
        let mut normals = vec![
            Vector3::z(),
            -Vector3::z(),
            Vector3::x(),
            Vector3::new(1e-9, 0.0, -1.0),
        ];
        let mut s = Stream::new(2, 2, 2);
        for _ in 0..200 {
            let [u, v] = s.unit_point::<2>();
            normals.push(sphere_direction(u, v) * 3.0);
        }
        for n in normals {
            let r = rotation_from_z(&n);
            assert!(
                (r * Vector3::z() - n.normalize()).norm() < 1e-15 * 8.0,
                "{n}"
            );
            assert!((r.quaternion().norm() - 1.0).abs() < 1e-15 * 4.0);
        }
        assert_eq!(
            rotation_from_z(&Vector3::zeros()),
            UnitQuaternion::identity()
        );
        assert_eq!(
            rotation_from_z(&Vector3::new(f64::NAN, 0.0, 1.0)),
            UnitQuaternion::identity()
        );
    }

    #[test]
    fn unconstrained_cone_is_plain_shoemake() {
        let mut s = Stream::new(3, 3, 3);
        for _ in 0..100 {
            let [a, b, c] = s.unit_point::<3>();
            let q = constrained_rotation(a, b, c, &Vector3::z(), -1.0);
            assert_eq!(q, shoemake_rotation(a, b, c));
        }
    }

    /// A uniform random rotation by normalising a 4D Gaussian: an independent reference for Shoemake.
    fn gaussian_rotation(s: &mut Stream) -> UnitQuaternion<f64> {
        let mut g = [0.0; 4];
        for pair in g.chunks_mut(2) {
            let (u1, u2) = (1.0 - s.next_f64(), s.next_f64());
            let r = (-2.0 * u1.ln()).sqrt();
            pair[0] = r * (TAU * u2).cos();
            pair[1] = r * (TAU * u2).sin();
        }
        UnitQuaternion::from_quaternion(Quaternion::new(g[0], g[1], g[2], g[3]))
    }

    /// (d . n, azimuth of d about n in a fixed frame, roll of the palm x axis about d).
    fn cone_stats(q: &UnitQuaternion<f64>, n: &Vector3<f64>) -> [f64; 3] {
        let helper = if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = helper.cross(n).normalize();
        let e2 = n.cross(&e1);
        let d = q * Vector3::z();
        let x = q * Vector3::x();
        let r = (n - d * n.dot(&d)).normalize();
        [
            d.dot(n),
            d.dot(&e2).atan2(d.dot(&e1)),
            r.cross(&x).dot(&d).atan2(r.dot(&x)),
        ]
    }

    /// `count` samples of `cone_stats` for rotations drawn by `draw`.
    fn stat_columns(
        count: usize,
        n: &Vector3<f64>,
        mut draw: impl FnMut() -> UnitQuaternion<f64>,
    ) -> [Vec<f64>; 3] {
        let mut cols: [Vec<f64>; 3] = Default::default();
        for _ in 0..count {
            for (col, v) in cols.iter_mut().zip(cone_stats(&draw(), n)) {
                col.push(v);
            }
        }
        cols
    }

    #[test]
    fn constrained_map_matches_rejection_sampling() {
        let count = 20_000;
        let mut dirs = Stream::new(4, 4, 0);
        let mut random_n = || {
            let [u, v] = dirs.unit_point::<2>();
            sphere_direction(u, v)
        };
        let configs = [
            (DEFAULT_TAU_G, Vector3::z()),
            (DEFAULT_TAU_G, -Vector3::z()),
            (DEFAULT_TAU_G, random_n()),
            (0.7, random_n()),
            (-1.0, random_n()),
        ];
        for (k, (tau, n)) in configs.into_iter().enumerate() {
            let mut map_s = Stream::new(10, k as u64, 0);
            let mapped = stat_columns(count, &n, || {
                let [a, b, c] = map_s.unit_point::<3>();
                constrained_rotation(a, b, c, &n, tau)
            });
            let mut rej_s = Stream::new(11, k as u64, 0);
            let rejected = stat_columns(count, &n, || {
                loop {
                    let q = gaussian_rotation(&mut rej_s);
                    if (q * Vector3::z()).dot(&n) >= tau {
                        return q;
                    }
                }
            });
            for (stat, (mut a, mut b)) in mapped.into_iter().zip(rejected).enumerate() {
                if stat == 0 {
                    assert!(a.iter().all(|&c| c >= tau - 1e-12));
                }
                let d = ks_statistic(&mut a, &mut b);
                assert!(
                    d < ks_critical(count, count),
                    "config {k} stat {stat}: D = {d}"
                );
            }
        }
    }

    #[test]
    fn ks_comparison_rejects_biased_cone_samplers() {
        let count = 20_000;
        let n = Vector3::new(0.3, -0.5, 0.8).normalize();
        let mut s = Stream::new(12, 0, 0);
        let mut rejected = stat_columns(count, &n, || {
            loop {
                let q = gaussian_rotation(&mut s);
                if (q * Vector3::z()).dot(&n) >= DEFAULT_TAU_G {
                    return q;
                }
            }
        });
        // Cone angle uniform instead of solid angle: wrong d . n.
        let mut s = Stream::new(13, 0, 0);
        let max_angle = DEFAULT_TAU_G.acos();
        let mut angle_uniform = stat_columns(count, &n, || {
            let [a, b, c] = s.unit_point::<3>();
            let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a * max_angle);
            let spin = |t: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), TAU * t);
            rotation_from_z(&n) * spin(b) * tilt * spin(c)
        });
        let d = ks_statistic(&mut angle_uniform[0], &mut rejected[0]);
        assert!(d > ks_critical(count, count), "D = {d}");
        // Right directions but the roll locked to the minimal rotation: wrong roll.
        let mut s = Stream::new(14, 0, 0);
        let mut roll_locked = stat_columns(count, &n, || {
            let [a, b, c] = s.unit_point::<3>();
            rotation_from_z(&(constrained_rotation(a, b, c, &n, DEFAULT_TAU_G) * Vector3::z()))
        });
        let d = ks_statistic(&mut roll_locked[0], &mut rejected[0]);
        assert!(
            d < ks_critical(count, count),
            "directions should agree: D = {d}"
        );
        let d = ks_statistic(&mut roll_locked[2], &mut rejected[2]);
        assert!(d > ks_critical(count, count), "D = {d}");
    }

    fn unit_coord() -> impl Strategy<Value = f64> {
        prop_oneof![Just(0.0), Just(1.0), 0.0..=1.0f64]
    }

    fn any_normal() -> impl Strategy<Value = Vector3<f64>> {
        prop_oneof![
            Just(Vector3::z()),
            Just(-Vector3::z()),
            (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| Vector3::new(x, y, z)),
        ]
        .prop_filter("non-zero", |n| n.norm() > 1e-6)
    }

    proptest! {
        #[test]
        fn approach_stays_in_the_cone(
            s in prop::array::uniform3(unit_coord()),
            n in any_normal(),
            tau in prop_oneof![Just(DEFAULT_TAU_G), Just(-1.0), Just(1.0), -1.0..=1.0f64],
        ) {
            let q = constrained_rotation(s[0], s[1], s[2], &n, tau);
            prop_assert!((q.quaternion().norm() - 1.0).abs() < 1e-12);
            let d = q * Vector3::z();
            prop_assert!(d.dot(&n.normalize()) >= tau - 1e-12, "d.n = {} < {tau}", d.dot(&n.normalize()));
        }
    }

    // ---------- pregrasp maps ----------

    fn cube_mapper() -> PregraspMapper {
        // Unit cube: centre of mass at its centre, max radius half the diagonal.
        PregraspMapper::new(&unit_cube(), Point3::new(0.5, 0.5, 0.5), 3f64.sqrt() / 2.0).unwrap()
    }

    fn on_unit_cube(p: &Point3<f64>) -> bool {
        let inside = p.iter().all(|&c| (-1e-12..=1.0 + 1e-12).contains(&c));
        let on_face = p
            .iter()
            .any(|&c| c.abs() < 1e-12 || (c - 1.0).abs() < 1e-12);
        inside && on_face
    }

    fn finite_pose(g: &Pregrasp) -> bool {
        g.pose.position.iter().all(|c| c.is_finite())
            && g.target.iter().all(|c| c.is_finite())
            && (g.pose.orientation.quaternion().norm() - 1.0).abs() < 1e-12
            && (0.0..=1.0).contains(&g.spread)
    }

    proptest! {
        #[test]
        fn unbiased_map_is_defined_and_aims_from_outside(x in prop::array::uniform6(unit_coord())) {
            let m = cube_mapper();
            let g = m.map(Parameterisation::Unbiased, &x);
            prop_assert!(finite_pose(&g));
            prop_assert_eq!(g.spread, x[0]);
            prop_assert!(on_unit_cube(&g.target), "{}", g.target);
            let sp = m.sampler().sample(x[1], x[2]);
            prop_assert_eq!(g.target, sp.point);
            let d = g.pose.approach();
            prop_assert!(d.dot(&(-sp.normal)) >= m.tau_g() - 1e-12);
            prop_assert!((g.target - g.pose.position - d * m.standoff()).norm() < 1e-12);
            let clearance = (g.pose.position - m.com()).norm() - m.max_radius();
            prop_assert!(clearance >= DEFAULT_CLEARANCE_M - 1e-9, "clearance {clearance}");
        }

        #[test]
        fn minimal_map_is_defined_and_backed_off(x in prop::array::uniform6(unit_coord())) {
            let m = cube_mapper();
            let g = m.map(Parameterisation::Minimal, &x);
            prop_assert!(finite_pose(&g));
            prop_assert_eq!(g.spread, x[5]);
            let off = g.target - m.com();
            prop_assert!(off.z == 0.0 && off.x.abs() <= m.max_radius() + 1e-12 && off.y.abs() <= m.max_radius() + 1e-12);
            prop_assert!((off.x - (2.0 * x[0] - 1.0) * m.max_radius()).abs() < 1e-12);
            // Backed off: the target lies `standoff` ahead of the palm along the approach.
            let d = g.pose.approach();
            let back = g.target - g.pose.position;
            prop_assert!((back - d * m.standoff()).norm() < 1e-12);
            let clearance = (g.pose.position - m.com()).norm() - m.max_radius();
            prop_assert!(clearance >= DEFAULT_CLEARANCE_M - 1e-9, "clearance {clearance}");
        }

        #[test]
        fn maps_never_panic_and_clamp(x in prop::array::uniform6(any::<f64>())) {
            let m = cube_mapper();
            let clamped = x.map(unit);
            for p in [Parameterisation::Unbiased, Parameterisation::Minimal] {
                let g = m.map(p, &x);
                prop_assert!(finite_pose(&g));
                prop_assert_eq!(g, m.map(p, &clamped));
            }
        }
    }

    #[test]
    fn minimal_euler_convention() {
        let m = cube_mapper();
        let approach = |roll: f64, pitch: f64, yaw: f64| {
            m.minimal(&[0.5, 0.5, roll, pitch, yaw, 0.0])
                .pose
                .approach()
        };
        // x = 0.5 is angle 0: the palm in its standard pose approaches along +z.
        assert!((approach(0.5, 0.5, 0.5) - Vector3::z()).norm() < 1e-12);
        // x = 0.75 is +pi/2: Rx(pi/2) z = -y, Ry(pi/2) z = +x; yaw applied last.
        assert!((approach(0.75, 0.5, 0.5) + Vector3::y()).norm() < 1e-12);
        assert!((approach(0.5, 0.75, 0.5) - Vector3::x()).norm() < 1e-12);
        assert!((approach(0.5, 0.75, 0.75) - Vector3::y()).norm() < 1e-12);
        let g = m.minimal(&[0.5, 0.5, 0.5, 0.5, 0.5, 0.25]);
        assert_eq!(g.target, m.com());
        assert!((g.pose.position - (m.com() - Vector3::z() * m.standoff())).norm() < 1e-12);
        assert_eq!(g.spread, 0.25);
    }

    #[test]
    fn maps_are_deterministic_bit_for_bit() {
        let m = cube_mapper();
        let m2 = m.clone();
        let key = crate::stream::stream_key(77, object_id("cube"));
        for i in 0..500 {
            let x = Stream::from_key(key, i).unit_point::<6>();
            let y = Stream::from_key(key, i).unit_point::<6>();
            for p in [Parameterisation::Unbiased, Parameterisation::Minimal] {
                let (a, b) = (m.map(p, &x), m2.map(p, &y));
                let bits = |g: &Pregrasp| {
                    let q = g.pose.orientation.quaternion();
                    [
                        g.pose.position.x,
                        g.pose.position.y,
                        g.pose.position.z,
                        q.w,
                        q.i,
                        q.j,
                        q.k,
                        g.spread,
                    ]
                    .map(f64::to_bits)
                };
                assert_eq!(bits(&a), bits(&b));
            }
        }
    }

    #[test]
    fn mapper_rejects_bad_parameters() {
        let s = SurfaceSampler::new(&unit_cube()).unwrap();
        let com = Point3::new(0.5, 0.5, 0.5);
        for r in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(PregraspMapper::from_sampler(s.clone(), com, r).is_err());
        }
        assert!(
            PregraspMapper::from_sampler(s.clone(), Point3::new(f64::NAN, 0.0, 0.0), 1.0).is_err()
        );
        let m = PregraspMapper::from_sampler(s.clone(), com, 1.0).unwrap();
        assert_eq!(m.standoff(), PregraspMapper::default_standoff(1.0));
        assert_eq!(m.tau_g(), DEFAULT_TAU_G);
        assert!(m.clone().with_standoff(-0.1).is_err());
        assert!(m.clone().with_standoff(f64::NAN).is_err());
        assert!(m.clone().with_tau_g(1.5).is_err());
        assert!(m.clone().with_tau_g(f64::NAN).is_err());
        let m = m.with_standoff(0.3).unwrap().with_tau_g(0.5).unwrap();
        assert_eq!((m.standoff(), m.tau_g()), (0.3, 0.5));
        assert!(UseMapper::new(s, Point3::new(0.0, f64::INFINITY, 0.0)).is_err());
    }

    #[test]
    fn parameterisation_names_in_config() {
        let names: Vec<String> = [Parameterisation::Unbiased, Parameterisation::Minimal]
            .iter()
            .map(|p| serde_json::to_string(p).unwrap())
            .collect();
        assert_eq!(names, ["\"unbiased\"", "\"minimal\""]);
    }

    // ---------- use locations ----------

    #[test]
    fn sphere_directions_are_uniform() {
        let mut s = Stream::new(20, 0, 0);
        let (n, bins) = (40_000, 20);
        let (mut zc, mut ac) = (vec![0u64; bins], vec![0u64; bins]);
        for _ in 0..n {
            let [u, v] = s.unit_point::<2>();
            let d = sphere_direction(u, v);
            assert!((d.norm() - 1.0).abs() < 1e-12);
            zc[(((d.z + 1.0) / 2.0 * bins as f64) as usize).min(bins - 1)] += 1;
            let az = d.y.atan2(d.x) + PI;
            ac[((az / TAU * bins as f64) as usize).min(bins - 1)] += 1;
        }
        let e = vec![n as f64 / bins as f64; bins];
        assert!(chi_square(&zc, &e) < chi_square_critical(bins - 1));
        assert!(chi_square(&ac, &e) < chi_square_critical(bins - 1));
    }

    #[test]
    fn dm_hits_a_sphere_along_the_ray() {
        let mesh = icosphere(3);
        let sampler = SurfaceSampler::new(&mesh).unwrap();
        let uses = UseMapper::new(sampler, Point3::origin()).unwrap();
        let mut s = Stream::new(21, 0, 0);
        for _ in 0..300 {
            let [u, v] = s.unit_point::<2>();
            let d = sphere_direction(u, v);
            let hit = uses.direction(u, v).unwrap();
            let [a, b, c] = mesh.corners(hit.triangle);
            let (bu, bv) = barycentric(&hit.point, &a, &(b - a), &(c - a));
            assert!(bu >= -1e-12 && bv >= -1e-12 && bu + bv <= 1.0 + 1e-12);
            assert!(
                (hit.point - a).dot(&hit.normal).abs() < 1e-12,
                "off the triangle plane"
            );
            let p = hit.point.coords;
            assert!(
                p.cross(&d).norm() < 1e-9 && p.dot(&d) > 0.0,
                "not on the ray"
            );
            // Between the icosphere's inradius (> 0.99 at level 3) and the sphere.
            assert!(p.norm() <= 1.0 + 1e-12 && p.norm() > 0.99);
            assert!(hit.normal.dot(&d) > 0.0, "the exit should face outward");
        }
    }

    /// Every crossing of the ray with the mesh, found independently of Moller-Trumbore:
    /// plane intersection, then an inside test by edge cross products. (distance, triangle).
    fn all_hits(mesh: &TriMesh, o: &Point3<f64>, d: &Vector3<f64>) -> Vec<(f64, usize)> {
        let mut hits = Vec::new();
        for t in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(t);
            let n = mesh.area_normal(t);
            let denom = n.dot(d);
            if denom.abs() < 1e-15 {
                continue;
            }
            let dist = n.dot(&(a - o)) / denom;
            let p = o + d * dist;
            let inside = [(a, b), (b, c), (c, a)]
                .iter()
                .all(|(x, y)| (y - x).cross(&(p - x)).dot(&n) >= -1e-12);
            if dist >= 0.0 && inside {
                hits.push((dist, t));
            }
        }
        hits
    }

    #[test]
    fn dm_takes_the_farthest_hit_on_a_concave_shape() {
        let mesh = hollow_cube();
        let uses = UseMapper::new(SurfaceSampler::new(&mesh).unwrap(), Point3::origin()).unwrap();
        let mut s = Stream::new(22, 0, 0);
        for _ in 0..500 {
            let [u, v] = s.unit_point::<2>();
            let d = sphere_direction(u, v);
            let hit = uses.direction(u, v).unwrap();
            // The outer box, where the ray leaves for good: p = d / |d|_inf.
            let want = d / d.amax();
            assert!(
                (hit.point.coords - want).norm() < 1e-9,
                "{} vs {want}",
                hit.point
            );
            assert!(hit.triangle < 12, "inner cavity triangle {}", hit.triangle);
            assert!(hit.normal.dot(&d) > 0.0);
            // The ray also crosses the cavity wall, nearer: DM must pick the farthest crossing.
            let hits = all_hits(&mesh, &Point3::origin(), &d);
            assert!(hits.iter().any(|&(_, t)| t >= 12), "no cavity crossing");
            let far = hits
                .iter()
                .map(|&(t, _)| t)
                .fold(f64::NEG_INFINITY, f64::max);
            assert!((hit.point.coords.norm() - far).abs() < 1e-9);
        }
    }

    #[test]
    fn dm_from_a_centre_outside_the_solid() {
        // A centre of mass outside the solid (as for a mug or a ring): rays may miss,
        // or cross the solid twice; DM keeps the far side.
        let mesh = icosphere(2);
        let com = Point3::new(0.0, 0.0, -3.0);
        let uses = UseMapper::new(SurfaceSampler::new(&mesh).unwrap(), com).unwrap();
        let mut s = Stream::new(23, 0, 0);
        let (mut hit_count, mut miss_count) = (0, 0);
        for _ in 0..400 {
            let [u, v] = s.unit_point::<2>();
            let d = sphere_direction(u, v);
            let hits = all_hits(&mesh, &com, &d);
            match uses.direction(u, v) {
                None => {
                    miss_count += 1;
                    assert!(hits.is_empty());
                }
                Some(hit) => {
                    hit_count += 1;
                    let far = hits
                        .iter()
                        .map(|&(t, _)| t)
                        .fold(f64::NEG_INFINITY, f64::max);
                    assert!(((hit.point - com).norm() - far).abs() < 1e-9);
                    // The far side of the sphere seen from below faces away from com.
                    assert!(hit.normal.dot(&d) > 0.0);
                }
            }
        }
        assert!(hit_count > 0 && miss_count > 0);
    }

    #[test]
    fn dm_misses_give_none() {
        let mesh = TriMesh {
            vertices: vec![
                Point3::new(-1.0, -1.0, 1.0),
                Point3::new(1.0, -1.0, 1.0),
                Point3::new(0.0, 1.0, 1.0),
            ],
            triangles: vec![[0, 1, 2]],
        };
        let uses = UseMapper::new(SurfaceSampler::new(&mesh).unwrap(), Point3::origin()).unwrap();
        // u = 1 is -z (away from the triangle), u = 0 is +z (through it).
        assert_eq!(uses.direction(1.0, 0.0), None);
        let hit = uses.direction(0.0, 0.3).unwrap();
        assert!((hit.point - Point3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
        assert_eq!(uses.direction(f64::NAN, f64::NAN), uses.direction(0.0, 0.0));
        // A triangle edge-on to the ray is no hit either.
        assert_eq!(
            uses.sampler()
                .farthest_hit(&Point3::new(0.0, 0.0, 1.0), &Vector3::x()),
            None
        );
    }

    #[test]
    fn uniform_use_is_the_surface_sampler() {
        let sampler = SurfaceSampler::new(&unit_cube()).unwrap();
        let uses = UseMapper::new(sampler.clone(), Point3::new(0.5, 0.5, 0.5)).unwrap();
        assert_eq!(uses.uniform(0.3, 0.9), sampler.sample(0.3, 0.9));
    }
}

//! Mesh-building primitives of the procedural objects: lofts through rings of
//! points closed by pole, flat or ridge caps, surfaces of revolution, 2-D
//! sections and revolution profiles.
//!
//! Winding convention: a loft's rings are counter-clockwise about the direction
//! in which the loft advances (right-hand rule), so the triangles come out
//! counter-clockwise seen from outside. Every generator below keeps to it; the
//! tests check the resulting signed volumes instead of flipping anything.

use std::ops::Range;

use nalgebra::{Point3, Vector3};

use crate::mesh::TriMesh;

/// A point of a 2-D section or profile.
pub(crate) type P2 = [f64; 2];

/// How a loft is closed at one of its two ends.
#[derive(Debug, Clone)]
pub(crate) enum Cap {
    /// A fan around the ring's vertex centroid (for planar rings that are
    /// star-shaped about their centroid).
    Flat,
    /// A fan to one apex: a cone tip off the ring's plane (any simple ring), or a
    /// point inside a planar ring that is star-shaped about it (a flat face).
    Pole(Point3<f64>),
    /// Zipped onto a polyline: ring vertex `i` is joined to `edge[map[i]]`.
    /// Consecutive ring vertices must map to the same or adjacent edge points;
    /// this closes a loft with a sharp edge (an axe's bit).
    Ridge {
        /// The edge polyline.
        edge: Vec<Point3<f64>>,
        /// For each ring vertex, the index of the edge point it joins.
        map: Vec<usize>,
    },
}

/// Vertex indices of a loft, for callers that need to find features again.
#[derive(Debug, Clone)]
pub(crate) struct Loft {
    /// Index of the first vertex of each ring; ring vertices are consecutive.
    pub ring_base: Vec<u32>,
    /// Vertices of the end cap (apex, centroid or edge points).
    pub end: Vec<u32>,
}

/// A procedural object as built: its mesh plus what the generator knows about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Built {
    /// The mesh, in metres, in the object frame.
    pub mesh: TriMesh,
    /// Triangle ranges of the closed shells; shells share no vertices.
    pub shells: Vec<Range<usize>>,
    /// Cutting edges as vertex chains (consecutive vertices joined by a mesh edge).
    pub cutting_edges: Vec<Vec<u32>>,
}

/// Accumulates closed shells into one mesh.
#[derive(Debug, Default)]
pub(crate) struct Builder {
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    shells: Vec<Range<usize>>,
    cutting_edges: Vec<Vec<u32>>,
}

impl Builder {
    /// An empty builder.
    pub fn new() -> Self {
        Self::default()
    }

    fn push(&mut self, p: Point3<f64>) -> Option<u32> {
        let i = u32::try_from(self.vertices.len()).ok()?;
        self.vertices.push(p);
        Some(i)
    }

    fn tri(&mut self, a: u32, b: u32, c: u32) {
        self.triangles.push([a, b, c]);
    }

    /// Records a cutting edge (a chain of vertex indices).
    pub fn cutting_edge(&mut self, chain: Vec<u32>) {
        self.cutting_edges.push(chain);
    }

    /// Adds one closed shell: quads between consecutive rings, closed by the caps.
    ///
    /// Returns `None` when the rings do not all have the same size (at least 3),
    /// or a ridge map does not fit its ring and edge.
    pub fn loft(&mut self, rings: &[Vec<Point3<f64>>], start: Cap, end: Cap) -> Option<Loft> {
        let n = rings.first()?.len();
        if n < 3 || rings.iter().any(|r| r.len() != n) {
            return None;
        }
        let first_triangle = self.triangles.len();
        let n32 = u32::try_from(n).ok()?;
        let mut ring_base = Vec::with_capacity(rings.len());
        for ring in rings {
            ring_base.push(u32::try_from(self.vertices.len()).ok()?);
            self.vertices.extend_from_slice(ring);
        }
        let next = |j: u32| (j + 1) % n32;
        for (&a, &b) in ring_base.iter().zip(ring_base.iter().skip(1)) {
            for j in 0..n32 {
                let (p, q, r, s) = (a + j, a + next(j), b + j, b + next(j));
                self.tri(p, q, r);
                self.tri(q, s, r);
            }
        }
        let first = *ring_base.first()?;
        let last = *ring_base.last()?;
        self.cap(rings.first()?, first, start, true)?;
        let end = self.cap(rings.last()?, last, end, false)?;
        self.shells.push(first_triangle..self.triangles.len());
        Some(Loft { ring_base, end })
    }

    fn cap(
        &mut self,
        ring: &[Point3<f64>],
        base: u32,
        cap: Cap,
        at_start: bool,
    ) -> Option<Vec<u32>> {
        let n32 = u32::try_from(ring.len()).ok()?;
        let next = |j: u32| (j + 1) % n32;
        match cap {
            Cap::Flat | Cap::Pole(_) => {
                let apex = match cap {
                    Cap::Pole(p) => p,
                    _ => centroid(ring)?,
                };
                let v = self.push(apex)?;
                for j in 0..n32 {
                    if at_start {
                        self.tri(v, base + next(j), base + j);
                    } else {
                        self.tri(base + j, base + next(j), v);
                    }
                }
                Some(vec![v])
            }
            Cap::Ridge { edge, map } => {
                if map.len() != ring.len() || map.iter().any(|&m| m >= edge.len()) {
                    return None;
                }
                let mut e = Vec::with_capacity(edge.len());
                for p in edge {
                    e.push(self.push(p)?);
                }
                let ev = |j: u32| -> Option<u32> { e.get(*map.get(j as usize)?).copied() };
                for j in 0..n32 {
                    let (ej, ek) = (ev(j)?, ev(next(j))?);
                    let (pj, pk) = (base + j, base + next(j));
                    if at_start {
                        if ej != ek {
                            self.tri(ej, ek, pj);
                        }
                        self.tri(ek, pk, pj);
                    } else {
                        self.tri(pj, pk, ej);
                        if ej != ek {
                            self.tri(pk, ek, ej);
                        }
                    }
                }
                Some(e)
            }
        }
    }

    /// Adds a closed surface of revolution about the x axis.
    ///
    /// `profile` lists `(x, r)` points; an end with `r == 0` closes with a pole,
    /// any other end with a flat disc. Interior points must have `r > 0`. The
    /// profile must keep the solid on its right in the `(x, r)` plane, i.e. run
    /// clockwise around it with x to the right and r up (a solid cylinder: out
    /// along the bottom, along the side toward +x, in across the top; a cup: out,
    /// up the outer wall, over the rim, down the inner wall). Ring vertex `j`
    /// sits at angle `phase + 2 pi j / n` from +y toward +z.
    pub fn revolve(&mut self, profile: &[P2], n: usize, phase: f64) -> Option<Loft> {
        let (&first, &last) = (profile.first()?, profile.last()?);
        let on_axis = |p: P2| p[1] <= 0.0;
        let lo = usize::from(on_axis(first));
        let hi = profile.len().checked_sub(usize::from(on_axis(last)))?;
        let body = profile.get(lo..hi)?;
        if body.iter().any(|p| p[1] <= 0.0) {
            return None;
        }
        let rings: Vec<Vec<Point3<f64>>> = body
            .iter()
            .map(|&[x, r]| {
                (0..n)
                    .map(|j| {
                        let t = phase + std::f64::consts::TAU * j as f64 / n as f64;
                        Point3::new(x, r * t.cos(), r * t.sin())
                    })
                    .collect()
            })
            .collect();
        let cap = |p: P2, pole: bool| {
            if pole {
                Cap::Pole(Point3::new(p[0], 0.0, 0.0))
            } else {
                Cap::Flat
            }
        };
        self.loft(&rings, cap(first, on_axis(first)), cap(last, on_axis(last)))
    }

    /// Finishes the mesh, translated so that its bounding box is centred at the origin.
    pub fn finish(self) -> Option<Built> {
        let mut mesh = TriMesh {
            vertices: self.vertices,
            triangles: self.triangles,
        };
        let (lo, hi) = mesh.bbox()?;
        let c = nalgebra::center(&lo, &hi).coords;
        for v in &mut mesh.vertices {
            *v -= c;
        }
        Some(Built {
            mesh,
            shells: self.shells,
            cutting_edges: self.cutting_edges,
        })
    }
}

/// The vertex centroid of a ring.
fn centroid(ring: &[Point3<f64>]) -> Option<Point3<f64>> {
    if ring.is_empty() {
        return None;
    }
    let sum = ring.iter().fold(Vector3::zeros(), |s, p| s + p.coords);
    Some(Point3::from(sum / ring.len() as f64))
}

/// Maps a 2-D ring into 3-D: `(u, v)` goes to `origin + u eu + v ev`.
///
/// A ring counter-clockwise in `(u, v)` is counter-clockwise about `eu x ev`.
pub(crate) fn place(
    ring: &[P2],
    origin: Point3<f64>,
    eu: Vector3<f64>,
    ev: Vector3<f64>,
) -> Vec<Point3<f64>> {
    ring.iter()
        .map(|&[u, v]| origin + eu * u + ev * v)
        .collect()
}

/// A ring in a plane `x = const`: `(u, v)` goes to `(x, yc + u, zc + v)`.
pub(crate) fn ring_x(ring: &[P2], x: f64, yc: f64, zc: f64) -> Vec<Point3<f64>> {
    place(ring, Point3::new(x, yc, zc), Vector3::y(), Vector3::z())
}

/// An ellipse with half-axes `a` (along u) and `b` (along v), `n` points, counter-clockwise.
pub(crate) fn ellipse(a: f64, b: f64, n: usize) -> Vec<P2> {
    (0..n)
        .map(|j| {
            let t = std::f64::consts::TAU * j as f64 / n as f64;
            [a * t.cos(), b * t.sin()]
        })
        .collect()
}

/// A rounded rectangle centred at the origin, counter-clockwise.
///
/// Half-extents `a` (u) and `b` (v), corner radius `rc` (clamped into
/// `[0.05, 0.95] * min(a, b)` so that no side or arc collapses). Sides have
/// `su` (along u) and `sv` (along v) segments, corners `sc` segments; the ring
/// starts at `(-(a - rc), -b)` and has `2 su + 2 sv + 4 sc` points whatever the
/// dimensions, so rings of different sizes can be lofted.
pub(crate) fn rounded_rect(a: f64, b: f64, rc: f64, su: usize, sv: usize, sc: usize) -> Vec<P2> {
    let m = a.min(b);
    let rc = rc.clamp(0.05 * m, 0.95 * m);
    let (ia, ib) = (a - rc, b - rc);
    let mut out = Vec::with_capacity(2 * su + 2 * sv + 4 * sc);
    // (side start, side end, arc centre, arc start angle, segments along the side)
    let quarters = [
        ([-ia, -b], [ia, -b], [ia, -ib], -0.5, su),
        ([a, -ib], [a, ib], [ia, ib], 0.0, sv),
        ([ia, b], [-ia, b], [-ia, ib], 0.5, su),
        ([-a, ib], [-a, -ib], [-ia, -ib], 1.0, sv),
    ];
    for (s, e, c, a0, segs) in quarters {
        for k in 0..segs {
            let t = k as f64 / segs as f64;
            out.push([lerp(s[0], e[0], t), lerp(s[1], e[1], t)]);
        }
        for k in 0..sc {
            let ang = std::f64::consts::PI * (a0 + 0.5 * k as f64 / sc as f64);
            out.push([c[0] + rc * ang.cos(), c[1] + rc * ang.sin()]);
        }
    }
    out
}

/// A closed polygon with side `i` (from corner `i` to corner `i + 1`) cut into
/// `segs[i]` equal segments; starts at corner 0.
pub(crate) fn subdivided_polygon(corners: &[P2], segs: &[usize]) -> Vec<P2> {
    let mut out = Vec::new();
    for (i, (&s, &k)) in corners.iter().zip(segs).enumerate() {
        let e = corners.get((i + 1) % corners.len()).copied().unwrap_or(s);
        for m in 0..k {
            let t = m as f64 / k as f64;
            out.push([lerp(s[0], e[0], t), lerp(s[1], e[1], t)]);
        }
    }
    out
}

/// Linear interpolation.
pub(crate) fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

/// Cubic smoothstep of `t` clamped to `[0, 1]`.
pub(crate) fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Builds a 2-D revolution profile `(x, r)` from lines and arcs.
#[derive(Debug, Clone, Default)]
pub(crate) struct Profile {
    /// The points so far.
    pub pts: Vec<P2>,
}

impl Profile {
    /// A profile starting at `p`.
    pub fn start(p: P2) -> Self {
        Self { pts: vec![p] }
    }

    fn last(&self) -> P2 {
        self.pts.last().copied().unwrap_or([0.0, 0.0])
    }

    /// A straight line to `p` in `n` segments.
    pub fn line(mut self, p: P2, n: usize) -> Self {
        let s = self.last();
        for k in 1..=n.max(1) {
            let t = k as f64 / n.max(1) as f64;
            self.pts.push([lerp(s[0], p[0], t), lerp(s[1], p[1], t)]);
        }
        self
    }

    /// A circular arc about centre `c` with radius `rad` from angle `a0` to `a1`
    /// (radians, from +x toward +r) in `n` segments; the start point is skipped
    /// when it coincides with the current end.
    pub fn arc(mut self, c: P2, rad: f64, a0: f64, a1: f64, n: usize) -> Self {
        let n = n.max(1);
        for k in 0..=n {
            let a = lerp(a0, a1, k as f64 / n as f64);
            let p = [c[0] + rad * a.cos(), c[1] + rad * a.sin()];
            let l = self.last();
            if k == 0 && (p[0] - l[0]).hypot(p[1] - l[1]) < 1e-9 {
                continue;
            }
            self.pts.push(p);
        }
        self
    }

    /// Samples `r = f(x)` at `n` evenly spaced `x` after the current end, up to `x1`.
    pub fn curve(mut self, x1: f64, n: usize, f: impl Fn(f64) -> f64) -> Self {
        let x0 = self.last()[0];
        for k in 1..=n.max(1) {
            let x = lerp(x0, x1, k as f64 / n.max(1) as f64);
            self.pts.push([x, f(x)]);
        }
        self
    }

    /// Appends points given explicitly.
    pub fn points(mut self, pts: impl IntoIterator<Item = P2>) -> Self {
        self.pts.extend(pts);
        self
    }

    /// Scales every coordinate.
    pub fn scaled(mut self, s: f64) -> Self {
        for p in &mut self.pts {
            p[0] *= s;
            p[1] *= s;
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Twice the signed area of a 2-D polygon (positive when counter-clockwise).
    fn signed_area2(ring: &[P2]) -> f64 {
        let n = ring.len();
        (0..n)
            .map(|i| {
                let (p, q) = (ring[i], ring[(i + 1) % n]);
                p[0] * q[1] - q[0] * p[1]
            })
            .sum()
    }

    fn volume(mesh: &TriMesh) -> f64 {
        (0..mesh.triangles.len())
            .map(|t| {
                let [a, b, c] = mesh.corners(t);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    fn closed_and_consistent(mesh: &TriMesh) -> bool {
        let mut directed = std::collections::HashMap::new();
        for t in &mesh.triangles {
            for k in 0..3 {
                *directed.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        directed
            .iter()
            .all(|(&(a, b), &c)| c == 1 && directed.get(&(b, a)) == Some(&1))
    }

    #[test]
    fn box_loft_has_the_box_volume_and_is_closed() {
        let ring = subdivided_polygon(
            &[[-1.0, -2.0], [1.0, -2.0], [1.0, 2.0], [-1.0, 2.0]],
            &[2, 3, 2, 3],
        );
        assert!(signed_area2(&ring) > 0.0);
        let rings: Vec<_> = [0.0, 1.0, 3.0]
            .iter()
            .map(|&x| ring_x(&ring, x, 0.0, 0.0))
            .collect();
        let mut b = Builder::new();
        b.loft(&rings, Cap::Flat, Cap::Flat).unwrap();
        let built = b.finish().unwrap();
        assert!(closed_and_consistent(&built.mesh));
        assert!((volume(&built.mesh) - 24.0).abs() < 1e-12);
        let (lo, hi) = built.mesh.bbox().unwrap();
        assert!((lo + hi.coords).coords.norm() < 1e-12);
    }

    #[test]
    fn revolved_sphere_approaches_the_sphere_volume() {
        let p = Profile::start([-1.0, 0.0]).arc([0.0, 0.0], 1.0, std::f64::consts::PI, 0.0, 64);
        let mut b = Builder::new();
        b.revolve(&p.pts, 128, 0.0).unwrap();
        let built = b.finish().unwrap();
        assert!(closed_and_consistent(&built.mesh));
        let v = volume(&built.mesh);
        let exact = 4.0 / 3.0 * std::f64::consts::PI;
        assert!(v > 0.99 * exact && v < exact, "{v}");
    }

    #[test]
    fn inverted_profile_gives_negative_volume() {
        // The winding is by construction, not repaired: a profile traversed
        // the wrong way must show up as an inside-out shell.
        let p = Profile::start([1.0, 0.0]).arc([0.0, 0.0], 1.0, 0.0, std::f64::consts::PI, 32);
        let mut b = Builder::new();
        b.revolve(&p.pts, 32, 0.0).unwrap();
        assert!(volume(&b.finish().unwrap().mesh) < 0.0);
    }

    #[test]
    fn ridge_cap_closes_a_wedge() {
        // A square prism along +x whose end is zipped onto a vertical edge.
        let ring = vec![[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
        let rings: Vec<_> = [0.0, 1.0]
            .iter()
            .map(|&x| ring_x(&ring, x, 0.0, 0.0))
            .collect();
        let edge = vec![Point3::new(2.0, 0.0, -1.0), Point3::new(2.0, 0.0, 1.0)];
        let mut b = Builder::new();
        b.loft(
            &rings,
            Cap::Flat,
            Cap::Ridge {
                edge,
                map: vec![0, 0, 1, 1],
            },
        )
        .unwrap();
        let built = b.finish().unwrap();
        assert!(closed_and_consistent(&built.mesh));
        // 2 x 2 x 1 prism plus a wedge of cross-section area 2 and height 2.
        assert!((volume(&built.mesh) - 6.0).abs() < 1e-12);
    }

    #[test]
    fn mismatched_rings_are_refused() {
        let mut b = Builder::new();
        let r3 = ring_x(&ellipse(1.0, 1.0, 3), 0.0, 0.0, 0.0);
        let r4 = ring_x(&ellipse(1.0, 1.0, 4), 1.0, 0.0, 0.0);
        assert!(b.loft(&[r3.clone(), r4], Cap::Flat, Cap::Flat).is_none());
        let bad = Cap::Ridge {
            edge: vec![Point3::origin()],
            map: vec![0, 1, 0],
        };
        assert!(b.loft(&[r3.clone(), r3], Cap::Flat, bad).is_none());
    }

    #[test]
    fn rounded_rect_has_a_fixed_count_and_is_ccw() {
        for (a, b, rc) in [(1.0, 0.5, 0.2), (0.01, 0.001, 0.0), (3.0, 3.0, 9.0)] {
            let r = rounded_rect(a, b, rc, 3, 2, 4);
            assert_eq!(r.len(), 2 * 3 + 2 * 2 + 4 * 4);
            assert!(signed_area2(&r) > 0.0);
            assert!(
                r.iter()
                    .all(|p| p[0].abs() <= a + 1e-15 && p[1].abs() <= b + 1e-15)
            );
        }
    }
}

//! Mesh-building primitives of the procedural objects: lofts through rings of
//! points closed by pole, flat or ridge caps, surfaces of revolution, 2-D
//! sections and revolution profiles, and the fusion of two parts that touch
//! over a planar (or cylindrical) patch into one surface.
//!
//! Winding convention: a loft's rings are counter-clockwise about the direction
//! in which the loft advances (right-hand rule), so the triangles come out
//! counter-clockwise seen from outside. Every generator below keeps to it; the
//! tests check the resulting signed volumes instead of flipping anything.

use std::ops::Range;

use nalgebra::{Point3, Vector3};

use super::planar;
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
    /// All triangles of the loft.
    pub triangles: Range<usize>,
    /// Triangles of the start cap.
    pub start_cap: Range<usize>,
    /// Triangles of the end cap.
    pub end_cap: Range<usize>,
}

/// A developable surface patch with 2-D coordinates, where two parts are fused.
///
/// Counter-clockwise in the chart means counter-clockwise about the chart's
/// normal; a triangle facing the other way is clockwise.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Chart {
    /// The plane through `origin` with coordinates along `e1` and `e2`; its normal is `e1 x e2`.
    Plane {
        /// A point of the plane.
        origin: Point3<f64>,
        /// First coordinate axis (unit).
        e1: Vector3<f64>,
        /// Second coordinate axis (unit).
        e2: Vector3<f64>,
    },
    /// The cylinder of radius `r` about the x axis, unrolled to `(r theta, x)`
    /// with `theta` from +y toward +z (kept within `(-pi, pi)`); its normal points outward.
    CylinderX {
        /// The radius (m).
        r: f64,
    },
}

impl Chart {
    fn coords(&self, p: &Point3<f64>) -> P2 {
        match *self {
            Self::Plane { origin, e1, e2 } => {
                let d = p - origin;
                [d.dot(&e1), d.dot(&e2)]
            }
            Self::CylinderX { r } => [r * p.z.atan2(p.y), p.x],
        }
    }
}

/// A procedural object as built: its mesh plus what the generator knows about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Built {
    /// The mesh, in metres, in the object frame.
    pub mesh: TriMesh,
    /// Triangle ranges of the closed shells (the connected components); shells share no vertices.
    pub shells: Vec<Range<usize>>,
    /// Cutting edges as vertex chains (consecutive vertices joined by a mesh edge).
    pub cutting_edges: Vec<Vec<u32>>,
}

/// Accumulates closed shells into one mesh.
///
/// Fusing parts removes triangles lazily (they are only marked), so that the
/// triangle ranges of every loft stay valid until [`Builder::finish`].
#[derive(Debug, Default)]
pub(crate) struct Builder {
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    removed: Vec<bool>,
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
        let cap0 = self.triangles.len();
        self.cap(rings.first()?, first, start, true)?;
        let cap1 = self.triangles.len();
        let end = self.cap(rings.last()?, last, end, false)?;
        Some(Loft {
            ring_base,
            end,
            triangles: first_triangle..self.triangles.len(),
            start_cap: cap0..cap1,
            end_cap: cap1..self.triangles.len(),
        })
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

    /// The triangles of `tris` whose three corners all satisfy `keep`.
    pub fn select(&self, tris: Range<usize>, keep: impl Fn(&Point3<f64>) -> bool) -> Vec<usize> {
        tris.filter(|&t| {
            self.removed.get(t) != Some(&true)
                && self.triangles.get(t).is_some_and(|tri| {
                    tri.iter()
                        .all(|&v| self.vertices.get(v as usize).is_some_and(&keep))
                })
        })
        .collect()
    }

    /// The outward area normal (twice the area) of triangle `t`.
    pub fn area_normal(&self, t: usize) -> Option<Vector3<f64>> {
        let [a, b, c] = self.corners(t)?;
        Some((b - a).cross(&(c - a)))
    }

    fn corners(&self, t: usize) -> Option<[Point3<f64>; 3]> {
        let tri = self.triangles.get(t)?;
        let p = |k: usize| self.vertices.get(*tri.get(k)? as usize).copied();
        Some([p(0)?, p(1)?, p(2)?])
    }

    /// Fuses two parts that touch over a patch of `chart`: `a` are triangles of
    /// one part facing along the chart's normal (counter-clockwise in the
    /// chart), `b` triangles of the other part facing back at it; each set must
    /// be a disc. Both sets are replaced by a triangulation of the surface of
    /// the union there: `a`'s region outside `b`'s facing forward, `b`'s region
    /// outside `a`'s facing back; the contact region itself, inside the union,
    /// gets no faces.
    ///
    /// Where the boundaries cross, the crossing points are new vertices shared
    /// by both boundaries, and the triangles of the walls beside the split
    /// boundary edges are split at them. The two regions' boundaries must be in
    /// general position: `None` if a vertex of one lies within a micrometre of
    /// the other's boundary, if they do not overlap, or if a set is no disc.
    /// Volume is conserved exactly: the removed faces of the contact region came
    /// in coincident opposite pairs.
    pub fn fuse(&mut self, chart: &Chart, a: &[usize], b: &[usize]) -> Option<()> {
        const TOL: f64 = 1e-6;
        self.removed.resize(self.triangles.len(), false);
        if a.iter()
            .chain(b)
            .any(|&t| self.removed.get(t) != Some(&false))
        {
            return None;
        }
        let loop_a = self.boundary_loop(a)?;
        let loop_b = self.boundary_loop(b)?;
        if loop_a.iter().any(|v| loop_b.contains(v)) {
            return None;
        }
        // Local ids: loop_a, then loop_b, then the crossings.
        let mut ids: Vec<u32> = loop_a.iter().chain(&loop_b).copied().collect();
        let mut pts: Vec<P2> = ids
            .iter()
            .map(|&v| Some(chart.coords(self.vertices.get(v as usize)?)))
            .collect::<Option<_>>()?;
        let na = loop_a.len();
        let p: Vec<usize> = (0..na).collect();
        let mut q: Vec<usize> = (na..ids.len()).collect();
        if planar::signed_area(&p, &pts)? <= 0.0 || planar::signed_area(&q, &pts)? >= 0.0 {
            return None;
        }
        // `b` faces back: its loop runs clockwise in the chart.
        q.reverse();
        let crossings = planar::crossings(&p, &q, &pts, TOL)?;
        let first_crossing = ids.len();
        let mut on_p: Vec<Vec<(f64, usize)>> = vec![Vec::new(); p.len()];
        let mut on_q: Vec<Vec<(f64, usize)>> = vec![Vec::new(); q.len()];
        for x in &crossings {
            let (pa, pb) = (*p.get(x.i)?, *p.get((x.i + 1) % p.len())?);
            let (a2, b2) = (*pts.get(pa)?, *pts.get(pb)?);
            pts.push([a2[0] + x.s * (b2[0] - a2[0]), a2[1] + x.s * (b2[1] - a2[1])]);
            let (a3, b3) = (
                *self.vertices.get(*ids.get(pa)? as usize)?,
                *self.vertices.get(*ids.get(pb)? as usize)?,
            );
            ids.push(self.push(a3 + (b3 - a3) * x.s)?);
            let local = pts.len() - 1;
            on_p.get_mut(x.i)?.push((x.s, local));
            on_q.get_mut(x.j)?.push((x.t, local));
        }
        let mut excluded: Vec<usize> = a.iter().chain(b).copied().collect();
        excluded.sort_unstable();
        let p2 = self.splice(&p, &mut on_p, &ids, &excluded)?;
        let q2 = self.splice(&q, &mut on_q, &ids, &excluded)?;
        let is_crossing = |v: usize| v >= first_crossing;
        // (loops facing along the normal, loops facing back); a loop with a hole
        // is already bridged.
        let (forward, backward) = if crossings.is_empty() {
            let inside = |poly: &[usize], other: &[usize]| -> Option<bool> {
                let mut all = true;
                for &v in poly {
                    all &= planar::contains(other, &pts, *pts.get(v)?)?;
                }
                Some(all)
            };
            if inside(&q2, &p2)? {
                (vec![planar::bridged(&p2, &q2, &pts)?], Vec::new())
            } else if inside(&p2, &q2)? {
                (Vec::new(), vec![planar::bridged(&q2, &p2, &pts)?])
            } else {
                return None;
            }
        } else {
            (
                planar::difference_loops(&p2, &q2, &is_crossing, &pts)?,
                planar::difference_loops(&q2, &p2, &is_crossing, &pts)?,
            )
        };
        let mut new = Vec::new();
        for (loops, flip) in [(forward, false), (backward, true)] {
            for l in loops {
                let mut tris = planar::triangulate(&l, &pts)?;
                planar::make_delaunay(&mut tris, &pts)?;
                for [i, j, k] in tris {
                    let (vi, vj, vk) = (*ids.get(i)?, *ids.get(j)?, *ids.get(k)?);
                    new.push(if flip { [vk, vj, vi] } else { [vi, vj, vk] });
                }
            }
        }
        for &t in &excluded {
            *self.removed.get_mut(t)? = true;
        }
        self.triangles.extend(new);
        self.removed.resize(self.triangles.len(), false);
        Some(())
    }

    /// The boundary of a disc of triangles as one loop of vertices, in the
    /// direction of the triangles' own edges.
    fn boundary_loop(&self, tris: &[usize]) -> Option<Vec<u32>> {
        let mut directed = std::collections::HashSet::new();
        for &t in tris {
            let tri = self.triangles.get(t)?;
            for k in 0..3 {
                directed.insert((tri[k], tri[(k + 1) % 3]));
            }
        }
        let mut next = std::collections::HashMap::new();
        for &(u, v) in &directed {
            if !directed.contains(&(v, u)) && next.insert(u, v).is_some() {
                return None;
            }
        }
        let start = *next.keys().min()?;
        let mut out = vec![start];
        let mut cur = *next.get(&start)?;
        while cur != start {
            if out.len() > next.len() {
                return None;
            }
            out.push(cur);
            cur = *next.get(&cur)?;
        }
        // One loop only: the set is a disc.
        (out.len() == next.len()).then_some(out)
    }

    /// Inserts the crossings on each edge of `poly` (local ids) into it, and
    /// splits the mesh triangle outside `excluded` on the other side of that
    /// edge at the same points.
    fn splice(
        &mut self,
        poly: &[usize],
        on: &mut [Vec<(f64, usize)>],
        ids: &[u32],
        excluded: &[usize],
    ) -> Option<Vec<usize>> {
        let mut out = Vec::with_capacity(poly.len() + on.iter().map(Vec::len).sum::<usize>());
        for (k, &v) in poly.iter().enumerate() {
            out.push(v);
            let xs = on.get_mut(k)?;
            if xs.is_empty() {
                continue;
            }
            xs.sort_by(|a, b| a.0.total_cmp(&b.0));
            let w = *poly.get((k + 1) % poly.len())?;
            let chain: Vec<u32> = std::iter::once(v)
                .chain(xs.iter().map(|&(_, c)| c))
                .chain(std::iter::once(w))
                .map(|l| ids.get(l).copied())
                .collect::<Option<_>>()?;
            self.split_edge(&chain, excluded)?;
            out.extend(xs.iter().map(|&(_, c)| c));
        }
        Some(out)
    }

    /// Splits the one live triangle outside `excluded` that has the edge from
    /// `chain[0]` to the last of `chain` (either direction) into a fan through
    /// the chain's inner vertices, which lie on that edge.
    fn split_edge(&mut self, chain: &[u32], excluded: &[usize]) -> Option<()> {
        let (&m, &n) = (chain.first()?, chain.last()?);
        let mut found = None;
        for (t, tri) in self.triangles.iter().enumerate() {
            if self.removed.get(t) == Some(&true) || excluded.binary_search(&t).is_ok() {
                continue;
            }
            for k in 0..3 {
                let (u, v, w) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
                if (u, v) == (m, n) || (u, v) == (n, m) {
                    if found.is_some() {
                        return None;
                    }
                    found = Some((t, u == m, w));
                }
            }
        }
        let (t, forward, w) = found?;
        let ordered: Vec<u32> = if forward {
            chain.to_vec()
        } else {
            chain.iter().rev().copied().collect()
        };
        let mut pieces = ordered.windows(2).map(|e| [e[0], e[1], w]);
        *self.triangles.get_mut(t)? = pieces.next()?;
        self.triangles.extend(pieces);
        self.removed.resize(self.triangles.len(), false);
        Some(())
    }

    /// Finishes the mesh: drops removed triangles and the vertices only they
    /// used, orders the triangles by connected shell (first appearance first,
    /// stable within a shell) and translates the mesh so that its bounding box
    /// is centred at the origin. `None` if a cutting edge lost a vertex.
    pub fn finish(self) -> Option<Built> {
        let live: Vec<[u32; 3]> = self
            .triangles
            .iter()
            .enumerate()
            .filter(|&(t, _)| self.removed.get(t) != Some(&true))
            .map(|(_, tri)| *tri)
            .collect();
        let nv = self.vertices.len();
        let mut remap = vec![u32::MAX; nv];
        for &v in live.iter().flatten() {
            *remap.get_mut(v as usize)? = 0;
        }
        let mut vertices = Vec::with_capacity(nv);
        for (old, r) in remap.iter_mut().enumerate() {
            if *r == 0 {
                *r = u32::try_from(vertices.len()).ok()?;
                vertices.push(*self.vertices.get(old)?);
            }
        }
        let at = |v: u32| remap.get(v as usize).copied().filter(|&r| r != u32::MAX);
        let tris: Vec<[u32; 3]> = live
            .iter()
            .map(|t| Some([at(t[0])?, at(t[1])?, at(t[2])?]))
            .collect::<Option<_>>()?;
        let cutting_edges: Vec<Vec<u32>> = self
            .cutting_edges
            .iter()
            .map(|c| c.iter().map(|&v| at(v)).collect::<Option<_>>())
            .collect::<Option<_>>()?;
        let (triangles, shells) = by_shell(tris, vertices.len());
        let mut mesh = TriMesh {
            vertices,
            triangles,
        };
        let (lo, hi) = mesh.bbox()?;
        let c = nalgebra::center(&lo, &hi).coords;
        for v in &mut mesh.vertices {
            *v -= c;
        }
        Some(Built {
            mesh,
            shells,
            cutting_edges,
        })
    }
}

/// Groups triangles by connected component (through shared vertices), in
/// order of first appearance, keeping their order within a component.
fn by_shell(tris: Vec<[u32; 3]>, nv: usize) -> (Vec<[u32; 3]>, Vec<Range<usize>>) {
    let mut parent: Vec<usize> = (0..nv).collect();
    fn root(parent: &mut [usize], mut v: usize) -> usize {
        while parent[v] != v {
            parent[v] = parent[parent[v]];
            v = parent[v];
        }
        v
    }
    for t in &tris {
        let r0 = root(&mut parent, t[0] as usize);
        for &v in &t[1..] {
            let r = root(&mut parent, v as usize);
            parent[r] = r0;
        }
    }
    let mut component_of_root = std::collections::HashMap::new();
    let labels: Vec<usize> = tris
        .iter()
        .map(|t| {
            let r = root(&mut parent, t[0] as usize);
            let next = component_of_root.len();
            *component_of_root.entry(r).or_insert(next)
        })
        .collect();
    let count = component_of_root.len();
    let mut order: Vec<usize> = (0..tris.len()).collect();
    order.sort_by_key(|&t| labels[t]);
    let mut shells = Vec::with_capacity(count);
    let mut start = 0;
    for c in 0..count {
        let len = labels.iter().filter(|&&l| l == c).count();
        shells.push(start..start + len);
        start += len;
    }
    (order.into_iter().map(|t| tris[t]).collect(), shells)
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

//! Planar polygon operations that fuse two touching parts into one surface:
//! the transversal crossings of two simple polygons, the loops bounding their
//! differences, and a triangulation of a polygon (with at most one hole) that
//! adds no vertices.
//!
//! Polygons are lists of ids into one point array, counter-clockwise. The
//! operations refuse (return `None`) any configuration that is not in general
//! position, since a vertex on the other polygon's edge would make a sliver.

use std::collections::{HashMap, HashSet};

use super::build::P2;

/// Twice the signed area of triangle `o a b` (positive when counter-clockwise).
fn cross(o: P2, a: P2, b: P2) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn at(pts: &[P2], i: usize) -> Option<P2> {
    pts.get(i).copied()
}

fn dist(a: P2, b: P2) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The signed area of a polygon (positive when counter-clockwise).
pub(crate) fn signed_area(poly: &[usize], pts: &[P2]) -> Option<f64> {
    let n = poly.len();
    let mut s = 0.0;
    for (k, &i) in poly.iter().enumerate() {
        let (p, q) = (at(pts, i)?, at(pts, *poly.get((k + 1) % n)?)?);
        s += p[0] * q[1] - q[0] * p[1];
    }
    Some(0.5 * s)
}

/// Whether `p` is inside the polygon (even-odd rule; points on the boundary
/// may go either way, callers never ask about them).
pub(crate) fn contains(poly: &[usize], pts: &[P2], p: P2) -> Option<bool> {
    let n = poly.len();
    let mut inside = false;
    for k in 0..n {
        let (a, b) = (at(pts, *poly.get(k)?)?, at(pts, *poly.get((k + 1) % n)?)?);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if x > p[0] {
                inside = !inside;
            }
        }
    }
    Some(inside)
}

/// Distance from `p` to segment `ab`.
fn segment_distance(p: P2, a: P2, b: P2) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p, [a[0] + t * dx, a[1] + t * dy])
}

/// A transversal crossing of edge `i` of the first polygon (from its vertex
/// `i` to `i + 1`, at fraction `s`) with edge `j` of the second (at fraction `t`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Crossing {
    /// Edge of the first polygon.
    pub i: usize,
    /// Fraction along it.
    pub s: f64,
    /// Edge of the second polygon.
    pub j: usize,
    /// Fraction along it.
    pub t: f64,
}

/// All crossings of the boundaries of `p` and `q`; `None` where a vertex of
/// one lies within `tol` of the other's boundary (touching, overlapping edges).
pub(crate) fn crossings(p: &[usize], q: &[usize], pts: &[P2], tol: f64) -> Option<Vec<Crossing>> {
    let edge = |poly: &[usize], k: usize| -> Option<(P2, P2)> {
        let n = poly.len();
        Some((at(pts, *poly.get(k)?)?, at(pts, *poly.get((k + 1) % n)?)?))
    };
    let mut out = Vec::new();
    for i in 0..p.len() {
        let (a0, a1) = edge(p, i)?;
        for j in 0..q.len() {
            let (b0, b1) = edge(q, j)?;
            let near = segment_distance(b0, a0, a1)
                .min(segment_distance(b1, a0, a1))
                .min(segment_distance(a0, b0, b1))
                .min(segment_distance(a1, b0, b1));
            if near < tol {
                return None;
            }
            let (d0, d1) = (cross(a0, a1, b0), cross(a0, a1, b1));
            let (e0, e1) = (cross(b0, b1, a0), cross(b0, b1, a1));
            if d0 * d1 < 0.0 && e0 * e1 < 0.0 {
                out.push(Crossing {
                    i,
                    s: e0 / (e0 - e1),
                    j,
                    t: d0 / (d0 - d1),
                });
            }
        }
    }
    Some(out)
}

/// The loops bounding `first \ second`, counter-clockwise, for two
/// counter-clockwise polygons whose boundaries cross: every crossing is a
/// vertex of both lists (`is_crossing`), and they share no other vertex.
///
/// Each loop follows `first` forward where it is outside `second`, and
/// `second` backward where it is inside `first`.
pub(crate) fn difference_loops(
    first: &[usize],
    second: &[usize],
    is_crossing: &dyn Fn(usize) -> bool,
    pts: &[P2],
) -> Option<Vec<Vec<usize>>> {
    let (n1, n2) = (first.len(), second.len());
    let index = |poly: &[usize]| -> HashMap<usize, usize> {
        poly.iter()
            .enumerate()
            .filter(|&(_, &v)| is_crossing(v))
            .map(|(k, &v)| (v, k))
            .collect()
    };
    let (in_first, in_second) = (index(first), index(second));
    if in_first.len() != in_second.len() || in_first.keys().any(|c| !in_second.contains_key(c)) {
        return None;
    }
    let mut visited = HashSet::new();
    let mut loops = Vec::new();
    let budget = 2 * (n1 + n2);
    for (k, &c) in first.iter().enumerate() {
        if !is_crossing(c) || visited.contains(&c) {
            continue;
        }
        let (a, b) = (at(pts, c)?, at(pts, *first.get((k + 1) % n1)?)?);
        if contains(second, pts, [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])])? {
            // `first` enters `second` here: this crossing ends a leg instead.
            continue;
        }
        let mut out = Vec::new();
        let mut cur = k;
        loop {
            let start = *first.get(cur)?;
            visited.insert(start);
            out.push(start);
            let mut m = (cur + 1) % n1;
            while !is_crossing(*first.get(m)?) {
                out.push(*first.get(m)?);
                m = (m + 1) % n1;
            }
            let entry = *first.get(m)?;
            out.push(entry);
            let mut m = (*in_second.get(&entry)? + n2 - 1) % n2;
            while !is_crossing(*second.get(m)?) {
                out.push(*second.get(m)?);
                m = (m + n2 - 1) % n2;
            }
            let exit = *second.get(m)?;
            if exit == c {
                break;
            }
            cur = *in_first.get(&exit)?;
            if out.len() > budget {
                return None;
            }
        }
        loops.push(out);
    }
    Some(loops)
}

/// The weakly simple polygon that joins a hole to its outer polygon (both
/// counter-clockwise) by a bridge: `outer` up to the bridge vertex, the hole
/// clockwise around, and back.
///
/// The bridge is the shortest vertex-to-vertex segment that crosses no edge
/// and runs through the region between the two.
pub(crate) fn bridged(outer: &[usize], hole: &[usize], pts: &[P2]) -> Option<Vec<usize>> {
    let mut pairs = Vec::with_capacity(outer.len() * hole.len());
    for (io, &o) in outer.iter().enumerate() {
        for (ih, &h) in hole.iter().enumerate() {
            pairs.push((dist(at(pts, o)?, at(pts, h)?), io, ih));
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let edges = |poly: &[usize]| -> Vec<(usize, usize)> {
        (0..poly.len())
            .filter_map(|k| Some((*poly.get(k)?, *poly.get((k + 1) % poly.len())?)))
            .collect()
    };
    let all_edges: Vec<(usize, usize)> = edges(outer).into_iter().chain(edges(hole)).collect();
    for (_, io, ih) in pairs {
        let (o, h) = (*outer.get(io)?, *hole.get(ih)?);
        let (po, ph) = (at(pts, o)?, at(pts, h)?);
        let blocked = all_edges.iter().any(|&(e0, e1)| {
            if [e0, e1].contains(&o) || [e0, e1].contains(&h) {
                return false;
            }
            match (at(pts, e0), at(pts, e1)) {
                (Some(a), Some(b)) => segments_touch(po, ph, a, b),
                _ => true,
            }
        });
        let mid = [0.5 * (po[0] + ph[0]), 0.5 * (po[1] + ph[1])];
        if blocked || !contains(outer, pts, mid)? || contains(hole, pts, mid)? {
            continue;
        }
        let mut out = Vec::with_capacity(outer.len() + hole.len() + 2);
        out.extend_from_slice(outer.get(..=io)?);
        let m = hole.len();
        out.extend((0..=m).map(|k| hole.get((ih + m - k % m) % m).copied().unwrap_or(h)));
        out.extend_from_slice(outer.get(io..)?);
        return Some(out);
    }
    None
}

/// Whether segments `ab` and `cd` share a point (closed segments).
fn segments_touch(a: P2, b: P2, c: P2, d: P2) -> bool {
    let (d0, d1) = (cross(a, b, c), cross(a, b, d));
    let (e0, e1) = (cross(c, d, a), cross(c, d, b));
    if d0 * d1 < 0.0 && e0 * e1 < 0.0 {
        return true;
    }
    let on = |p: P2, q: P2, r: P2, c: f64| {
        c == 0.0
            && r[0] >= p[0].min(q[0])
            && r[0] <= p[0].max(q[0])
            && r[1] >= p[1].min(q[1])
            && r[1] <= p[1].max(q[1])
    };
    on(a, b, c, d0) || on(a, b, d, d1) || on(c, d, a, e0) || on(c, d, b, e1)
}

/// Triangulates a (weakly) simple counter-clockwise polygon by ear clipping,
/// always cutting the best-shaped ear; triangles come out counter-clockwise.
///
/// An ear is a strictly convex corner whose triangle holds no other vertex of
/// the polygon, not even on its boundary (repeated bridge vertices excepted).
pub(crate) fn triangulate(poly: &[usize], pts: &[P2]) -> Option<Vec<[usize; 3]>> {
    let mut ring: Vec<usize> = poly.to_vec();
    let mut out = Vec::with_capacity(poly.len().saturating_sub(2));
    while ring.len() > 3 {
        let n = ring.len();
        let mut best: Option<(f64, usize)> = None;
        for k in 0..n {
            let (a, b, c) = (
                *ring.get((k + n - 1) % n)?,
                *ring.get(k)?,
                *ring.get((k + 1) % n)?,
            );
            let Some(q) = ear_quality(&ring, [a, b, c], pts) else {
                continue;
            };
            if best.is_none_or(|(bq, _)| q > bq) {
                best = Some((q, k));
            }
        }
        let (_, k) = best?;
        let n = ring.len();
        out.push([
            *ring.get((k + n - 1) % n)?,
            *ring.get(k)?,
            *ring.get((k + 1) % n)?,
        ]);
        ring.remove(k);
    }
    if let [a, b, c] = ring[..] {
        let (pa, pb, pc) = (at(pts, a)?, at(pts, b)?, at(pts, c)?);
        if cross(pa, pb, pc) <= 0.0 {
            return None;
        }
        out.push([a, b, c]);
    }
    Some(out)
}

/// Flips interior edges of a planar triangulation (counter-clockwise
/// triangles) until it is Delaunay: no triangle's circumcircle holds the far
/// corner of its neighbour. The boundary and the vertices stay as they are;
/// only the long slivers that ear clipping leaves become rounder triangles.
pub(crate) fn make_delaunay(tris: &mut [[usize; 3]], pts: &[P2]) -> Option<()> {
    let key = |a: usize, b: usize| (a.min(b), a.max(b));
    let mut by_edge: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (t, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            by_edge
                .entry(key(tri[k], tri[(k + 1) % 3]))
                .or_default()
                .push(t);
        }
    }
    // Each flip shrinks a positive quantity (the sum of squared circumradii
    // would do); the cap only guards against rounding ping-pong.
    let cap = 10 * tris.len() * tris.len() + 10;
    let mut flips = 0;
    let mut changed = true;
    while changed {
        changed = false;
        let mut edges: Vec<(usize, usize)> = by_edge
            .iter()
            .filter(|(_, ts)| ts.len() == 2)
            .map(|(&e, _)| e)
            .collect();
        edges.sort_unstable();
        for e in edges {
            let Some(&[t1, t2]) = by_edge.get(&e).map(Vec::as_slice) else {
                continue;
            };
            // Rotate t1 to (a, b, c) with a -> b its copy of the edge; then t2 is (b, a, d).
            let (tri1, tri2) = (*tris.get(t1)?, *tris.get(t2)?);
            let k1 = (0..3).find(|&k| key(tri1[k], tri1[(k + 1) % 3]) == e)?;
            let (a, b, c) = (tri1[k1], tri1[(k1 + 1) % 3], tri1[(k1 + 2) % 3]);
            let k2 = (0..3).find(|&k| (tri2[k], tri2[(k + 1) % 3]) == (b, a))?;
            let d = tri2[(k2 + 2) % 3];
            let (pa, pb, pc, pd) = (at(pts, a)?, at(pts, b)?, at(pts, c)?, at(pts, d)?);
            if !in_circle(pa, pb, pc, pd) {
                continue;
            }
            // The new triangles (a, d, c) and (d, b, c) must both be proper.
            let scale = dist(pa, pb).powi(2) + dist(pc, pd).powi(2);
            if cross(pa, pd, pc) <= 1e-9 * scale || cross(pd, pb, pc) <= 1e-9 * scale {
                continue;
            }
            *tris.get_mut(t1)? = [a, d, c];
            *tris.get_mut(t2)? = [d, b, c];
            by_edge.remove(&e);
            by_edge.insert(key(c, d), vec![t1, t2]);
            // Edge b-c moves from t1 to t2, edge a-d from t2 to t1.
            for (edge, from, to) in [(key(b, c), t1, t2), (key(a, d), t2, t1)] {
                for t in by_edge.get_mut(&edge)? {
                    if *t == from {
                        *t = to;
                    }
                }
            }
            changed = true;
            flips += 1;
            if flips > cap {
                return None;
            }
        }
    }
    Some(())
}

/// Whether `d` lies strictly inside the circumcircle of the counter-clockwise
/// triangle `abc` (beyond a relative margin, so that cocircular points stay).
fn in_circle(a: P2, b: P2, c: P2, d: P2) -> bool {
    let rows = [a, b, c].map(|p| {
        let (x, y) = (p[0] - d[0], p[1] - d[1]);
        [x, y, x * x + y * y]
    });
    let [r0, r1, r2] = rows;
    let det = r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0])
        + r0[2] * (r1[0] * r2[1] - r1[1] * r2[0]);
    let scale = rows.iter().map(|r| r[2]).fold(0.0, f64::max);
    det > 1e-9 * scale * scale
}

/// The shape quality of the ear `abc` of `ring` (`4 sqrt 3 area / sum of
/// squared sides`, 1 for an equilateral triangle), `None` if it is no ear.
fn ear_quality(ring: &[usize], [a, b, c]: [usize; 3], pts: &[P2]) -> Option<f64> {
    let (pa, pb, pc) = (at(pts, a)?, at(pts, b)?, at(pts, c)?);
    let area2 = cross(pa, pb, pc);
    let sides = dist(pa, pb).powi(2) + dist(pb, pc).powi(2) + dist(pc, pa).powi(2);
    // Collinear or reflex corners are no ears; the threshold is relative, far
    // below any triangle the objects keep.
    if area2 <= 1e-9 * sides {
        return None;
    }
    let eps = 1e-12 * sides;
    for &v in ring {
        if v == a || v == b || v == c {
            continue;
        }
        let p = at(pts, v)?;
        if cross(pa, pb, p) >= -eps && cross(pb, pc, p) >= -eps && cross(pc, pa, p) >= -eps {
            return None;
        }
    }
    Some(2.0 * 3f64.sqrt() * area2 / sides)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(c: P2, h: f64) -> Vec<P2> {
        vec![
            [c[0] - h, c[1] - h],
            [c[0] + h, c[1] - h],
            [c[0] + h, c[1] + h],
            [c[0] - h, c[1] + h],
        ]
    }

    fn area_of(tris: &[[usize; 3]], pts: &[P2]) -> f64 {
        tris.iter()
            .map(|t| 0.5 * cross(pts[t[0]], pts[t[1]], pts[t[2]]))
            .sum()
    }

    #[test]
    fn triangulation_covers_a_nonconvex_polygon() {
        // An L shape of area 3 with collinear points on its sides.
        let pts = vec![
            [0.0, 0.0],
            [1.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
            [0.0, 1.0],
        ];
        let poly: Vec<usize> = (0..pts.len()).collect();
        let tris = triangulate(&poly, &pts).unwrap();
        assert_eq!(tris.len(), pts.len() - 2);
        assert!((area_of(&tris, &pts) - 3.0).abs() < 1e-12);
        assert!(
            tris.iter()
                .all(|t| cross(pts[t[0]], pts[t[1]], pts[t[2]]) > 0.0)
        );
    }

    #[test]
    fn clockwise_polygons_are_refused() {
        let pts = square([0.0, 0.0], 1.0);
        assert!(triangulate(&[3, 2, 1, 0], &pts).is_none());
    }

    #[test]
    fn bridged_hole_triangulates_to_the_annulus_area() {
        let mut pts = square([0.0, 0.0], 2.0);
        pts.extend(square([0.3, -0.2], 0.5));
        let poly = bridged(&[0, 1, 2, 3], &[4, 5, 6, 7], &pts).unwrap();
        assert_eq!(poly.len(), 10);
        let tris = triangulate(&poly, &pts).unwrap();
        assert_eq!(tris.len(), 8);
        assert!((area_of(&tris, &pts) - (16.0 - 1.0)).abs() < 1e-12);
        // The hole's interior is covered by no triangle.
        let c = [0.3, -0.2];
        assert!(tris.iter().all(|t| {
            let (a, b, d) = (pts[t[0]], pts[t[1]], pts[t[2]]);
            !(cross(a, b, c) > 0.0 && cross(b, d, c) > 0.0 && cross(d, a, c) > 0.0)
        }));
    }

    #[test]
    fn differences_of_two_crossing_rectangles() {
        // A tall thin bar P through a wide short bar Q: P \ Q and Q \ P are two
        // pieces each.
        let pts = vec![
            [-0.1, -2.0],
            [0.1, -2.0],
            [0.1, 2.0],
            [-0.1, 2.0],
            [-1.0, -0.5],
            [1.0, -0.5],
            [1.0, 0.5],
            [-1.0, 0.5],
        ];
        let p = [0, 1, 2, 3];
        let q = [4, 5, 6, 7];
        let xs = crossings(&p, &q, &pts, 1e-9).unwrap();
        assert_eq!(xs.len(), 4);
        let mut pts = pts;
        let mut on_p: Vec<Vec<(f64, usize)>> = vec![Vec::new(); 4];
        let mut on_q: Vec<Vec<(f64, usize)>> = vec![Vec::new(); 4];
        for x in &xs {
            let (a, b) = (pts[p[x.i]], pts[p[(x.i + 1) % 4]]);
            pts.push([a[0] + x.s * (b[0] - a[0]), a[1] + x.s * (b[1] - a[1])]);
            on_p[x.i].push((x.s, pts.len() - 1));
            on_q[x.j].push((x.t, pts.len() - 1));
        }
        let splice = |poly: &[usize], on: &mut [Vec<(f64, usize)>]| {
            let mut out = Vec::new();
            for (k, &v) in poly.iter().enumerate() {
                out.push(v);
                on[k].sort_by(|a, b| a.0.total_cmp(&b.0));
                out.extend(on[k].iter().map(|&(_, c)| c));
            }
            out
        };
        let (p2, q2) = (splice(&p, &mut on_p), splice(&q, &mut on_q));
        let is_x = |v: usize| v >= 8;
        let pq = difference_loops(&p2, &q2, &is_x, &pts).unwrap();
        let qp = difference_loops(&q2, &p2, &is_x, &pts).unwrap();
        assert_eq!((pq.len(), qp.len()), (2, 2));
        let total = |loops: &[Vec<usize>]| -> f64 {
            loops.iter().map(|l| signed_area(l, &pts).unwrap()).sum()
        };
        assert!((total(&pq) - 0.2 * 3.0).abs() < 1e-12);
        assert!((total(&qp) - (2.0 - 0.2)).abs() < 1e-12);
        for l in pq.iter().chain(&qp) {
            let tris = triangulate(l, &pts).unwrap();
            assert!((area_of(&tris, &pts) - signed_area(l, &pts).unwrap()).abs() < 1e-12);
        }
    }

    #[test]
    fn delaunay_flips_keep_the_area_and_round_the_triangles() {
        // A long thin fan from one corner of a regular polygon becomes
        // Delaunay: no vertex inside any circumcircle.
        let n = 12;
        let pts: Vec<P2> = (0..n)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / n as f64;
                [2.0 * t.cos(), t.sin()]
            })
            .collect();
        let mut tris: Vec<[usize; 3]> = (1..n - 1).map(|k| [0, k, k + 1]).collect();
        let area = area_of(&tris, &pts);
        make_delaunay(&mut tris, &pts).unwrap();
        assert!((area_of(&tris, &pts) - area).abs() < 1e-12);
        assert!(
            tris.iter()
                .all(|t| cross(pts[t[0]], pts[t[1]], pts[t[2]]) > 0.0)
        );
        for t in &tris {
            for (v, &p) in pts.iter().enumerate() {
                if !t.contains(&v) {
                    assert!(!in_circle(pts[t[0]], pts[t[1]], pts[t[2]], p));
                }
            }
        }
        // The fan was not Delaunay: the check has something to find.
        let fan: Vec<[usize; 3]> = (1..n - 1).map(|k| [0, k, k + 1]).collect();
        assert!(fan.iter().any(|t| {
            (0..n).any(|v| !t.contains(&v) && in_circle(pts[t[0]], pts[t[1]], pts[t[2]], pts[v]))
        }));
    }

    #[test]
    fn touching_polygons_are_refused() {
        // Q's corner lies on P's edge.
        let pts = vec![
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 2.0],
            [0.0, 2.0],
            [1.0, 2.0],
            [3.0, 3.0],
            [1.0, 3.0],
        ];
        assert!(crossings(&[0, 1, 2, 3], &[4, 5, 6], &pts, 1e-9).is_none());
    }
}

//! GJK distance between two convex polytopes given by their vertices (a link's box or
//! hull corners and one object triangle, all in the object frame).
//!
//! The closing phase runs a few hundred of these per grasp. parry's GJK works on any
//! support map through a pose: each support query rotates the direction into the
//! shape's frame and the point back, behind a virtual call. With the vertices already
//! in one frame a support query is a handful of dot products, and the simplex step is
//! the closest point of a segment, triangle or tetrahedron to the origin with
//! barycentric weights (Ericson, *Real-Time Collision Detection*, 5.1.2 to 5.1.6).

use parry3d_f64::math::Vector;

/// Iterations after which GJK stops with the best simplex it has (polytopes converge in
/// far fewer: each step adds a support point no earlier simplex held).
const MAX_ITERATIONS: usize = 64;

/// Converged when `|v|^2 - v . w <= REL_TOLERANCE * |v|^2`: the distance is then exact
/// to about half this, relatively.
const REL_TOLERANCE: f64 = 1e-12;

/// A tetrahedron whose fourth vertex lies within this fraction of its distance from a
/// face's plane is flat (sine of the angle between the plane and the vertex direction).
const FLAT: f64 = 1e-9;

/// Squared distances below this (m^2, i.e. 1e-12 m) count as touching.
const TOUCH_SQUARED: f64 = 1e-24;

/// What GJK found for shapes `a` and `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Gjk {
    /// The closest points, on `a` and on `b`; their distance is the shapes'.
    Closest(Vector, Vector),
    /// The shapes are at least this far apart, which is at least the caller's `max_dist`.
    Beyond(f64),
    /// The shapes touch or overlap.
    Overlap,
}

/// The index of the vertex of `points` lowest along `u` (the first of equals, so
/// results are deterministic).
#[inline(always)]
fn lowest(points: &[Vector], u: Vector) -> usize {
    let mut best = 0;
    let mut h = f64::INFINITY;
    for (k, p) in points.iter().enumerate() {
        let hp = p.dot(u);
        if hp < h {
            h = hp;
            best = k;
        }
    }
    best
}

/// The index of the vertex of `points` highest along `u` (the first of equals).
#[inline(always)]
fn highest(points: &[Vector], u: Vector) -> usize {
    let mut best = 0;
    let mut h = f64::NEG_INFINITY;
    for (k, p) in points.iter().enumerate() {
        let hp = p.dot(u);
        if hp > h {
            h = hp;
            best = k;
        }
    }
    best
}

/// The closest feature of a simplex to the origin: up to three of its vertices (by
/// index) with barycentric weights, and the squared distance.
#[derive(Debug, Clone, Copy)]
struct Feature {
    idx: [usize; 3],
    weight: [f64; 3],
    n: usize,
    dist2: f64,
}

impl Feature {
    fn new<const N: usize>(w: &[Vector; 4], idx: [usize; N], weight: [f64; N]) -> Self {
        let mut f = Self {
            idx: [0; 3],
            weight: [0.0; 3],
            n: N,
            dist2: 0.0,
        };
        let mut p = Vector::ZERO;
        for k in 0..N {
            f.idx[k] = idx[k];
            f.weight[k] = weight[k];
            p += w[idx[k]] * weight[k];
        }
        f.dist2 = p.dot(p);
        f
    }

    /// The feature's closest point.
    fn point(&self, w: &[Vector; 4]) -> Vector {
        let mut p = Vector::ZERO;
        for k in 0..self.n {
            p += w[self.idx[k]] * self.weight[k];
        }
        p
    }
}

/// The closest feature of the segment `w[i] w[j]` to the origin.
fn segment(w: &[Vector; 4], i: usize, j: usize) -> Feature {
    let (p, q) = (w[i], w[j]);
    let e = q - p;
    let t = -p.dot(e);
    let ee = e.dot(e);
    if t <= 0.0 || ee <= 0.0 {
        Feature::new(w, [i], [1.0])
    } else if t >= ee {
        Feature::new(w, [j], [1.0])
    } else {
        let t = t / ee;
        Feature::new(w, [i, j], [1.0 - t, t])
    }
}

/// The closest feature of the triangle `w[i] w[j] w[k]` to the origin (Ericson 5.1.5).
fn triangle(w: &[Vector; 4], i: usize, j: usize, k: usize) -> Feature {
    let (a, b, c) = (w[i], w[j], w[k]);
    let (ab, ac) = (b - a, c - a);
    let d1 = -ab.dot(a);
    let d2 = -ac.dot(a);
    if d1 <= 0.0 && d2 <= 0.0 {
        return Feature::new(w, [i], [1.0]);
    }
    let d3 = -ab.dot(b);
    let d4 = -ac.dot(b);
    if d3 >= 0.0 && d4 <= d3 {
        return Feature::new(w, [j], [1.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let t = d1 / (d1 - d3);
        return Feature::new(w, [i, j], [1.0 - t, t]);
    }
    let d5 = -ab.dot(c);
    let d6 = -ac.dot(c);
    if d6 >= 0.0 && d5 <= d6 {
        return Feature::new(w, [k], [1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let t = d2 / (d2 - d6);
        return Feature::new(w, [i, k], [1.0 - t, t]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        let t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return Feature::new(w, [j, k], [1.0 - t, t]);
    }
    let sum = va + vb + vc;
    if sum > 0.0 {
        let (v, u) = (vb / sum, vc / sum);
        return Feature::new(w, [i, j, k], [1.0 - v - u, v, u]);
    }
    // A degenerate (collinear) triangle: the nearest of its edges.
    nearer(nearer(segment(w, i, j), segment(w, j, k)), segment(w, i, k))
}

/// The nearer of two features (the first of equals).
fn nearer(f: Feature, g: Feature) -> Feature {
    if g.dist2 < f.dist2 { g } else { f }
}

/// The closest feature of the tetrahedron `w` to the origin (Ericson 5.1.6), or `None`
/// if the origin lies inside it. `w[3]` is the support point just added to the
/// triangle `w[0..3]`, whose closest point `v` to the origin made it: the origin lies on
/// `w[3]`'s side of that triangle's plane (GJK only adds a point with `v . w < v . v`),
/// so only the three faces through `w[3]` are tested.
fn tetrahedron(w: &[Vector; 4]) -> Option<Feature> {
    const FACES: [[usize; 4]; 3] = [[0, 1, 3, 2], [0, 2, 3, 1], [1, 2, 3, 0]];
    let mut best: Option<Feature> = None;
    for [i, j, k, l] in FACES {
        let (a, b, c, d) = (w[i], w[j], w[k], w[l]);
        let n = (b - a).cross(c - a);
        let (origin_side, other_side) = (-a.dot(n), (d - a).dot(n));
        // The origin is beyond this face unless it is strictly on the fourth vertex's
        // side. A flat tetrahedron (the fourth vertex on the face's plane up to
        // round-off, as when a link face lies parallel to the triangle) has no inside:
        // its faces are all tested, or round-off signs could call a separated pair
        // touching.
        let flat = other_side.abs() <= FLAT * (d - a).length() * n.length();
        if !flat && origin_side * other_side > 0.0 {
            continue;
        }
        let f = triangle(w, i, j, k);
        best = Some(best.map_or(f, |b| nearer(b, f)));
    }
    best
}

/// A final simplex as the support vertices it came from (indices into `a` and `b`): a
/// later query of the same pair, its shapes moved a little, starts from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Simplex {
    n: usize,
    from: [(usize, usize); 3],
}

impl Simplex {
    /// This simplex for a `b` whose points moved from `old` to `new` (e.g. the next
    /// triangle of a patch): each vertex takes the point of `new` nearest its old one,
    /// which for a neighbouring triangle is the shared corner or the one beside it.
    pub(super) fn moved(&self, old: &[Vector], new: &[Vector]) -> Self {
        let mut s = *self;
        for (_, ib) in s.from.iter_mut().take(s.n) {
            let Some(&p) = old.get(*ib) else {
                continue;
            };
            let mut best = (f64::INFINITY, *ib);
            for (k, q) in new.iter().enumerate() {
                let d = (*q - p).length_squared();
                if d < best.0 {
                    best = (d, k);
                }
            }
            *ib = best.1;
        }
        s
    }
}

/// The closest points of the convex hulls of `a` and `b`, or `Beyond` once they are
/// proved at least `max_dist` apart (a lower bound), or `Overlap`, with the final simplex
/// when the closest points are found. The search starts from `start` (a simplex of an
/// earlier query of these shapes: near the last answer it usually is the closest feature
/// already, and one support query confirms it) or else from the support point along
/// `dir` (from `b` towards `a`, e.g. the last separating direction).
pub(super) fn closest(
    a: &[Vector],
    b: &[Vector],
    dir: Option<Vector>,
    start: Option<Simplex>,
    max_dist: f64,
) -> (Gjk, Option<Simplex>) {
    let point = |points: &[Vector], k: usize| points.get(k).copied().unwrap_or(Vector::ZERO);
    // A simplex vertex is the difference `w` of two support points, kept by index.
    let support = |v: Vector| {
        let (ia, ib) = (lowest(a, v), highest(b, v));
        (point(a, ia) - point(b, ib), ia, ib)
    };
    let start = start.filter(|s| {
        (1..=3).contains(&s.n)
            && s.from
                .iter()
                .take(s.n)
                .all(|&(ia, ib)| ia < a.len() && ib < b.len())
    });
    let (mut w, mut from, mut f) = match start {
        Some(s) => {
            let mut w = [Vector::ZERO; 4];
            let mut from = [(0, 0); 4];
            // Without repeated points (a simplex GJK builds never repeats one, and the
            // closest-feature steps assume none).
            let mut n = 0;
            for &(ia, ib) in s.from.iter().take(s.n) {
                let p = point(a, ia) - point(b, ib);
                if !w.iter().take(n).any(|&q| q == p) {
                    w[n] = p;
                    from[n] = (ia, ib);
                    n += 1;
                }
            }
            let f = match n {
                1 => Feature::new(&w, [0], [1.0]),
                2 => segment(&w, 0, 1),
                _ => triangle(&w, 0, 1, 2),
            };
            (w, from, f)
        }
        None => {
            let (w0, ia0, ib0) = support(dir.unwrap_or(Vector::X));
            ([w0; 4], [(ia0, ib0); 4], Feature::new(&[w0; 4], [0], [1.0]))
        }
    };
    let max_squared = max_dist * max_dist;
    for _ in 0..MAX_ITERATIONS {
        let vv = f.dist2;
        if vv <= TOUCH_SQUARED {
            return (Gjk::Overlap, None);
        }
        let v = f.point(&w);
        let (wn, ia, ib) = support(v);
        let vw = v.dot(wn);
        // Every point x of a - b has x . v >= w . v, so |x| >= w . v / |v|.
        if vw > 0.0 && vw * vw >= max_squared * vv {
            return (Gjk::Beyond(vw / vv.sqrt()), None);
        }
        if vv - vw <= REL_TOLERANCE * vv || (0..f.n).any(|k| w[f.idx[k]] == wn) {
            break;
        }
        // The simplex shrinks to its closest feature and takes the new support point, in
        // place: a feature's indices rise, so each vertex moves down or stays, and the
        // feature itself is then its first `n` vertices with the same weights.
        for k in 0..f.n {
            w[k] = w[f.idx[k]];
            from[k] = from[f.idx[k]];
            f.idx[k] = k;
        }
        w[f.n] = wn;
        from[f.n] = (ia, ib);
        let g = match f.n + 1 {
            2 => segment(&w, 0, 1),
            3 => triangle(&w, 0, 1, 2),
            _ => match tetrahedron(&w) {
                Some(g) => g,
                None => return (Gjk::Overlap, None),
            },
        };
        if g.dist2 >= vv {
            // No progress (round-off): the current feature is the answer.
            break;
        }
        f = g;
    }
    let (mut pa, mut pb) = (Vector::ZERO, Vector::ZERO);
    let mut simplex = Simplex {
        n: f.n,
        from: [(0, 0); 3],
    };
    for k in 0..f.n {
        let (ia, ib) = from[f.idx[k]];
        pa += point(a, ia) * f.weight[k];
        pb += point(b, ib) * f.weight[k];
        simplex.from[k] = (ia, ib);
    }
    (Gjk::Closest(pa, pb), Some(simplex))
}

/// Conservative advancement stops once the distance is within this (m) of the target.
const CAST_TOLERANCE: f64 = 1e-9;

/// The travel `t` in `[0, max_travel]` along the unit `u` after which the hull of `a`,
/// moved by `t u`, first comes within `gap` of the triangle `tri` (0 if it already is),
/// `None` if it does not. Conservative advancement along the closest direction `n`:
/// the gap along a fixed `n` is a lower bound on the distance and shrinks at exactly
/// `-u . n` per unit travel under a translation, so each step lands at or before the
/// target and the travel never passes it (however thin `b` is). Converges in a few steps
/// unless the motion grazes `b`; after [`MAX_ITERATIONS`] the travel reached so far is
/// returned, still no later than the target.
pub(super) fn cast(
    a: &[Vector],
    u: Vector,
    tri: &[Vector; 3],
    gap: f64,
    max_travel: f64,
) -> Option<f64> {
    let mut t = 0.0;
    let mut dir = None;
    let mut start = None;
    for _ in 0..MAX_ITERATIONS {
        // Moving the triangle back is the same relative motion and moves fewer vertices.
        let moved = tri.map(|p| p - u * t);
        // Each step starts from the last one's simplex: the closest feature rarely changes.
        let (found, last) = closest(a, &moved, dir, start, f64::INFINITY);
        start = last;
        let Gjk::Closest(pa, pb) = found else {
            // Touching (or, at the start, overlapping): within any gap.
            return Some(t);
        };
        let w = pa - pb;
        let d = w.length();
        if d <= gap + CAST_TOLERANCE {
            return Some(t);
        }
        let n = w / d;
        let rate = -u.dot(n);
        if rate <= 0.0 {
            // The gap along `n` never shrinks, so the distance stays above `gap`.
            return None;
        }
        t += (d - gap) / rate;
        if t > max_travel {
            return None;
        }
        dir = Some(n);
    }
    Some(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::math::{Pose, Rotation};
    use parry3d_f64::query;
    use parry3d_f64::shape::{ConvexPolyhedron, Triangle};
    use proptest::prelude::*;

    fn v3(a: [f64; 3]) -> Vector {
        Vector::new(a[0], a[1], a[2])
    }

    /// A box's corners, rotated by `angles` (xyz Euler) and moved to `centre`.
    fn corners(half: [f64; 3], angles: [f64; 3], centre: [f64; 3]) -> Vec<Vector> {
        let q = Rotation::from_rotation_x(angles[0])
            * Rotation::from_rotation_y(angles[1])
            * Rotation::from_rotation_z(angles[2]);
        (0..8)
            .map(|k| {
                let s = |bit: usize, h: f64| if k & bit == 0 { -h } else { h };
                q * Vector::new(s(1, half[0]), s(2, half[1]), s(4, half[2])) + v3(centre)
            })
            .collect()
    }

    /// parry's distance between the hull of `a` and the triangle `t`.
    fn parry_distance(a: &[Vector], t: &[Vector]) -> f64 {
        let hull = ConvexPolyhedron::from_convex_hull(a).expect("hull");
        let tri = Triangle::new(t[0], t[1], t[2]);
        query::distance(&Pose::IDENTITY, &hull, &Pose::IDENTITY, &tri)
            .expect("distance")
            .distance
    }

    fn box_and_triangle() -> impl Strategy<Value = (Vec<Vector>, Vec<Vector>)> {
        (
            prop::array::uniform3(0.002f64..0.05),
            prop::array::uniform3(-3.2f64..3.2),
            prop::array::uniform3(-0.08f64..0.08),
            prop::array::uniform3(prop::array::uniform3(-0.06f64..0.06)),
        )
            .prop_map(|(half, angles, centre, tri)| {
                (
                    corners(half, angles, centre),
                    tri.iter().map(|&p| v3(p)).collect(),
                )
            })
    }

    fn cloud_and_triangle() -> impl Strategy<Value = (Vec<Vector>, Vec<Vector>)> {
        (
            prop::collection::vec(prop::array::uniform3(-0.03f64..0.03), 5..60),
            prop::array::uniform3(-0.05f64..0.05),
            prop::array::uniform3(prop::array::uniform3(-0.06f64..0.06)),
        )
            .prop_map(|(cloud, centre, tri)| {
                (
                    cloud.iter().map(|&p| v3(p) + v3(centre)).collect(),
                    tri.iter().map(|&p| v3(p)).collect(),
                )
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// Point clouds (hull vertices with interior points among them) give parry's
        /// distance too.
        #[test]
        fn clouds_match_parrys_distance((a, t) in cloud_and_triangle()) {
            let reference = parry_distance(&a, &t);
            match closest(&a, &t, None, None, f64::INFINITY).0 {
                Gjk::Closest(pa, pb) => prop_assert!(((pa - pb).length() - reference).abs() < 1e-9,
                    "{} vs parry {reference}", (pa - pb).length()),
                Gjk::Overlap => prop_assert!(reference < 1e-9, "overlap, parry says {reference}"),
                Gjk::Beyond(_) => prop_assert!(false, "beyond an infinite max_dist"),
            }
        }

        /// Agrees with parry's distance (to 1e-9 m), the closest points lie on their
        /// shapes (on the triangle's plane and inside it, inside the box) and `Beyond`
        /// is a lower bound at least `max_dist`.
        #[test]
        fn matches_parrys_distance((a, t) in box_and_triangle(), seed in prop::array::uniform3(-1.0f64..1.0)) {
            let reference = parry_distance(&a, &t);
            let dir = Some(v3(seed)).filter(|d| d.length() > 1e-3);
            match closest(&a, &t, dir, None, f64::INFINITY).0 {
                Gjk::Closest(pa, pb) => {
                    prop_assert!(((pa - pb).length() - reference).abs() < 1e-9,
                        "{} vs parry {reference}", (pa - pb).length());
                    let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
                    prop_assert!((pb - t[0]).dot(n).abs() < 1e-9);
                }
                Gjk::Overlap => prop_assert!(reference < 1e-9, "overlap, parry says {reference}"),
                Gjk::Beyond(_) => prop_assert!(false, "beyond an infinite max_dist"),
            }
            let max = 0.5 * reference + 1e-4;
            match closest(&a, &t, dir, None, max).0 {
                Gjk::Beyond(lb) => prop_assert!(lb >= max && lb <= reference + 1e-12),
                Gjk::Closest(pa, pb) => prop_assert!(((pa - pb).length() - reference).abs() < 1e-9),
                Gjk::Overlap => prop_assert!(reference < 1e-9),
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// Started from any simplex (an earlier query's, of the same pair moved, or of
        /// another triangle: any support indices), GJK still gives parry's distance, and
        /// a start from its own final simplex confirms it.
        #[test]
        fn any_start_simplex_gives_parrys_distance(
            (a, t) in box_and_triangle(),
            n in 1usize..=3,
            picks in prop::array::uniform3((0usize..8, 0usize..3)),
        ) {
            let reference = parry_distance(&a, &t);
            let start = Simplex { n, from: picks };
            let (found, last) = closest(&a, &t, None, Some(start), f64::INFINITY);
            match found {
                Gjk::Closest(pa, pb) => {
                    prop_assert!(((pa - pb).length() - reference).abs() < 1e-9,
                        "{} vs parry {reference}", (pa - pb).length());
                    let (again, _) = closest(&a, &t, None, last, f64::INFINITY);
                    let Gjk::Closest(qa, qb) = again else {
                        return Err(TestCaseError::fail("the final simplex lost the answer"));
                    };
                    prop_assert!(((qa - qb).length() - reference).abs() < 1e-9);
                }
                Gjk::Overlap => prop_assert!(reference < 1e-9, "overlap, parry says {reference}"),
                Gjk::Beyond(_) => prop_assert!(false, "beyond an infinite max_dist"),
            }
        }
    }

    /// A simplex moved to the next triangle of a patch names the same points where the
    /// triangles share corners (whatever their order there) and the nearest elsewhere.
    #[test]
    fn a_moved_simplex_keeps_the_shared_corners() {
        let old = [
            v3([0.0, 0.0, 0.0]),
            v3([1.0, 0.0, 0.0]),
            v3([0.0, 1.0, 0.0]),
        ];
        let new = [
            v3([1.0, 1.0, 0.1]),
            v3([0.0, 1.0, 0.0]),
            v3([1.0, 0.0, 0.0]),
        ];
        let s = Simplex {
            n: 3,
            from: [(4, 0), (5, 1), (6, 2)],
        };
        let m = s.moved(&old, &new);
        assert_eq!(m.n, 3);
        // Corner 0 of the old one is nearest new corner 1 (distance 1) and 2 (equal):
        // the first of equals.
        assert_eq!(m.from, [(4, 1), (5, 2), (6, 1)]);
    }

    /// A face lying parallel to the triangle, the case a closing finger ends in, at gaps
    /// from a micrometre to a centimetre, with the triangle tilted by up to a milliradian.
    #[test]
    fn parallel_faces_at_small_gaps() {
        for (k, gap) in [1e-6, 1e-5, 5e-5, 1e-4, 2e-4, 1e-3, 1e-2]
            .into_iter()
            .enumerate()
        {
            for tilt in [0.0, 1e-6, 1e-4, 1e-3, -1e-3] {
                let a = corners(
                    [0.01, 0.02, 0.005],
                    [0.0, 0.0, 0.3 * k as f64],
                    [0.0, 0.0, 0.005 + gap],
                );
                let t = vec![
                    Vector::new(-0.003, -0.002, 0.0),
                    Vector::new(0.004, -0.001, 0.004 * tilt),
                    Vector::new(0.0, 0.003, -0.003 * tilt),
                ];
                let reference = parry_distance(&a, &t);
                let Gjk::Closest(pa, pb) = closest(&a, &t, None, None, f64::INFINITY).0 else {
                    // The tilted triangle's raised corner reaches into the box.
                    assert!(
                        reference < 1e-12,
                        "gap {gap} tilt {tilt}: parry says {reference}"
                    );
                    continue;
                };
                assert!(
                    ((pa - pb).length() - reference).abs() < 1e-11,
                    "gap {gap} tilt {tilt}"
                );
            }
        }
    }

    /// A flat tetrahedron (the simplex a box face parallel to a triangle gives: four
    /// face corners less one triangle corner, exactly coplanar) has no inside, whatever
    /// the round-off signs of its faces' tests; these four points came from a grasp.
    #[test]
    fn a_flat_tetrahedron_never_holds_the_origin() {
        let w = [
            v3([
                0.0013903524961657934,
                -0.006921966829956957,
                -0.010299203812433128,
            ]),
            v3([
                -0.0009524047142630415,
                0.006476809891344982,
                0.010855019667186275,
            ]),
            v3([
                0.0005427823542157942,
                -0.004567750194502947,
                -0.010299203812433128,
            ]),
            v3([
                -0.0017999748562130408,
                0.008831026526798992,
                0.010855019667186275,
            ]),
        ];
        let f = tetrahedron(&w).expect("a flat tetrahedron has no inside");
        assert!(f.dist2 > 1e-12, "{}", f.dist2);
    }

    /// The distance between two convex polygons in the plane (0 if they overlap): the
    /// separating-axis test over both edge sets, else the nearest vertex-edge pair.
    fn polygon_distance(p: &[[f64; 2]], q: &[[f64; 2]]) -> f64 {
        let edges = |poly: &[[f64; 2]]| {
            (0..poly.len())
                .map(|k| (poly[k], poly[(k + 1) % poly.len()]))
                .collect::<Vec<_>>()
        };
        let separated = edges(p).iter().chain(&edges(q)).any(|(a, b)| {
            let n = [b[1] - a[1], a[0] - b[0]];
            let side = |v: &[f64; 2]| n[0] * v[0] + n[1] * v[1];
            let (lo_p, hi_p) = p
                .iter()
                .map(side)
                .fold((f64::MAX, f64::MIN), |(l, h), x| (l.min(x), h.max(x)));
            let (lo_q, hi_q) = q
                .iter()
                .map(side)
                .fold((f64::MAX, f64::MIN), |(l, h), x| (l.min(x), h.max(x)));
            hi_p < lo_q || hi_q < lo_p
        });
        if !separated {
            return 0.0;
        }
        let to_segment = |v: [f64; 2], (a, b): ([f64; 2], [f64; 2])| {
            let d = [b[0] - a[0], b[1] - a[1]];
            let t = (((v[0] - a[0]) * d[0] + (v[1] - a[1]) * d[1]) / (d[0] * d[0] + d[1] * d[1]))
                .clamp(0.0, 1.0);
            (v[0] - a[0] - t * d[0]).hypot(v[1] - a[1] - t * d[1])
        };
        let one_way = |p: &[[f64; 2]], q: &[[f64; 2]]| {
            p.iter()
                .flat_map(|&v| edges(q).into_iter().map(move |e| to_segment(v, e)))
                .fold(f64::MAX, f64::min)
        };
        one_way(p, q).min(one_way(q, p))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]

        /// A box face parallel to the triangle (the box turned about the normal only,
        /// then both by one rotation), at gaps from 1 um to 1 mm: the exact distance (the
        /// box is a prism over its bottom square, so it is the hypotenuse of the gap and
        /// the footprints' distance in the plane), never `Overlap`.
        #[test]
        fn parallel_faces_are_never_touching(
            half in prop::array::uniform3(0.003f64..0.03),
            turn in -3.2f64..3.2,
            shift in prop::array::uniform2(-0.02f64..0.02),
            gap_exp in -6.0f64..-3.0,
            tri in prop::array::uniform3(prop::array::uniform2(-0.01f64..0.01)),
            view in prop::array::uniform3(-3.2f64..3.2),
        ) {
            // Everything turned by one rotation, so the faces are parallel up to round-off.
            let r = Rotation::from_rotation_x(view[0])
                * Rotation::from_rotation_y(view[1])
                * Rotation::from_rotation_z(view[2]);
            let gap = 10f64.powf(gap_exp);
            let unturned = corners(half, [0.0, 0.0, turn], [shift[0], shift[1], half[2] + gap]);
            let footprint: Vec<[f64; 2]> = [0usize, 1, 3, 2].iter().map(|&k| [unturned[k].x, unturned[k].y]).collect();
            let exact = polygon_distance(&footprint, &tri).hypot(gap);
            let a: Vec<Vector> = unturned.into_iter().map(|p| r * p).collect();
            let t: Vec<Vector> = tri.iter().map(|p| r * Vector::new(p[0], p[1], 0.0)).collect();
            match closest(&a, &t, None, None, f64::INFINITY).0 {
                Gjk::Closest(pa, pb) => prop_assert!(((pa - pb).length() - exact).abs() < 1e-12 + 1e-9 * exact,
                    "{} vs exact {exact}", (pa - pb).length()),
                other => prop_assert!(false, "{other:?}, exact {exact}"),
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]

        /// The cast's travel is parry's time of impact (to 1e-8 m of travel where the
        /// motion is not grazing), and `None` exactly where parry finds no impact.
        #[test]
        fn casts_match_parrys_time_of_impact(
            (a, t) in box_and_triangle(),
            dir in prop::array::uniform3(-1.0f64..1.0),
            gap in 0.0f64..2e-4,
        ) {
            let Some(u) = v3(dir).try_normalize() else { return Ok(()) };
            let hull = ConvexPolyhedron::from_convex_hull(&a).expect("hull");
            let tri = Triangle::new(t[0], t[1], t[2]);
            let options = parry3d_f64::query::ShapeCastOptions {
                max_time_of_impact: 0.2,
                target_distance: gap,
                stop_at_penetration: true,
                compute_impact_geometry_on_penetration: false,
            };
            let reference = query::cast_shapes(&Pose::IDENTITY, u, &hull, &Pose::IDENTITY, Vector::ZERO, &tri, options)
                .expect("cast")
                .map(|h| h.time_of_impact);
            let mine = cast(&a, u, &[t[0], t[1], t[2]], gap, 0.2);
            match (mine, reference) {
                (Some(0.0), Some(y)) => {
                    // Already within the gap at the start: both say so.
                    prop_assert!(parry_distance(&a, &t) <= gap + 1e-9 && y == 0.0, "travel 0 vs parry {y}");
                }
                (Some(x), Some(y)) => {
                    // Never past the target, and there when the approach is not grazing.
                    let moved: Vec<Vector> = a.iter().map(|&p| p + u * x).collect();
                    let at = parry_distance(&moved, &t);
                    prop_assert!(at >= gap - 1e-9, "travel {x} leaves {at} < gap {gap}");
                    prop_assert!((x - y).abs() < 1e-8 || at - gap < 1e-8, "travel {x} vs parry {y}");
                }
                (None, None) => {}
                (x, y) => {
                    // Disagreement only for a contact grazed at the very end of the range.
                    let far = a.iter().map(|&p| p + u * 0.2).collect::<Vec<_>>();
                    prop_assert!(parry_distance(&far, &t) < gap + 1e-6 || y.is_some_and(|y| y > 0.2 - 1e-6),
                        "mine {x:?} vs parry {y:?}");
                }
            }
        }
    }

    /// A box falling onto a 1 mm thin blade (a triangle seen edge on and one lying flat)
    /// stops at the gap: the cast cannot step through thin parts.
    #[test]
    fn a_cast_stops_at_a_thin_blade() {
        let a = corners([0.01, 0.01, 0.01], [0.0, 0.0, 0.0], [0.0, 0.0, 0.05]);
        let down = Vector::new(0.0, 0.0, -1.0);
        let flat = [
            Vector::new(-0.02, -0.02, 0.0),
            Vector::new(0.02, -0.02, 0.0),
            Vector::new(0.0, 0.03, 0.0),
        ];
        let travel = cast(&a, down, &flat, 5e-5, 1.0).expect("hits");
        assert!((travel - (0.04 - 5e-5)).abs() < 1e-12, "{travel}");
        let edge_on = [
            Vector::new(0.0, -0.05, 0.0),
            Vector::new(0.0, 0.05, 0.0),
            Vector::new(0.0005, 0.0, -0.001),
        ];
        let travel = cast(&a, down, &edge_on, 5e-5, 1.0).expect("hits");
        assert!((travel - (0.04 - 5e-5)).abs() < 1e-9, "{travel}");
        assert_eq!(cast(&a, -down, &flat, 5e-5, 1.0), None);
    }

    /// Overlapping shapes report `Overlap`.
    #[test]
    fn overlap_is_reported() {
        let a = corners([0.01, 0.01, 0.01], [0.1, 0.2, 0.3], [0.0, 0.0, 0.0]);
        let t = vec![
            Vector::new(-0.02, -0.02, 0.001),
            Vector::new(0.02, -0.02, 0.0),
            Vector::new(0.0, 0.03, -0.001),
        ];
        assert_eq!(closest(&a, &t, None, None, f64::INFINITY).0, Gjk::Overlap);
    }
}

//! The contact patch of two planar features (a face, an edge or a vertex of a link shape
//! and of an object triangle) seen along a separating direction: the corners of the
//! overlap of their projections, each with its point on either feature and the gap
//! between them along the direction.
//!
//! This is the clipping step of a polygonal-feature contact manifold (parry's
//! `PolygonalFeature::contacts`, which the tests compare against): a corner of one
//! feature whose projection lies inside the other's polygon gives a point, and so does
//! every crossing of an edge of one with an edge of the other. Here each side test is one
//! cross product, kept in a table so that the crossing tests reuse the inside tests'
//! products instead of solving every pair of lines. parry's clipping took about half of
//! the contacts phase's manifold time on the bench's sphere, a third of it in that
//! pairwise solve; with this one the contacts phase takes 13% fewer instructions.

use parry3d_f64::math::Vector;

/// A feature's corners (1 to 4, in order around it) in the frame the patch is built in.
#[derive(Debug, Clone, Copy)]
pub(super) struct Feature<'a> {
    /// Its corners.
    pub corners: &'a [Vector],
}

/// Up to four corners: what a feature can have.
const MAX_CORNERS: usize = 4;

/// Calls `point(on_a, on_b, gap)` for each point of the patch of features `a` and `b`
/// seen along the unit `n` (pointing from `a` to `b`): the corners of `a` inside `b`, then
/// those of `b` inside `a`, then each crossing of an edge of `b` with one of `a` (`b`'s
/// edges outer). `gap` is `(on_b - on_a) . n`. A feature with fewer than three corners
/// has no inside, and a polygon seen edge-on (its plane along `n`) gives no inside
/// points. Returns false, calling nothing, where either feature has no corners or more
/// than four.
pub(super) fn patch(
    a: Feature<'_>,
    b: Feature<'_>,
    n: Vector,
    mut point: impl FnMut(Vector, Vector, f64),
) -> bool {
    let (k, m) = (a.corners.len(), b.corners.len());
    if k == 0 || m == 0 || k > MAX_CORNERS || m > MAX_CORNERS {
        return false;
    }
    let (e1, e2) = n.any_orthonormal_pair();
    let flat = |p: &Vector| [p.dot(e1), p.dot(e2)];
    let mut pa = [[0.0; 2]; MAX_CORNERS];
    let mut pb = [[0.0; 2]; MAX_CORNERS];
    for (slot, p) in pa.iter_mut().zip(a.corners) {
        *slot = flat(p);
    }
    for (slot, p) in pb.iter_mut().zip(b.corners) {
        *slot = flat(p);
    }
    // side_ab[i][j]: where corner i of a lies from edge j of b (a cross product: its sign
    // is the side, and along an edge of a it changes linearly, which places a crossing).
    let side = |p: [f64; 2], q0: [f64; 2], q1: [f64; 2]| {
        (q1[0] - q0[0]) * (p[1] - q0[1]) - (q1[1] - q0[1]) * (p[0] - q0[0])
    };
    let mut side_ab = [[0.0; MAX_CORNERS]; MAX_CORNERS];
    let mut side_ba = [[0.0; MAX_CORNERS]; MAX_CORNERS];
    for i in 0..k {
        for j in 0..m {
            side_ab[i][j] = side(pa[i], pb[j], pb[(j + 1) % m]);
        }
    }
    for j in 0..m {
        for i in 0..k {
            side_ba[j][i] = side(pb[j], pa[i], pa[(i + 1) % k]);
        }
    }
    // Inside a polygon: no two nonzero sides differ in sign (on its boundary counts).
    let inside = |sides: &[f64]| {
        let mut sign = 0.0;
        for &s in sides {
            if sign == 0.0 {
                sign = s;
            } else if sign * s < 0.0 {
                return false;
            }
        }
        true
    };
    // A plane's normal (unscaled) and where along `n` a point of its projection lies on it.
    let plane = |c: &[Vector]| {
        let normal = (c[2] - c[1]).cross(c[0] - c[1]);
        let denom = normal.dot(n);
        // Seen edge-on there is no point of the plane above a point of the projection.
        (denom.abs() > 1e-12 * normal.length()).then_some((normal, denom))
    };
    if m > 2
        && let Some((normal, denom)) = plane(b.corners)
    {
        for (sides, &x) in side_ab.iter().zip(a.corners) {
            if inside(sides.get(..m).unwrap_or(&[])) {
                let gap = (b.corners[0] - x).dot(normal) / denom;
                point(x, x + n * gap, gap);
            }
        }
    }
    if k > 2
        && let Some((normal, denom)) = plane(a.corners)
    {
        for (sides, &y) in side_ba.iter().zip(b.corners) {
            if inside(sides.get(..k).unwrap_or(&[])) {
                let gap = (y - a.corners[0]).dot(normal) / denom;
                point(y - n * gap, y, gap);
            }
        }
    }
    // Edge i of a crosses edge j of b where each edge's ends lie strictly on either side
    // of the other's line; the sides' ratios place the crossing on both.
    for j in 0..m {
        let j1 = (j + 1) % m;
        for i in 0..k {
            let i1 = (i + 1) % k;
            let (s0, s1) = (side_ab[i][j], side_ab[i1][j]);
            let (r0, r1) = (side_ba[j][i], side_ba[j1][i]);
            if s0 * s1 < 0.0 && r0 * r1 < 0.0 {
                let t = s0 / (s0 - s1);
                let u = r0 / (r0 - r1);
                let x = a.corners[i] + (a.corners[i1] - a.corners[i]) * t;
                let y = b.corners[j] + (b.corners[j1] - b.corners[j]) * u;
                point(x, y, (y - x).dot(n));
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::math::Pose;
    use parry3d_f64::query::ContactManifold;
    use parry3d_f64::shape::{PackedFeatureId, PolygonalFeature};
    use proptest::prelude::*;

    fn v3(a: [f64; 3]) -> Vector {
        Vector::new(a[0], a[1], a[2])
    }

    /// parry's points for the same features (all in one frame: the identity pose).
    fn parrys(a: &[Vector], b: &[Vector], n: Vector) -> Vec<(Vector, Vector, f64)> {
        let feature = |c: &[Vector]| {
            let mut f = PolygonalFeature::default();
            for (slot, p) in f.vertices.iter_mut().zip(c) {
                *slot = *p;
            }
            f.num_vertices = c.len();
            f.vids = [PackedFeatureId::UNKNOWN; 4];
            f.eids = [PackedFeatureId::UNKNOWN; 4];
            f
        };
        let mut manifold: ContactManifold<(), ()> = ContactManifold::with_data(0, 0, ());
        PolygonalFeature::contacts(
            &Pose::IDENTITY,
            &Pose::IDENTITY,
            n,
            -n,
            &feature(a),
            &feature(b),
            &mut manifold,
            false,
        );
        manifold
            .points
            .iter()
            .map(|p| (p.local_p1, p.local_p2, p.dist))
            .collect()
    }

    fn mine(a: &[Vector], b: &[Vector], n: Vector) -> Vec<(Vector, Vector, f64)> {
        let mut out = Vec::new();
        assert!(patch(
            Feature { corners: a },
            Feature { corners: b },
            n,
            |x, y, g| out.push((x, y, g)),
        ));
        out
    }

    /// A convex polygon of `count` corners: points on an ellipse at rising angles, tilted.
    fn polygon(count: usize) -> impl Strategy<Value = Vec<Vector>> {
        (
            prop::collection::vec(0.0f64..1.0, count),
            prop::array::uniform3(-0.02f64..0.02),
            prop::array::uniform3(-0.5f64..0.5),
            0.002f64..0.03,
            0.002f64..0.03,
        )
            .prop_map(move |(mut angles, centre, tilt, rx, ry)| {
                angles.sort_by(f64::total_cmp);
                let c = v3(centre);
                let (u, w) = v3([1.0, tilt[0], tilt[1]])
                    .normalize()
                    .any_orthonormal_pair();
                angles
                    .iter()
                    .enumerate()
                    .map(|(i, t)| {
                        let a = std::f64::consts::TAU * (i as f64 + t * 0.9) / count as f64;
                        c + u * (rx * a.cos()) + w * (ry * a.sin()) + v3([0.0, 0.0, tilt[2] * 0.01])
                    })
                    .collect()
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// The same points as parry's clipping, in the same order, up to round-off.
        #[test]
        fn the_patch_is_parrys(
            k in 1usize..=4,
            m in 1usize..=4,
            seed_a in polygon(4),
            seed_b in polygon(4),
            dir in prop::array::uniform3(-1.0f64..1.0),
        ) {
            // Parry clips two edges with its own routine; that case is not ours.
            let m = if k == 2 && m == 2 { 3 } else { m };
            let Some(n) = v3(dir).try_normalize() else { return Ok(()) };
            let a = &seed_a[..k];
            let b: Vec<Vector> = seed_b[..m].iter().map(|p| *p + n * 0.003).collect();
            let theirs = parrys(a, &b, n);
            let ours = mine(a, &b, n);
            prop_assert_eq!(ours.len(), theirs.len(), "{:?} vs {:?}", ours, theirs);
            for ((x, y, g), (px, py, pg)) in ours.iter().zip(&theirs) {
                prop_assert!((*x - *px).length() < 1e-9, "{:?} vs {:?}", x, px);
                prop_assert!((*y - *py).length() < 1e-9, "{:?} vs {:?}", y, py);
                prop_assert!((g - pg).abs() < 1e-9, "{} vs {}", g, pg);
            }
        }
    }

    #[test]
    fn a_square_over_a_smaller_square_gives_its_corners_at_the_gap() {
        let sq = |h: f64, z: f64| {
            vec![
                v3([h, h, z]),
                v3([-h, h, z]),
                v3([-h, -h, z]),
                v3([h, -h, z]),
            ]
        };
        let (a, b) = (sq(0.02, 0.0), sq(0.01, 0.001));
        let out = mine(&a, &b, Vector::Z);
        assert_eq!(out.len(), 4);
        for ((x, y, g), c) in out.iter().zip(&b) {
            assert!((*y - *c).length() < 1e-15);
            assert!((*x - (*c - Vector::Z * 0.001)).length() < 1e-15);
            assert!((g - 0.001).abs() < 1e-15);
        }
        // Turned a quarter about z and shifted, the squares cross at eight edge points.
        let c = v3([0.012, 0.0, 0.001]);
        let b: Vec<Vector> = sq(0.01, 0.0).iter().map(|p| *p + c).collect();
        let out = mine(&a, &b, Vector::Z);
        // Two corners of b inside a, two crossings of b's edges along x = 0.02.
        assert_eq!(out.len(), 4, "{out:?}");
        assert!(out.iter().all(|(_, _, g)| (g - 0.001).abs() < 1e-15));
        assert!(!patch(
            Feature { corners: &[] },
            Feature { corners: &b },
            Vector::Z,
            |_, _, _| {}
        ));
    }
}

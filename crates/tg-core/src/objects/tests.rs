//! Checks every catalogue object for being a clean, closed, metric solid.

use std::collections::{HashMap, HashSet};
use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};

use super::*;

fn built(name: &str) -> Built {
    build_detailed(name).unwrap_or_else(|| panic!("{name} does not build"))
}

fn all() -> Vec<(&'static ObjectSpec, Built)> {
    catalogue().iter().map(|s| (s, built(s.name))).collect()
}

fn signed_volume(mesh: &TriMesh, tris: std::ops::Range<usize>) -> f64 {
    tris.map(|t| {
        let [a, b, c] = mesh.corners(t);
        a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
    })
    .sum()
}

fn unit_normal(mesh: &TriMesh, t: usize) -> Vector3<f64> {
    mesh.area_normal(t).normalize()
}

/// Every directed edge once, its reverse once; every vertex's link one cycle;
/// shells contiguous, vertex-disjoint, each of Euler characteristic 2.
fn check_topology(name: &str, b: &Built) {
    let m = &b.mesh;
    let nv = m.vertices.len();
    assert!(
        m.triangles.iter().flatten().all(|&i| (i as usize) < nv),
        "{name}: index out of range"
    );
    let mut covered = 0;
    for r in &b.shells {
        assert_eq!(r.start, covered, "{name}: shells not contiguous");
        covered = r.end;
    }
    assert_eq!(
        covered,
        m.triangles.len(),
        "{name}: shells do not cover the mesh"
    );

    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &m.triangles {
        assert!(
            t[0] != t[1] && t[1] != t[2] && t[0] != t[2],
            "{name}: repeated corner in {t:?}"
        );
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, c), &count) in &directed {
        assert_eq!(
            count, 1,
            "{name}: directed edge {a}->{c} used {count} times"
        );
        assert_eq!(
            directed.get(&(c, a)),
            Some(&1),
            "{name}: edge {a}-{c} is a border or inconsistently wound"
        );
    }

    // The link of each vertex: the edges opposite it, which must chain into one cycle.
    let mut link: Vec<HashMap<u32, u32>> = vec![HashMap::new(); nv];
    for t in &m.triangles {
        for k in 0..3 {
            let (v, a, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            assert!(
                link[v as usize].insert(a, c).is_none(),
                "{name}: vertex {v} is not manifold"
            );
        }
    }
    for (v, l) in link.iter().enumerate() {
        assert!(!l.is_empty(), "{name}: vertex {v} is unused");
        let start = *l.keys().next().unwrap();
        let (mut cur, mut steps) = (start, 0);
        loop {
            cur = *l
                .get(&cur)
                .unwrap_or_else(|| panic!("{name}: link of vertex {v} is open"));
            steps += 1;
            if cur == start {
                break;
            }
            assert!(
                steps <= l.len(),
                "{name}: link of vertex {v} does not close"
            );
        }
        assert_eq!(
            steps,
            l.len(),
            "{name}: vertex {v} is a pinch (link has several cycles)"
        );
    }

    let mut owner = vec![usize::MAX; nv];
    for (s, r) in b.shells.iter().enumerate() {
        let mut verts = HashSet::new();
        let mut edges = HashSet::new();
        for t in &m.triangles[r.clone()] {
            for k in 0..3 {
                let v = t[k] as usize;
                assert!(
                    owner[v] == usize::MAX || owner[v] == s,
                    "{name}: vertex {v} shared by shells"
                );
                owner[v] = s;
                verts.insert(v);
                let (a, c) = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
                edges.insert((a, c));
            }
        }
        let euler = verts.len() as i64 - edges.len() as i64 + r.len() as i64;
        assert_eq!(euler, 2, "{name}: shell {s} is not a topological sphere");
    }
}

/// The smallest distance between two distinct vertices (sweep along x).
fn min_vertex_distance(m: &TriMesh) -> f64 {
    let mut v: Vec<Point3<f64>> = m.vertices.clone();
    v.sort_by(|a, b| a.x.total_cmp(&b.x));
    let mut best = f64::INFINITY;
    for i in 0..v.len() {
        for j in i + 1..v.len() {
            if v[j].x - v[i].x >= best {
                break;
            }
            best = best.min((v[j] - v[i]).norm());
        }
    }
    best
}

/// Whether segment `pq` passes strictly through the interior of triangle `abc`
/// (touching, coplanar contact and shared boundaries do not count).
fn segment_pierces(p: Point3<f64>, q: Point3<f64>, [a, b, c]: [Point3<f64>; 3]) -> bool {
    const EPS: f64 = 1e-10;
    let n = (b - a).cross(&(c - a));
    let nn = n.norm();
    if nn == 0.0 {
        return false;
    }
    let n = n / nn;
    let (dp, dq) = (n.dot(&(p - a)), n.dot(&(q - a)));
    if !((dp > EPS && dq < -EPS) || (dp < -EPS && dq > EPS)) {
        return false;
    }
    let x = p + (q - p) * (dp / (dp - dq));
    [(a, b), (b, c), (c, a)].iter().all(|&(e0, e1)| {
        let e = e1 - e0;
        n.dot(&e.cross(&(x - e0))) / e.norm() > EPS
    })
}

/// A pair of triangles (not sharing a vertex) that cut through each other.
fn find_intersection(m: &TriMesh) -> Option<(usize, usize)> {
    let n = m.triangles.len();
    let boxes: Vec<(Point3<f64>, Point3<f64>)> = (0..n)
        .map(|t| {
            let [a, b, c] = m.corners(t);
            (a.inf(&b).inf(&c), a.sup(&b).sup(&c))
        })
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| boxes[a].0.x.total_cmp(&boxes[b].0.x));
    for (i, &s) in order.iter().enumerate() {
        for &t in &order[i + 1..] {
            if boxes[t].0.x > boxes[s].1.x {
                break;
            }
            let (bs, bt) = (boxes[s], boxes[t]);
            if bt.0.y > bs.1.y || bs.0.y > bt.1.y || bt.0.z > bs.1.z || bs.0.z > bt.1.z {
                continue;
            }
            let (ts, tt) = (m.triangles[s], m.triangles[t]);
            if ts.iter().any(|v| tt.contains(v)) {
                continue;
            }
            let (cs, ct) = (m.corners(s), m.corners(t));
            let cross = |from: [Point3<f64>; 3], into: [Point3<f64>; 3]| {
                (0..3).any(|k| segment_pierces(from[k], from[(k + 1) % 3], into))
            };
            if cross(cs, ct) || cross(ct, cs) {
                return Some((s, t));
            }
        }
    }
    None
}

/// Generalised winding number of `p` with respect to the triangles `tris`
/// (1 inside, 0 outside, 1/2 on the surface).
fn winding(m: &TriMesh, tris: std::ops::Range<usize>, p: Point3<f64>) -> f64 {
    tris.map(|t| {
        let [a, b, c] = m.corners(t).map(|v| v - p);
        let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
        let num = a.dot(&b.cross(&c));
        let den = la * lb * lc + a.dot(&b) * lc + b.dot(&c) * la + c.dot(&a) * lb;
        // A point in a triangle's plane sees no solid angle of it (on the
        // triangle itself the sign of zero would make it +-1/2).
        if num.abs() <= 1e-12 * la * lb * lc {
            0.0
        } else {
            2.0 * num.atan2(den)
        }
    })
    .sum::<f64>()
        / (4.0 * PI)
}

#[test]
fn every_object_is_a_closed_consistently_wound_manifold() {
    for (s, b) in all() {
        check_topology(s.name, &b);
    }
}

#[test]
fn every_shell_has_positive_volume() {
    for (s, b) in all() {
        for r in &b.shells {
            let v = signed_volume(&b.mesh, r.clone());
            assert!(v > 1e-8, "{}: shell {r:?} has signed volume {v}", s.name);
        }
    }
}

#[test]
fn no_degenerate_triangles() {
    for (s, b) in all() {
        let m = &b.mesh;
        for t in 0..m.triangles.len() {
            let [a, p, q] = m.corners(t);
            let longest = (p - a).norm().max((q - p).norm()).max((a - q).norm());
            let altitude = m.area_normal(t).norm() / longest;
            assert!(
                altitude > 5e-6,
                "{}: triangle {t} is a sliver (altitude {altitude} m)",
                s.name
            );
        }
    }
}

#[test]
fn no_duplicate_vertices() {
    for (s, b) in all() {
        let d = min_vertex_distance(&b.mesh);
        assert!(d > 2e-5, "{}: two vertices only {d} m apart", s.name);
    }
}

#[test]
fn no_self_intersections_and_no_nested_shells() {
    for (s, b) in all() {
        if let Some((t, u)) = find_intersection(&b.mesh) {
            panic!("{}: triangles {t} and {u} intersect", s.name);
        }
        // Touching shells leave vertices on each other's surface (winding 1/2);
        // a vertex inside another shell would have winding 1.
        for (i, ri) in b.shells.iter().enumerate() {
            for (j, rj) in b.shells.iter().enumerate() {
                if i == j {
                    continue;
                }
                let tris = &b.mesh.triangles[ri.clone()];
                let step = (tris.len() / 150).max(1);
                for t in tris.iter().step_by(step) {
                    let p = b.mesh.vertices[t[0] as usize];
                    let w = winding(&b.mesh, rj.clone(), p);
                    assert!(
                        w < 0.75,
                        "{}: a vertex of shell {i} is inside shell {j} (w = {w})",
                        s.name
                    );
                }
            }
        }
    }
}

#[test]
fn intersection_check_finds_a_planted_overlap() {
    // The check above must be able to fail: two overlapping copies of a part.
    let mut m = build("screwdriver").unwrap();
    let n = m.vertices.len() as u32;
    let shifted: Vec<_> = m
        .vertices
        .iter()
        .map(|p| p + Vector3::new(0.05, 0.001, 0.0))
        .collect();
    let tris: Vec<_> = m.triangles.iter().map(|t| t.map(|i| i + n)).collect();
    m.vertices.extend(shifted);
    m.triangles.extend(tris);
    assert!(find_intersection(&m).is_some());
    let one = 0..m.triangles.len() / 2;
    assert!(winding(&m, one.clone(), Point3::new(0.0, 0.0, 0.0)) > 0.99);
    assert!(winding(&m, one, Point3::new(0.0, 0.5, 0.0)).abs() < 1e-9);
}

#[test]
fn sizes_are_realistic() {
    // Bounding-box extents (x, y, z) in metres, from the real objects' sizes.
    let ranges: &[(&str, [f64; 3], [f64; 3])] = &[
        ("kitchen_knife", [0.28, 0.035, 0.012], [0.36, 0.06, 0.03]),
        ("paring_knife", [0.16, 0.018, 0.01], [0.23, 0.035, 0.025]),
        ("meat_cleaver", [0.25, 0.07, 0.015], [0.35, 0.12, 0.03]),
        ("dagger", [0.25, 0.05, 0.015], [0.40, 0.10, 0.05]),
        ("sword", [0.85, 0.12, 0.015], [1.10, 0.25, 0.06]),
        ("hammer", [0.28, 0.09, 0.018], [0.36, 0.14, 0.035]),
        ("mallet", [0.25, 0.08, 0.035], [0.35, 0.13, 0.055]),
        ("screwdriver", [0.18, 0.025, 0.025], [0.26, 0.04, 0.04]),
        ("axe", [0.35, 0.10, 0.02], [0.50, 0.18, 0.04]),
        ("wine_bottle", [0.28, 0.07, 0.07], [0.32, 0.08, 0.08]),
        ("beer_bottle", [0.20, 0.055, 0.055], [0.25, 0.065, 0.065]),
        ("water_bottle", [0.18, 0.06, 0.06], [0.23, 0.07, 0.07]),
        ("wine_glass", [0.17, 0.07, 0.07], [0.23, 0.10, 0.10]),
        ("mug", [0.08, 0.10, 0.075], [0.11, 0.13, 0.09]),
        ("spoon", [0.17, 0.035, 0.008], [0.21, 0.05, 0.03]),
        ("wooden_spoon", [0.27, 0.04, 0.008], [0.33, 0.06, 0.03]),
        ("spatula", [0.27, 0.06, 0.01], [0.33, 0.09, 0.04]),
        ("chess_pawn", [0.045, 0.028, 0.028], [0.06, 0.036, 0.036]),
        ("ice_cream_cone", [0.15, 0.055, 0.055], [0.19, 0.07, 0.07]),
        ("ice_cream_double", [0.18, 0.05, 0.05], [0.23, 0.07, 0.07]),
    ];
    assert_eq!(ranges.len(), catalogue().len());
    for &(name, lo, hi) in ranges {
        let (a, b) = build(name).unwrap().bbox().unwrap();
        let size = b - a;
        for k in 0..3 {
            assert!(
                size[k] >= lo[k] && size[k] <= hi[k],
                "{name}: extent {k} is {} m, expected {}..{}",
                size[k],
                lo[k],
                hi[k]
            );
        }
        assert!(
            nalgebra::center(&a, &b).coords.norm() < 1e-12,
            "{name}: not centred"
        );
    }
}

#[test]
fn triangle_counts_are_moderate() {
    for (s, b) in all() {
        let n = b.mesh.triangles.len();
        assert!((300..=10_000).contains(&n), "{}: {n} triangles", s.name);
    }
}

#[test]
fn builds_are_bit_identical() {
    for s in catalogue() {
        let (a, b) = (built(s.name), built(s.name));
        assert_eq!(a.mesh.triangles, b.mesh.triangles, "{}", s.name);
        assert_eq!(a.shells, b.shells, "{}", s.name);
        let bits = |m: &TriMesh| -> Vec<[u64; 3]> {
            m.vertices
                .iter()
                .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
                .collect()
        };
        assert_eq!(bits(&a.mesh), bits(&b.mesh), "{}", s.name);
    }
}

/// Included angle (degrees) between the two faces along each segment of each
/// cutting edge of `b`.
fn edge_angles(b: &Built) -> Vec<f64> {
    let m = &b.mesh;
    let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (t, tri) in m.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, c) = (tri[k], tri[(k + 1) % 3]);
            by_edge.entry((a.min(c), a.max(c))).or_default().push(t);
        }
    }
    let mut out = Vec::new();
    for chain in &b.cutting_edges {
        for w in chain.windows(2) {
            let ts = &by_edge[&(w[0].min(w[1]), w[0].max(w[1]))];
            assert_eq!(ts.len(), 2);
            let cos = unit_normal(m, ts[0])
                .dot(&unit_normal(m, ts[1]))
                .clamp(-1.0, 1.0);
            out.push(180.0 - cos.acos().to_degrees());
        }
    }
    out
}

#[test]
fn cutting_edges_are_sharp_wedges() {
    for name in [
        "kitchen_knife",
        "paring_knife",
        "meat_cleaver",
        "dagger",
        "sword",
        "axe",
    ] {
        let b = built(name);
        let angles = edge_angles(&b);
        assert!(
            angles.len() >= 10,
            "{name}: only {} edge segments",
            angles.len()
        );
        for &a in &angles {
            assert!(a > 8.0 && a < 40.0, "{name}: edge included angle {a} deg");
        }
        let mut sorted = angles.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        assert!(
            (15.0..=25.0).contains(&median),
            "{name}: median edge angle {median} deg"
        );
    }
    // Objects without an edge report none.
    assert!(built("mug").cutting_edges.is_empty());
}

#[test]
fn knife_faces_are_flat() {
    // Between neighbouring triangles of a blade's flat sides (normals near +-z)
    // the faces must not bend: the use-location curvature sees them as planes.
    for name in ["kitchen_knife", "paring_knife", "meat_cleaver"] {
        let b = built(name);
        let m = &b.mesh;
        let blade = b.shells[0].clone();
        let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
        for t in blade.clone() {
            let tri = m.triangles[t];
            for k in 0..3 {
                let (a, c) = (tri[k], tri[(k + 1) % 3]);
                by_edge.entry((a.min(c), a.max(c))).or_default().push(t);
            }
        }
        let mut checked = 0;
        for ts in by_edge.values() {
            let (n0, n1) = (unit_normal(m, ts[0]), unit_normal(m, ts[1]));
            if n0.z.abs() > 0.99 && n1.z.abs() > 0.99 && n0.z * n1.z > 0.0 {
                let bend = n0.dot(&n1).clamp(-1.0, 1.0).acos().to_degrees();
                assert!(bend < 1.5, "{name}: flat face bends by {bend} deg");
                checked += 1;
            }
        }
        assert!(checked > 100, "{name}: only {checked} flat-face edges");
    }
}

#[test]
fn catalogue_is_consistent() {
    let cat = catalogue();
    assert!(cat.len() >= 12);
    let names: HashSet<_> = cat.iter().map(|s| s.name).collect();
    assert_eq!(names.len(), cat.len(), "names are not unique");
    for split in [Split::Train, Split::Val, Split::Test] {
        let members: Vec<_> = cat.iter().filter(|s| s.split == split).collect();
        assert!(!members.is_empty(), "{split:?} is empty");
        // Every category is represented in every split.
        for c in cat.iter().map(|s| s.category) {
            assert!(
                members.iter().any(|s| s.category == c),
                "{split:?} lacks category {c}"
            );
        }
    }
    // The required objects are all present.
    for required in [
        "kitchen_knife",
        "meat_cleaver",
        "dagger",
        "sword",
        "hammer",
        "screwdriver",
        "axe",
        "wine_glass",
        "mug",
        "chess_pawn",
        "ice_cream_cone",
        "spatula",
        "spoon",
    ] {
        assert!(names.contains(required), "{required} missing");
    }
    assert!(cat.iter().any(|s| s.name.contains("bottle")));
    for s in cat {
        assert_eq!(spec_of(s.name), Some(s));
        assert!(!s.description.is_empty());
    }
    assert!(build("no_such_object").is_none());
    assert!(spec_of("no_such_object").is_none());
}

#[test]
fn split_serialises_lowercase() {
    assert_eq!(serde_json::to_string(&Split::Val).unwrap(), "\"val\"");
    let s: Split = serde_json::from_str("\"test\"").unwrap();
    assert_eq!(s, Split::Test);
    let json = serde_json::to_value(spec_of("mug").unwrap()).unwrap();
    assert_eq!(json["split"], "train");
    assert_eq!(json["category"], "container");
}

#[test]
fn mug_is_hollow_and_its_handle_stays_outside_the_body() {
    let b = built("mug");
    assert_eq!(b.shells.len(), 2);
    let m = &b.mesh;
    let (body, handle) = (b.shells[0].clone(), b.shells[1].clone());
    let y_max_body = m.triangles[body.clone()]
        .iter()
        .flatten()
        .map(|&i| m.vertices[i as usize].y)
        .fold(f64::MIN, f64::max);
    let y_min_handle = m.triangles[handle]
        .iter()
        .flatten()
        .map(|&i| m.vertices[i as usize].y)
        .fold(f64::MAX, f64::min);
    assert!(
        y_min_handle >= y_max_body - 1e-12,
        "handle dips into the body: {y_min_handle} < {y_max_body}"
    );
    // A cavity: the point on the axis at mid-height is outside the material.
    let body_vertices: Vec<Point3<f64>> = m.triangles[body.clone()]
        .iter()
        .flatten()
        .map(|&i| m.vertices[i as usize])
        .collect();
    let (lo, hi) = body_vertices
        .iter()
        .fold((body_vertices[0], body_vertices[0]), |(l, h), p| {
            (l.inf(p), h.sup(p))
        });
    let axis_mid = nalgebra::center(&lo, &hi);
    assert!(
        winding(m, body.clone(), axis_mid).abs() < 1e-6,
        "the mug has no cavity"
    );
    // ... while a point inside the wall is inside.
    let wall = axis_mid + Vector3::new(0.0, 0.0388, 0.0);
    assert!((winding(m, body.clone(), wall) - 1.0).abs() < 1e-6);
    // The handle's end faces lie on the body's +y facet plane and stay within a
    // millimetre of the round wall.
    let ends: Vec<Point3<f64>> = m.triangles[b.shells[1].clone()]
        .iter()
        .flatten()
        .map(|&i| m.vertices[i as usize])
        .filter(|p| p.y <= y_min_handle + 1e-12)
        .collect();
    assert!(ends.len() > 20, "the handle has no flat end faces");
    for p in &ends {
        // Distance from the axis beyond the facet plane: a bound on the gap.
        let radial = (p - axis_mid).yz().norm() - (y_max_body - axis_mid.y);
        assert!(
            radial < 1e-3,
            "handle end {p:?} is up to {radial} m off the wall"
        );
    }
    // Material volume of a 4.5 mm wall and 7.5 mm floor, well below the full cylinder.
    let v = signed_volume(m, body);
    let full = PI * 0.041f64.powi(2) * 0.095;
    assert!(v > 0.2 * full && v < 0.45 * full, "mug body volume {v}");
}

#[test]
fn wine_glass_bowl_is_hollow() {
    let b = built("wine_glass");
    let m = &b.mesh;
    let (lo, _) = m.bbox().unwrap();
    // 150 mm up the axis is inside the bowl's cavity, 50 mm up is in the stem.
    assert!(winding(m, b.shells[0].clone(), Point3::new(lo.x + 0.15, 0.0, 0.0)).abs() < 1e-6);
    assert!(
        (winding(m, b.shells[0].clone(), Point3::new(lo.x + 0.05, 0.0, 0.0)) - 1.0).abs() < 1e-6
    );
}

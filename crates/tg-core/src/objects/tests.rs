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

/// Objects designed as two touching parts, now fused into one shell.
const FUSED: [&str; 7] = [
    "kitchen_knife",
    "paring_knife",
    "meat_cleaver",
    "hammer",
    "mallet",
    "axe",
    "mug",
];

/// The genus of each object's surface: the mug's handle is a tube joined to the wall at both ends.
fn expected_genus(name: &str) -> i64 {
    i64::from(name == "mug")
}

/// Every directed edge once, its reverse once; every vertex's link one cycle;
/// one shell, connected through its (manifold) edges, of the expected genus.
fn check_topology(name: &str, b: &Built) {
    let m = &b.mesh;
    let nv = m.vertices.len();
    assert!(
        m.triangles.iter().flatten().all(|&i| (i as usize) < nv),
        "{name}: index out of range"
    );
    assert_eq!(
        b.shells,
        vec![0..m.triangles.len()],
        "{name}: not exactly one shell covering the mesh"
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

    // Connected through edges (each shared by exactly two faces, checked above),
    // not merely through vertices.
    let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (t, tri) in m.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, c) = (tri[k], tri[(k + 1) % 3]);
            by_edge.entry((a.min(c), a.max(c))).or_default().push(t);
        }
    }
    let mut seen = vec![false; m.triangles.len()];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(t) = stack.pop() {
        let tri = m.triangles[t];
        for k in 0..3 {
            let (a, c) = (tri[k], tri[(k + 1) % 3]);
            for &u in &by_edge[&(a.min(c), a.max(c))] {
                if !seen[u] {
                    seen[u] = true;
                    stack.push(u);
                }
            }
        }
    }
    assert!(
        seen.iter().all(|&s| s),
        "{name}: the faces fall apart into several edge-connected pieces"
    );
    let euler = nv as i64 - by_edge.len() as i64 + m.triangles.len() as i64;
    assert_eq!(
        euler,
        2 - 2 * expected_genus(name),
        "{name}: Euler characteristic {euler}, expected genus {}",
        expected_genus(name)
    );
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
    // Plain arithmetic: this runs millions of times in unoptimised test builds.
    let rel = |v: u32| {
        let q = &m.vertices[v as usize];
        [q.x - p.x, q.y - p.y, q.z - p.z]
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    m.triangles[tris]
        .iter()
        .map(|t| {
            let (a, b, c) = (rel(t[0]), rel(t[1]), rel(t[2]));
            let (la, lb, lc) = (dot(a, a).sqrt(), dot(b, b).sqrt(), dot(c, c).sqrt());
            let bxc = [
                b[1] * c[2] - b[2] * c[1],
                b[2] * c[0] - b[0] * c[2],
                b[0] * c[1] - b[1] * c[0],
            ];
            let num = dot(a, bxc);
            let den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb;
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
fn every_object_has_positive_volume() {
    for (s, b) in all() {
        let v = signed_volume(&b.mesh, 0..b.mesh.triangles.len());
        assert!(v > 1e-8, "{}: signed volume {v}", s.name);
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
fn no_self_intersections() {
    for (s, b) in all() {
        if let Some((t, u)) = find_intersection(&b.mesh) {
            panic!("{}: triangles {t} and {u} intersect", s.name);
        }
    }
}

/// The triangles among `tris` that are no boundary of the solid: a point just
/// outside along the normal is not outside (winding ~0), or a point just
/// inside is not inside (winding ~1).
fn internal_faces(m: &TriMesh, tris: impl IntoIterator<Item = usize>) -> Vec<usize> {
    // Far thinner than any wall of the objects, even near a blade's tip.
    const DELTA: f64 = 1e-7;
    let all = 0..m.triangles.len();
    tris.into_iter()
        .filter(|&t| {
            let [a, b, c] = m.corners(t);
            let centroid = Point3::from((a.coords + b.coords + c.coords) / 3.0);
            let n = unit_normal(m, t);
            let outside = winding(m, all.clone(), centroid + n * DELTA);
            let inside = winding(m, all.clone(), centroid - n * DELTA);
            outside.abs() > 0.01 || (inside - 1.0).abs() > 0.01
        })
        .collect()
}

/// The sorted corner positions of each triangle, to recognise faces across builds.
fn face_keys(m: &TriMesh) -> Vec<[[u64; 3]; 3]> {
    (0..m.triangles.len())
        .map(|t| {
            let mut k = m
                .corners(t)
                .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]);
            k.sort_unstable();
            k
        })
        .collect()
}

/// The faces of `a` that `b` does not have (same corner positions).
fn faces_not_in(a: &TriMesh, b: &TriMesh) -> Vec<usize> {
    let other: HashSet<_> = face_keys(b).into_iter().collect();
    face_keys(a)
        .into_iter()
        .enumerate()
        .filter(|(_, k)| !other.contains(k))
        .map(|(t, _)| t)
        .collect()
}

#[test]
fn no_internal_faces() {
    // A spread sample of every object, plus every face of a fused object that
    // its parts did not have (the re-triangulated contact patches and the
    // wall faces split at the outlines' crossings).
    for (s, b) in all() {
        let m = &b.mesh;
        let mut tris: Vec<usize> = (0..m.triangles.len())
            .step_by((m.triangles.len() / 200).max(1))
            .collect();
        if FUSED.contains(&s.name) {
            let parts = build_as(s.name, false).unwrap();
            let new = faces_not_in(m, &parts.mesh);
            assert!(new.len() >= 10, "{}: only {} new faces", s.name, new.len());
            tris.extend(new);
        }
        let bad = internal_faces(m, tris);
        assert!(
            bad.is_empty(),
            "{}: faces {bad:?} lie inside the solid",
            s.name
        );
    }
}

#[test]
fn touching_parts_have_internal_faces_that_the_check_finds() {
    // The check above must be able to fail: before fusion, the contact faces of
    // the touching parts lie inside the solid (the mug's parts only had a gap).
    for name in FUSED.iter().filter(|&&n| n != "mug") {
        let (parts, fused) = (build_as(name, false).unwrap(), built(name));
        assert_eq!(parts.shells.len(), 2, "{name}");
        let gone = faces_not_in(&parts.mesh, &fused.mesh);
        assert!(
            !internal_faces(&parts.mesh, gone).is_empty(),
            "{name}: the contact faces of the parts were not found inside"
        );
    }
}

#[test]
fn fused_objects_enclose_the_union_of_their_parts() {
    for name in FUSED {
        let (parts, fused) = (build_as(name, false).unwrap(), built(name));
        assert_eq!(
            parts.shells.len(),
            2,
            "{name}: the parts are not two shells"
        );
        let sum: f64 = parts
            .shells
            .iter()
            .map(|r| signed_volume(&parts.mesh, r.clone()))
            .sum();
        let v = signed_volume(&fused.mesh, 0..fused.mesh.triangles.len());
        if name == "mug" {
            // The parts did not touch everywhere: the handle's flat ends stood
            // up to 0.5 mm off the round wall. Fused, the ends reach the wall,
            // so the volume changes by at most the two end sections (elliptic,
            // 4.5 x 6.5 mm half-axes) times that gap.
            let bound = 2.0 * PI * 0.0045 * 0.0065 * 0.5e-3;
            assert!((v - sum).abs() <= bound, "mug: {v} vs parts {sum}");
        } else {
            // Touching parts: the removed contact faces came in coincident
            // opposite pairs, so only rounding differs.
            assert!(
                (v - sum).abs() <= 1e-12 * sum,
                "{name}: fused volume {v} vs parts {sum}"
            );
        }
    }
}

#[test]
fn repair_and_mass_pipeline_accepts_every_object_as_one_exact_solid() {
    for (s, b) in all() {
        let v = signed_volume(&b.mesh, 0..b.mesh.triangles.len());
        let mesh = crate::Mesh::from_trimesh(s.name, b.mesh).unwrap();
        let r = &mesh.report;
        assert!(r.watertight, "{}: not watertight after repair", s.name);
        assert_eq!(r.shells.len(), 1, "{}: {} shells", s.name, r.shells.len());
        assert_eq!(r.flipped_shells, 0, "{}: a shell was flipped", s.name);
        assert_eq!(r.faces_reoriented, 0, "{}: faces reoriented", s.name);
        assert_eq!(
            (r.boundary_edges, r.non_manifold_edges),
            (0, 0),
            "{}",
            s.name
        );
        let mp = crate::mass::mass_properties(&mesh, 1000.0).unwrap();
        assert_eq!(
            mp.method,
            crate::mass::MassMethod::Exact,
            "{}: {:?}",
            s.name,
            mp.warnings
        );
        assert!(
            (mp.volume_m3 - v).abs() <= 1e-9 * v,
            "{}: mass volume {} vs mesh volume {v}",
            s.name,
            mp.volume_m3
        );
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
        // The blade's faces: within 3 mm of its middle plane z = 0 (the
        // handles' sides are 8 mm and more from it).
        let blade =
            (0..m.triangles.len()).filter(|&t| m.corners(t).iter().all(|p| p.z.abs() < 3e-3));
        let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
        for t in blade {
            let tri = m.triangles[t];
            for k in 0..3 {
                let (a, c) = (tri[k], tri[(k + 1) % 3]);
                by_edge.entry((a.min(c), a.max(c))).or_default().push(t);
            }
        }
        let mut checked = 0;
        for ts in by_edge.values().filter(|ts| ts.len() == 2) {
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
fn mug_is_hollow_and_its_handle_joins_the_wall() {
    let b = built("mug");
    let m = &b.mesh;
    let all = 0..m.triangles.len();
    // The body is the part within the outer wall's radius of the axis; its
    // axis is the bounding box's centre line in y = z = 0 shifted by the
    // handle: find it from the body's lowest ring (all at -x).
    let (lo, hi) = m.bbox().unwrap();
    let r_out = 0.041;
    let axis_y = hi.y - 0.030 - 0.0045 - r_out * (PI / 48.0).cos();
    let axis = |x: f64| Point3::new(x, axis_y, 0.0);
    let mid = 0.5 * (lo.x + hi.x);
    // A cavity: the point on the axis at mid-height is outside the material ...
    assert!(
        winding(m, all.clone(), axis(mid)).abs() < 1e-6,
        "the mug has no cavity"
    );
    // ... while points inside the wall and the floor are inside.
    assert!(
        (winding(m, all.clone(), axis(mid) + Vector3::new(0.0, -0.0388, 0.0)) - 1.0).abs() < 1e-6
    );
    assert!((winding(m, all.clone(), axis(lo.x + 0.004)) - 1.0).abs() < 1e-6);
    // The handle: material in the tube's middle, a hole between it and the wall.
    let tube = Point3::new(lo.x + 0.052, hi.y - 0.0045, 0.0);
    assert!(
        (winding(m, all.clone(), tube) - 1.0).abs() < 1e-6,
        "no handle tube"
    );
    let gap = Point3::new(lo.x + 0.052, hi.y - 0.020, 0.0);
    assert!(
        winding(m, all.clone(), gap).abs() < 1e-6,
        "the handle has no opening"
    );
    // Every vertex lies on the body's surfaces of revolution or out on the
    // handle: none dips between the outer wall's cylinder and the handle.
    for p in &m.vertices {
        let r = (p.y - axis_y).hypot(p.z);
        assert!(
            r <= r_out + 1e-9 || p.y - axis_y > r_out * (PI / 48.0).cos() - 1e-9,
            "{p:?}"
        );
    }
    // The handle's ends sit on the wall: both end rings (20 vertices each) lie
    // on the outer cylinder, between the body's own vertex columns.
    let step = 2.0 * PI / 48.0;
    let on_wall = m
        .vertices
        .iter()
        .filter(|p| {
            let (dy, r) = (p.y - axis_y, (p.y - axis_y).hypot(p.z));
            let column = (p.z.atan2(dy) - 0.5 * step) / step;
            (r - r_out).abs() < 1e-12 && (column - column.round()).abs() > 1e-6
        })
        .count();
    assert_eq!(on_wall, 2 * 20, "handle end vertices on the wall");
    // Material volume of a 4.5 mm wall and 7.5 mm floor plus the handle, well
    // below the full cylinder.
    let v = signed_volume(m, all);
    let full = PI * r_out.powi(2) * 0.095;
    assert!(v > 0.2 * full && v < 0.45 * full, "mug volume {v}");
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

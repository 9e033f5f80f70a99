//! Mesh repair: weld coincident vertices, drop degenerate and duplicate faces,
//! find shells, make each shell's winding consistent and outward.
//!
//! Princeton Shape Benchmark models are often polygon soups: split vertices, open
//! shells, flipped or inconsistent winding. Repair never rejects such a mesh; it
//! fixes what can be fixed and says what it found, so that mass properties can
//! pick a method that is right for what is there.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::{Point3, Vector3};

use super::{MeshError, TriMesh};

/// The weld tolerance, relative to the bounding-box diagonal.
pub const WELD_TOLERANCE_REL: f64 = 1e-6;

/// A triangle whose doubled area is below this fraction of the squared diagonal is degenerate.
const DEGENERATE_AREA_REL: f64 = 1e-14;

/// One connected piece of the surface (triangles joined through shared edges).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Shell {
    /// Index of its first triangle: repair stores each shell's triangles contiguously.
    pub first_triangle: usize,
    /// Number of triangles.
    pub triangles: usize,
    /// Every edge is shared by exactly two of its triangles, wound oppositely.
    pub closed: bool,
    /// A consistent winding exists (false for a Moebius-like or non-manifold tangle).
    pub orientable: bool,
    /// Signed volume enclosed, in file units cubed (meaningful when closed).
    pub signed_volume: f64,
    /// The closed shell that immediately contains this one, if any.
    pub inside_of: Option<usize>,
    /// Partly inside and partly outside another closed shell.
    pub overlaps_another: bool,
    /// The file wound this shell inward (repair flipped it, or kept it as a cavity).
    pub inward_in_file: bool,
    /// A hollow inside another shell: wound inward, its volume counts negative.
    pub cavity: bool,
}

/// What repair found and changed.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RepairReport {
    /// Polygons read.
    pub polygons_in: usize,
    /// Polygons that were not simple in their plane and were fanned instead of ear-clipped.
    pub polygons_not_triangulated: usize,
    /// Vertices read.
    pub vertices_in: usize,
    /// Triangles after triangulation.
    pub triangles_in: usize,
    /// The weld tolerance used, in file units.
    pub weld_tolerance: f64,
    /// Vertices merged into another within the weld tolerance.
    pub welded_vertices: usize,
    /// Vertices no triangle used, removed.
    pub unreferenced_vertices_dropped: usize,
    /// Triangles with a repeated corner (after welding), removed.
    pub degenerate_faces_dropped: usize,
    /// Triangles with distinct corners but (almost) zero area, kept: they carry the
    /// surface's connectivity across T-junctions and add nothing to area or volume.
    pub zero_area_faces: usize,
    /// Triangles with the same three corners as an earlier one, removed.
    pub duplicate_faces_dropped: usize,
    /// Edges used by one triangle only (holes).
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Triangles flipped to agree with their neighbours.
    pub faces_reoriented: usize,
    /// Whole shells flipped so that they face outward.
    pub flipped_shells: usize,
    /// Every shell closed and orientable.
    pub watertight: bool,
    /// The connected pieces.
    pub shells: Vec<Shell>,
    /// Findings a user should know about.
    pub warnings: Vec<String>,
}

/// Repairs a triangle mesh (file units); fails only if nothing usable is left.
pub(crate) fn repair(name: &str, tri: TriMesh) -> Result<(TriMesh, RepairReport), MeshError> {
    let empty = |reason: &str| MeshError::Empty {
        name: name.to_string(),
        reason: reason.to_string(),
    };
    let mut report = RepairReport {
        vertices_in: tri.vertices.len(),
        triangles_in: tri.triangles.len(),
        ..Default::default()
    };
    if tri.triangles.is_empty() {
        return Err(empty("the file has no faces"));
    }
    if tri
        .triangles
        .iter()
        .flatten()
        .any(|&i| i as usize >= tri.vertices.len())
    {
        return Err(empty("a face refers to a vertex that does not exist"));
    }
    let Some((lo, hi)) = tri.bbox() else {
        return Err(empty("the file has no vertices"));
    };
    let diagonal = (hi - lo).norm();
    if !diagonal.is_finite() {
        return Err(empty("the coordinates are not finite"));
    }
    report.weld_tolerance = WELD_TOLERANCE_REL * diagonal;

    let (vertices, remap) = weld(&tri.vertices, report.weld_tolerance);
    report.welded_vertices = tri.vertices.len() - vertices.len();

    let min_area2 = DEGENERATE_AREA_REL * diagonal * diagonal;
    let mut seen: HashMap<[u32; 3], (u32, bool), Fx> =
        HashMap::with_capacity_and_hasher(tri.triangles.len(), Fx::default());
    let mut triangles = Vec::with_capacity(tri.triangles.len());
    for t in &tri.triangles {
        let [a, b, c] = t.map(|i| remap[i as usize]);
        if a == b || b == c || a == c {
            report.degenerate_faces_dropped += 1;
            continue;
        }
        let (pa, pb, pc) = (
            vertices[a as usize],
            vertices[b as usize],
            vertices[c as usize],
        );
        if (pb - pa).cross(&(pc - pa)).norm() <= min_area2 {
            report.zero_area_faces += 1;
        }
        // The same corners twice: wound alike, one is a copy; wound oppositely,
        // the two are a zero-thickness sheet that bounds nothing, so both go.
        let mut key = [a, b, c];
        key.sort_unstable();
        let even = cyclic_order_is_even([a, b, c]);
        match seen.get(&key).copied() {
            Some((slot, parity)) if parity == even || triangles[slot as usize] == [u32::MAX; 3] => {
                report.duplicate_faces_dropped += 1;
            }
            Some((slot, _)) => {
                triangles[slot as usize] = [u32::MAX; 3];
                report.duplicate_faces_dropped += 2;
            }
            None => {
                seen.insert(key, (triangles.len() as u32, even));
                triangles.push([a, b, c]);
            }
        }
    }
    triangles.retain(|t| t[0] != u32::MAX);
    if triangles.is_empty() || report.zero_area_faces == triangles.len() {
        return Err(empty("every face is degenerate"));
    }
    let (vertices, triangles, dropped) = compact(vertices, triangles);
    report.unreferenced_vertices_dropped = dropped;

    let mut mesh = TriMesh {
        vertices,
        triangles,
    };
    orient(&mut mesh, &mut report);
    nest(&mut mesh, &mut report);
    summarise(&mut report);
    Ok((mesh, report))
}

/// Whether `[a, b, c]` (distinct) is an even permutation of its sorted order.
fn cyclic_order_is_even([a, b, c]: [u32; 3]) -> bool {
    // Rotate the smallest to the front; the rest must then ascend.
    let (x, y) = if a < b && a < c {
        (b, c)
    } else if b < c {
        (c, a)
    } else {
        (a, b)
    };
    x < y
}

/// Merges vertices closer than `tol`; returns the kept positions and the old -> new map.
///
/// The first vertex of a cluster is kept exactly as read, so welding never moves a
/// vertex that had no twin.
fn weld(positions: &[Point3<f64>], tol: f64) -> (Vec<Point3<f64>>, Vec<u32>) {
    // Cells much larger than the tolerance: a point only has to look at a neighbour
    // cell along the axes where it lies within `tol` of its cell's border.
    let cell = (64.0 * tol).max(f64::MIN_POSITIVE);
    let tol2 = tol * tol;
    let mut heads: HashMap<[i64; 3], u32, Fx> =
        HashMap::with_capacity_and_hasher(positions.len(), Fx::default());
    let mut next: Vec<u32> = Vec::with_capacity(positions.len());
    let mut kept: Vec<Point3<f64>> = Vec::with_capacity(positions.len());
    let mut remap = Vec::with_capacity(positions.len());
    let key_of = |p: &Point3<f64>| {
        [
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        ]
    };
    for p in positions {
        let home = key_of(p);
        let mut offsets = [[0i64; 2]; 3];
        let mut spans = [1usize; 3];
        for axis in 0..3 {
            let frac = p[axis] / cell - home[axis] as f64;
            offsets[axis][0] = 0;
            if frac * cell < tol {
                offsets[axis][1] = -1;
                spans[axis] = 2;
            } else if (1.0 - frac) * cell < tol {
                offsets[axis][1] = 1;
                spans[axis] = 2;
            }
        }
        let mut found = None;
        'search: for i in 0..spans[0] {
            for j in 0..spans[1] {
                for k in 0..spans[2] {
                    let key = [
                        home[0] + offsets[0][i],
                        home[1] + offsets[1][j],
                        home[2] + offsets[2][k],
                    ];
                    let mut cursor = heads.get(&key).copied();
                    while let Some(r) = cursor {
                        if (kept[r as usize] - p).norm_squared() <= tol2 {
                            found = Some(r);
                            break 'search;
                        }
                        cursor = (next[r as usize] != u32::MAX).then(|| next[r as usize]);
                    }
                }
            }
        }
        let id = match found {
            Some(r) => r,
            None => {
                let r = kept.len() as u32;
                kept.push(*p);
                next.push(heads.insert(home, r).unwrap_or(u32::MAX));
                r
            }
        };
        remap.push(id);
    }
    (kept, remap)
}

/// Drops vertices no triangle uses; returns the mesh arrays and how many were dropped.
fn compact(
    vertices: Vec<Point3<f64>>,
    mut triangles: Vec<[u32; 3]>,
) -> (Vec<Point3<f64>>, Vec<[u32; 3]>, usize) {
    let mut new_index = vec![u32::MAX; vertices.len()];
    let mut kept = Vec::with_capacity(vertices.len());
    for t in &mut triangles {
        for i in t.iter_mut() {
            let slot = &mut new_index[*i as usize];
            if *slot == u32::MAX {
                *slot = kept.len() as u32;
                kept.push(vertices[*i as usize]);
            }
            *i = *slot;
        }
    }
    let dropped = vertices.len() - kept.len();
    (kept, triangles, dropped)
}

/// A half-edge record: the undirected edge key, its triangle and whether it runs low -> high.
#[derive(Clone, Copy)]
struct HalfEdge {
    key: u64,
    triangle: u32,
    forward: bool,
}

fn half_edges(triangles: &[[u32; 3]]) -> Vec<HalfEdge> {
    let mut edges = Vec::with_capacity(3 * triangles.len());
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let (lo, hi, forward) = if a < b { (a, b, true) } else { (b, a, false) };
            edges.push(HalfEdge {
                key: (u64::from(lo) << 32) | u64::from(hi),
                triangle: t as u32,
                forward,
            });
        }
    }
    edges.sort_unstable_by_key(|e| e.key);
    edges
}

/// Finds shells, makes each one's winding consistent and outward, and stores each
/// shell's triangles contiguously.
fn orient(mesh: &mut TriMesh, report: &mut RepairReport) {
    let n = mesh.triangles.len();
    let edges = half_edges(&mesh.triangles);
    // Manifold neighbours: (other triangle, same direction?) through edges shared by exactly two.
    let mut links: Vec<[(u32, bool); 3]> = vec![[(u32::MAX, false); 3]; n];
    let mut link_count = vec![0u8; n];
    let mut union = UnionFind::new(n);
    let mut group = 0;
    while group < edges.len() {
        let mut end = group + 1;
        while end < edges.len() && edges[end].key == edges[group].key {
            end += 1;
        }
        let members = &edges[group..end];
        match members {
            [_] => report.boundary_edges += 1,
            [a, b] => {
                let same = a.forward == b.forward;
                for (x, y) in [(a, b), (b, a)] {
                    let slot = &mut link_count[x.triangle as usize];
                    if let Some(l) = links[x.triangle as usize].get_mut(usize::from(*slot)) {
                        *l = (y.triangle, same);
                    }
                    *slot += 1;
                }
                union.join(a.triangle, b.triangle);
            }
            // Where more than two faces meet (shells touching along an edge), the
            // edge joins nothing: each face's own shell decides below whether its
            // uses of the edge balance.
            _ => report.non_manifold_edges += 1,
        }
        group = end;
    }

    // Shells in order of their first triangle, so the result is deterministic.
    let mut shell_of_root: HashMap<u32, usize, Fx> = HashMap::default();
    let shell_of: Vec<usize> = (0..n)
        .map(|t| {
            let root = union.find(t as u32);
            let next_id = shell_of_root.len();
            *shell_of_root.entry(root).or_insert(next_id)
        })
        .collect();
    let shell_count = shell_of_root.len();

    // Breadth-first propagation of a flip bit through manifold edges.
    let mut flip = vec![false; n];
    let mut visited = vec![false; n];
    let mut orientable = vec![true; shell_count];
    let mut queue = std::collections::VecDeque::new();
    for start in 0..n {
        if visited[start] {
            continue;
        }
        visited[start] = true;
        queue.push_back(start);
        while let Some(t) = queue.pop_front() {
            for &(u, same) in links[t].iter().take(usize::from(link_count[t].min(3))) {
                let u = u as usize;
                let want = flip[t] ^ same;
                if !visited[u] {
                    visited[u] = true;
                    flip[u] = want;
                    queue.push_back(u);
                } else if flip[u] != want {
                    orientable[shell_of[t]] = false;
                }
            }
        }
    }
    // Flip whichever side of each shell is the minority: fewer changes to the file.
    let mut flips_per_shell = vec![(0usize, 0usize); shell_count];
    for t in 0..n {
        let entry = &mut flips_per_shell[shell_of[t]];
        if flip[t] {
            entry.0 += 1;
        } else {
            entry.1 += 1;
        }
    }
    for t in 0..n {
        let (flipped, kept) = flips_per_shell[shell_of[t]];
        if flipped > kept {
            flip[t] = !flip[t];
        }
        if flip[t] {
            mesh.triangles[t].swap(1, 2);
            report.faces_reoriented += 1;
        }
    }

    // A shell is closed when, after orientation, each edge it uses is traversed as
    // often forward as backward by its own faces: then it bounds a volume and the
    // divergence theorem is exact on it.
    let mut closed = orientable.clone();
    let mut balance: Vec<(usize, i32)> = Vec::new();
    let mut group = 0;
    while group < edges.len() {
        let mut end = group + 1;
        while end < edges.len() && edges[end].key == edges[group].key {
            end += 1;
        }
        balance.clear();
        for e in &edges[group..end] {
            let s = shell_of[e.triangle as usize];
            let d = if e.forward ^ flip[e.triangle as usize] {
                1
            } else {
                -1
            };
            match balance.iter_mut().find(|(b, _)| *b == s) {
                Some(entry) => entry.1 += d,
                None => balance.push((s, d)),
            }
        }
        for &(s, b) in &balance {
            if b != 0 {
                closed[s] = false;
            }
        }
        group = end;
    }

    // Reorder triangles by shell, stable within a shell (a counting sort).
    let mut starts = vec![0usize; shell_count + 1];
    for &s in &shell_of {
        starts[s + 1] += 1;
    }
    for s in 0..shell_count {
        starts[s + 1] += starts[s];
    }
    let mut fill = starts.clone();
    let mut triangles = vec![[0u32; 3]; n];
    for (t, &s) in shell_of.iter().enumerate() {
        triangles[fill[s]] = mesh.triangles[t];
        fill[s] += 1;
    }
    mesh.triangles = triangles;
    let mut shells: Vec<Shell> = (0..shell_count)
        .map(|s| Shell {
            first_triangle: starts[s],
            triangles: starts[s + 1] - starts[s],
            closed: closed[s],
            orientable: orientable[s],
            signed_volume: 0.0,
            inside_of: None,
            overlaps_another: false,
            inward_in_file: false,
            cavity: false,
        })
        .collect();

    // Outward: a shell enclosing negative volume is inside out. Open shells are
    // judged about their own centroid, which is the best an open surface allows.
    for shell in &mut shells {
        let range = shell.first_triangle..shell.first_triangle + shell.triangles;
        let volume = signed_volume(mesh, range.clone());
        if volume < 0.0 {
            for t in &mut mesh.triangles[range] {
                t.swap(1, 2);
            }
            report.flipped_shells += 1;
            shell.inward_in_file = true;
            shell.signed_volume = -volume;
        } else {
            shell.signed_volume = volume;
        }
    }
    report.shells = shells;
}

/// Signed volume of a set of triangles, taken about their centroid (translation
/// invariant for closed shells, a stable orientation test for open ones).
fn signed_volume(mesh: &TriMesh, range: std::ops::Range<usize>) -> f64 {
    let triangles = &mesh.triangles[range];
    let mut centre = Vector3::zeros();
    for t in triangles {
        for &i in t {
            centre += mesh.vertices[i as usize].coords;
        }
    }
    centre /= (3 * triangles.len().max(1)) as f64;
    let centre = Point3::from(centre);
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize] - centre);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum()
}

/// Finds closed shells nested inside others (cavities stay cavities) and shells
/// that overlap, which make a plain sum of shell volumes wrong.
fn nest(mesh: &mut TriMesh, report: &mut RepairReport) {
    let shells = &report.shells;
    if shells.len() < 2 {
        return;
    }
    let boxes: Vec<(Point3<f64>, Point3<f64>)> = shells
        .iter()
        .map(|s| {
            let tris = &mesh.triangles[s.first_triangle..s.first_triangle + s.triangles];
            let first = mesh.vertices[tris[0][0] as usize];
            tris.iter().flatten().fold((first, first), |(lo, hi), &i| {
                let p = mesh.vertices[i as usize];
                (lo.inf(&p), hi.sup(&p))
            })
        })
        .collect();
    let crossing = crossing_shells(mesh, shells, &boxes);
    let mut updates = vec![(None::<usize>, f64::INFINITY, false); shells.len()];
    for (i, j) in &crossing {
        updates[*i].2 = true;
        updates[*j].2 = true;
    }
    for (i, inner) in shells.iter().enumerate() {
        // Surfaces that do not cross are nested or apart; a point of one may still
        // lie on the other where they touch (winding 1/2), so several probes are
        // taken and the most decided one answers.
        let step = (inner.triangles / 8).max(1);
        let probes: Vec<Point3<f64>> = (0..inner.triangles)
            .step_by(step)
            .take(8)
            .map(|k| {
                let [a, b, c] =
                    mesh.triangles[inner.first_triangle + k].map(|i| mesh.vertices[i as usize]);
                Point3::from((a.coords + b.coords + c.coords) / 3.0)
            })
            .collect();
        for (j, outer) in shells.iter().enumerate() {
            if i == j || !outer.closed || !boxes_overlap(&boxes[i], &boxes[j]) {
                continue;
            }
            if crossing.contains(&(i.min(j), i.max(j))) {
                continue;
            }
            let range = outer.first_triangle..outer.first_triangle + outer.triangles;
            let winding = probes
                .iter()
                .map(|p| winding_number(mesh, range.clone(), p))
                .fold(0.5, |best: f64, w| {
                    if (w - 0.5).abs() > (best - 0.5).abs() {
                        w
                    } else {
                        best
                    }
                });
            // The innermost container is the smallest one.
            if winding > 0.5 && outer.signed_volume < updates[i].1 {
                updates[i].0 = Some(j);
                updates[i].1 = outer.signed_volume;
            }
        }
    }
    for (shell, (inside_of, _, overlaps)) in report.shells.iter_mut().zip(updates) {
        shell.inside_of = inside_of;
        shell.overlaps_another = overlaps;
    }
    // A shell at odd nesting depth that the file wound inward is a hollow: keep it
    // so (its volume then subtracts). One wound outward there is material inside
    // material, which mass properties must treat as a union.
    for i in 0..report.shells.len() {
        let mut depth = 0;
        let mut cursor = report.shells[i].inside_of;
        while let Some(j) = cursor {
            depth += 1;
            if depth > report.shells.len() {
                break;
            }
            cursor = report.shells[j].inside_of;
        }
        let shell = &mut report.shells[i];
        if depth % 2 == 1 && shell.inward_in_file && shell.closed {
            shell.cavity = true;
            shell.signed_volume = -shell.signed_volume;
            report.flipped_shells -= 1;
            for t in
                &mut mesh.triangles[shell.first_triangle..shell.first_triangle + shell.triangles]
            {
                t.swap(1, 2);
            }
        }
    }
}

fn boxes_overlap(a: &(Point3<f64>, Point3<f64>), b: &(Point3<f64>, Point3<f64>)) -> bool {
    (0..3).all(|k| a.0[k] <= b.1[k] && b.0[k] <= a.1[k])
}

/// Pairs `(i, j)`, `i < j`, of shells whose surfaces properly cross: an edge of
/// one passes through a triangle of the other. Shells that only touch (share a
/// face plane or a line) do not count.
fn crossing_shells(
    mesh: &TriMesh,
    shells: &[Shell],
    boxes: &[(Point3<f64>, Point3<f64>)],
) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    let n = mesh.triangles.len();
    let any_overlap = (0..shells.len())
        .any(|i| (i + 1..shells.len()).any(|j| boxes_overlap(&boxes[i], &boxes[j])));
    if !any_overlap {
        return pairs;
    }
    let mut shell_of = vec![0usize; n];
    for (s, shell) in shells.iter().enumerate() {
        shell_of[shell.first_triangle..shell.first_triangle + shell.triangles].fill(s);
    }
    // A uniform grid with about one cell per triangle edge length.
    let mut edge_sum = 0.0;
    for t in &mesh.triangles {
        edge_sum += (mesh.vertices[t[1] as usize] - mesh.vertices[t[0] as usize]).norm();
    }
    let cell = (2.0 * edge_sum / n as f64).max(f64::MIN_POSITIVE);
    let key = |p: &Point3<f64>| [0, 1, 2].map(|k| (p[k] / cell).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<u32>, Fx> = HashMap::default();
    for (ti, t) in mesh.triangles.iter().enumerate() {
        let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
        let (lo, hi) = (key(&a.inf(&b).inf(&c)), key(&a.sup(&b).sup(&c)));
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    grid.entry([x, y, z]).or_default().push(ti as u32);
                }
            }
        }
    }
    let mut found = std::collections::BTreeSet::new();
    for (ti, t) in mesh.triangles.iter().enumerate() {
        let si = shell_of[ti];
        for k in 0..3 {
            let (p, q) = (
                mesh.vertices[t[k] as usize],
                mesh.vertices[t[(k + 1) % 3] as usize],
            );
            let (lo, hi) = (key(&p.inf(&q)), key(&p.sup(&q)));
            for x in lo[0]..=hi[0] {
                for y in lo[1]..=hi[1] {
                    for z in lo[2]..=hi[2] {
                        let Some(cands) = grid.get(&[x, y, z]) else {
                            continue;
                        };
                        for &u in cands {
                            let sj = shell_of[u as usize];
                            if sj == si || found.contains(&(si.min(sj), si.max(sj))) {
                                continue;
                            }
                            let tri = mesh.triangles[u as usize].map(|i| mesh.vertices[i as usize]);
                            if segment_crosses_triangle(&p, &q, &tri) {
                                found.insert((si.min(sj), si.max(sj)));
                            }
                        }
                    }
                }
            }
        }
    }
    pairs.extend(found);
    pairs
}

/// Whether segment `pq` passes strictly through the interior of triangle `abc`.
fn segment_crosses_triangle(
    p: &Point3<f64>,
    q: &Point3<f64>,
    [a, b, c]: &[Point3<f64>; 3],
) -> bool {
    let n = (b - a).cross(&(c - a));
    let scale = n.norm() * (q - p).norm();
    let eps = 1e-9 * scale;
    let (dp, dq) = (n.dot(&(p - a)), n.dot(&(q - a)));
    if !((dp > eps && dq < -eps) || (dp < -eps && dq > eps)) {
        return false;
    }
    let d = q - p;
    let side = |x: &Point3<f64>, y: &Point3<f64>| d.dot(&(x - p).cross(&(y - p)));
    let (s1, s2, s3) = (side(a, b), side(b, c), side(c, a));
    let tol = 1e-9 * scale * (b - a).norm().max((c - a).norm());
    (s1 > tol && s2 > tol && s3 > tol) || (s1 < -tol && s2 < -tol && s3 < -tol)
}

/// The winding number of a set of outward triangles about `p` (1 inside a closed
/// shell, 0 outside), by summing solid angles (Van Oosterom and Strackee).
pub(crate) fn winding_number(
    mesh: &TriMesh,
    range: std::ops::Range<usize>,
    p: &Point3<f64>,
) -> f64 {
    let mut total = 0.0;
    for t in &mesh.triangles[range] {
        let [a, b, c] = t.map(|i| mesh.vertices[i as usize] - p);
        let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
        if la == 0.0 || lb == 0.0 || lc == 0.0 {
            // On the surface: count it as inside by half, the usual convention.
            return 0.5;
        }
        let numerator = a.dot(&b.cross(&c));
        let denominator = la * lb * lc + a.dot(&b) * lc + b.dot(&c) * la + c.dot(&a) * lb;
        total += 2.0 * numerator.atan2(denominator);
    }
    total / (4.0 * std::f64::consts::PI)
}

/// Final flags and warnings from the shell findings.
fn summarise(report: &mut RepairReport) {
    report.watertight = report.shells.iter().all(|s| s.closed);
    let open = report.shells.iter().filter(|s| !s.closed).count();
    if open > 0 {
        report.warnings.push(format!(
            "{open} of {} shells are open ({} boundary edges, {} non-manifold edges): not a closed solid",
            report.shells.len(),
            report.boundary_edges,
            report.non_manifold_edges
        ));
    }
    let bad = report.shells.iter().filter(|s| !s.orientable).count();
    if bad > 0 {
        report
            .warnings
            .push(format!("{bad} shells have no consistent winding"));
    }
    let overlapping = report.shells.iter().filter(|s| s.overlaps_another).count();
    if overlapping > 0 {
        report
            .warnings
            .push(format!("{overlapping} shells intersect another shell"));
    }
    if report.faces_reoriented > 0 {
        report.warnings.push(format!(
            "{} faces had inconsistent winding and were flipped",
            report.faces_reoriented
        ));
    }
    if report.flipped_shells > 0 {
        report.warnings.push(format!(
            "{} shells were inside out and were flipped",
            report.flipped_shells
        ));
    }
    if report.polygons_not_triangulated > 0 {
        report.warnings.push(format!(
            "{} polygons were not simple and were fanned",
            report.polygons_not_triangulated
        ));
    }
}

/// Disjoint sets over triangle indices, with path halving.
struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
        }
    }

    fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    fn join(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            // The smaller index wins, keeping roots deterministic.
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.parent[hi as usize] = lo;
        }
    }
}

/// A fast, deterministic hasher for integer keys (multiply-rotate, as FxHash).
#[derive(Default, Clone, Copy)]
pub(crate) struct FxHasher {
    hash: u64,
}

impl Hasher for FxHasher {
    fn finish(&self) -> u64 {
        self.hash
    }

    fn write(&mut self, bytes: &[u8]) {
        // Slices of integers (array keys) arrive as raw bytes: take 8 at a time.
        let mut chunks = bytes.chunks_exact(8);
        for chunk in &mut chunks {
            let mut word = [0u8; 8];
            word.copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(word));
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut word = [0u8; 8];
            word[..rest.len()].copy_from_slice(rest);
            self.write_u64(u64::from_le_bytes(word));
        }
    }

    fn write_u32(&mut self, i: u32) {
        self.write_u64(u64::from(i));
    }

    fn write_u128(&mut self, i: u128) {
        self.write_u64(i as u64);
        self.write_u64((i >> 64) as u64);
    }

    fn write_i64(&mut self, i: i64) {
        self.write_u64(i as u64);
    }

    fn write_u64(&mut self, i: u64) {
        self.hash = (self.hash.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }
}

/// `HashMap` state using [`FxHasher`].
pub(crate) type Fx = BuildHasherDefault<FxHasher>;

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube with split corners (24 vertices, 12 triangles), outward.
    pub(crate) fn split_cube() -> TriMesh {
        let corners = [
            [0., 0., 0.],
            [1., 0., 0.],
            [1., 1., 0.],
            [0., 1., 0.],
            [0., 0., 1.],
            [1., 0., 1.],
            [1., 1., 1.],
            [0., 1., 1.],
        ];
        let quads = [
            [0, 3, 2, 1],
            [4, 5, 6, 7],
            [0, 1, 5, 4],
            [1, 2, 6, 5],
            [2, 3, 7, 6],
            [3, 0, 4, 7],
        ];
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for q in quads {
            let base = vertices.len() as u32;
            for &c in &q {
                let [x, y, z] = corners[c];
                vertices.push(Point3::new(x, y, z));
            }
            triangles.push([base, base + 1, base + 2]);
            triangles.push([base, base + 2, base + 3]);
        }
        TriMesh {
            vertices,
            triangles,
        }
    }

    #[test]
    fn split_cube_is_welded_and_watertight() {
        let (mesh, report) = repair("cube", split_cube()).unwrap();
        assert_eq!(mesh.vertices.len(), 8);
        assert_eq!(report.welded_vertices, 16);
        assert!(report.watertight);
        assert_eq!(report.shells.len(), 1);
        assert!((report.shells[0].signed_volume - 1.0).abs() < 1e-12);
        assert_eq!(report.flipped_shells, 0);
        assert_eq!(report.faces_reoriented, 0);
    }

    #[test]
    fn inside_out_cube_is_flipped() {
        let mut cube = split_cube();
        for t in &mut cube.triangles {
            t.swap(1, 2);
        }
        let (_, report) = repair("cube", cube).unwrap();
        assert_eq!(report.flipped_shells, 1);
        assert!((report.shells[0].signed_volume - 1.0).abs() < 1e-12);
    }

    #[test]
    fn inconsistent_faces_are_reoriented() {
        let mut cube = split_cube();
        cube.triangles[3].swap(1, 2);
        cube.triangles[7].swap(0, 1);
        let (mesh, report) = repair("cube", cube).unwrap();
        assert_eq!(report.faces_reoriented, 2);
        assert!(report.watertight);
        let volume: f64 = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| mesh.vertices[i as usize].coords);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum();
        assert!((volume - 1.0).abs() < 1e-12);
    }

    #[test]
    fn degenerate_duplicate_and_open_are_reported() {
        let mut cube = split_cube();
        cube.triangles.push(cube.triangles[0]);
        cube.vertices.push(Point3::new(0.5, 0.5, 0.5));
        let v = cube.vertices.len() as u32 - 1;
        cube.triangles.push([v, v, 0]);
        cube.triangles.remove(1);
        let (_, report) = repair("cube", cube).unwrap();
        assert_eq!(report.duplicate_faces_dropped, 1);
        assert_eq!(report.degenerate_faces_dropped, 1);
        assert_eq!(report.unreferenced_vertices_dropped, 1);
        assert!(!report.watertight);
        assert_eq!(report.boundary_edges, 3);
        assert!(!report.warnings.is_empty());
    }

    #[test]
    fn nested_and_separate_shells_are_found() {
        let outer = split_cube();
        let mut mesh = outer.clone();
        let shift = |m: &TriMesh, s: f64, o: f64, base: u32| {
            (
                m.vertices
                    .iter()
                    .map(|p| Point3::new(p.x * s + o, p.y * s + o, p.z * s + o))
                    .collect::<Vec<_>>(),
                m.triangles
                    .iter()
                    .map(|t| t.map(|i| i + base))
                    .collect::<Vec<_>>(),
            )
        };
        let (v, t) = shift(&outer, 0.5, 0.25, mesh.vertices.len() as u32);
        mesh.vertices.extend(v);
        mesh.triangles.extend(t);
        let (v, t) = shift(&outer, 1.0, 5.0, mesh.vertices.len() as u32);
        mesh.vertices.extend(v);
        mesh.triangles.extend(t);
        let (_, report) = repair("nested", mesh).unwrap();
        assert_eq!(report.shells.len(), 3);
        assert_eq!(report.shells[1].inside_of, Some(0));
        assert_eq!(report.shells[0].inside_of, None);
        assert_eq!(report.shells[2].inside_of, None);
        assert!(report.shells.iter().all(|s| !s.overlaps_another));
    }

    #[test]
    fn overlapping_shells_are_flagged() {
        let cube = split_cube();
        let mut mesh = cube.clone();
        let base = mesh.vertices.len() as u32;
        mesh.vertices.extend(
            cube.vertices
                .iter()
                .map(|p| Point3::new(p.x + 0.5, p.y + 0.25, p.z + 0.25)),
        );
        mesh.triangles
            .extend(cube.triangles.iter().map(|t| t.map(|i| i + base)));
        let (_, report) = repair("overlap", mesh).unwrap();
        assert!(report.shells.iter().all(|s| s.overlaps_another));
        assert!(report.warnings.iter().any(|w| w.contains("intersect")));
    }

    #[test]
    fn crossing_bars_are_flagged_though_no_vertex_is_inside() {
        let bar = |lo: [f64; 3], hi: [f64; 3], base: u32| {
            let cube = split_cube();
            let v: Vec<Point3<f64>> = cube
                .vertices
                .iter()
                .map(|p| {
                    Point3::new(
                        lo[0] + p.x * (hi[0] - lo[0]),
                        lo[1] + p.y * (hi[1] - lo[1]),
                        lo[2] + p.z * (hi[2] - lo[2]),
                    )
                })
                .collect();
            let t: Vec<[u32; 3]> = cube.triangles.iter().map(|t| t.map(|i| i + base)).collect();
            (v, t)
        };
        let (mut vertices, mut triangles) = bar([0., 1., 0.], [3., 2., 1.], 0);
        let (v, t) = bar([1., 0., -0.5], [2., 3., 1.5], vertices.len() as u32);
        vertices.extend(v);
        triangles.extend(t);
        let (_, report) = repair(
            "cross",
            TriMesh {
                vertices,
                triangles,
            },
        )
        .unwrap();
        assert_eq!(report.shells.len(), 2);
        assert!(
            report
                .shells
                .iter()
                .all(|s| s.overlaps_another && s.inside_of.is_none())
        );
    }

    #[test]
    fn touching_boxes_do_not_overlap() {
        let cube = split_cube();
        let mut mesh = cube.clone();
        let base = mesh.vertices.len() as u32;
        mesh.vertices.extend(
            cube.vertices
                .iter()
                .map(|p| Point3::new(p.x + 1.0, p.y + 0.5, p.z)),
        );
        mesh.triangles
            .extend(cube.triangles.iter().map(|t| t.map(|i| i + base)));
        let (_, report) = repair("touch", mesh).unwrap();
        assert!(
            report
                .shells
                .iter()
                .all(|s| !s.overlaps_another && s.inside_of.is_none())
        );
    }

    #[test]
    fn opposite_twins_both_go_and_parity_is_right() {
        assert!(
            cyclic_order_is_even([1, 2, 3])
                && cyclic_order_is_even([2, 3, 1])
                && cyclic_order_is_even([3, 1, 2])
        );
        assert!(
            !cyclic_order_is_even([1, 3, 2])
                && !cyclic_order_is_even([3, 2, 1])
                && !cyclic_order_is_even([2, 1, 3])
        );
        let mut cube = split_cube();
        // A sheet: one face and its reverse, dangling off the cube.
        let n = cube.vertices.len() as u32;
        cube.vertices.extend([
            Point3::new(2., 0., 0.),
            Point3::new(3., 0., 0.),
            Point3::new(2., 1., 0.),
        ]);
        cube.triangles.push([n, n + 1, n + 2]);
        cube.triangles.push([n, n + 2, n + 1]);
        let (_, report) = repair("sheet", cube).unwrap();
        assert_eq!(report.duplicate_faces_dropped, 2);
        assert!(report.watertight);
        assert_eq!(report.shells.len(), 1);
    }

    #[test]
    fn weld_respects_the_tolerance() {
        let p = |x: f64| Point3::new(x, 0.0, 0.0);
        let (kept, remap) = weld(&[p(0.0), p(0.5e-6), p(2e-6), p(1.0)], 1e-6);
        assert_eq!(kept.len(), 3);
        assert_eq!(remap, vec![0, 0, 1, 2]);
    }

    #[test]
    fn empty_input_is_an_error() {
        assert!(repair("empty", TriMesh::default()).is_err());
        let all_degenerate = TriMesh {
            vertices: vec![Point3::origin(); 3],
            triangles: vec![[0, 1, 2]],
        };
        assert!(matches!(
            repair("x", all_degenerate),
            Err(MeshError::Empty { .. })
        ));
    }

    #[test]
    fn winding_number_inside_and_outside() {
        let (mesh, _) = repair("cube", split_cube()).unwrap();
        let all = 0..mesh.triangles.len();
        assert!(
            (winding_number(&mesh, all.clone(), &Point3::new(0.3, 0.6, 0.2)) - 1.0).abs() < 1e-9
        );
        assert!(winding_number(&mesh, all, &Point3::new(1.3, 0.6, 0.2)).abs() < 1e-9);
    }
}

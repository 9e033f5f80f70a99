//! A bounding-volume tree over the object's triangles for the closing phase's distance
//! queries and the contact search: each node bounds its triangles by an axis-aligned box
//! *and* a slab along the node's mean normal.
//!
//! Why not only parry's tree: near contact a flat link face lies almost tangent to a
//! finely tessellated surface, and an axis-aligned box around a tilted surface patch
//! pokes out towards the face by up to the patch's size, so a box bound prunes nothing
//! within millimetres of the contact and the searches open hundreds of nodes. The slab
//! `lo <= n . x <= hi` of a smooth patch is only its sagitta thick, so along `n` the
//! bound is nearly the patch's true distance. Along a direction tilted from `n` (a link
//! face over a patch beside its contact) the slab's box corners still stand out by the
//! sagitta; on a doubly curved patch a ball fitted to it, cut by the slab's lower side
//! (a cap over the patch), follows the dome there, so such nodes of 16 or more triangles
//! also keep one (on the bench's sphere, with exact searches near contact, it cut the
//! node bounds per grasp from about 3,670 to 1,520; on cylinders and flat parts no ball
//! fits and the boxes stand).

use parry3d_f64::math::Vector;

/// Triangles per leaf at most. Eight measured fastest of 2, 4, 8, 12 and 16 on the grasp
/// timing (a leaf's triangles get a cheap separating-axis test each before any GJK, so
/// larger leaves trade node bounds, the costlier test, for triangle tests).
const LEAF_SIZE: usize = 8;

/// The deepest a tree can get (median splits halve the triangle count at each level).
pub(super) const MAX_DEPTH: usize = 64;

/// One node: its bounds and either two children or a run of triangles.
#[derive(Debug, Clone, Copy)]
pub(super) struct Node {
    /// The axis-aligned box of the node's triangles.
    pub mins: Vector,
    /// Its upper corner.
    pub maxs: Vector,
    /// An oriented box of the node's triangles: its orthonormal axes, the first along
    /// the triangles' mean normal (so the box is a thin slab for a smooth patch).
    pub axes: [Vector; 3],
    /// The box's centre along each of its axes (the middle of its extent there).
    pub mid: [f64; 3],
    /// Its half extent along each of its axes.
    pub half: [f64; 3],
    /// Leaf: the first index into [`SurfaceTree::order`]; inner node: the left child
    /// (the right one follows it).
    first: u32,
    /// Leaf: the triangle count (at least 1); inner node: 0.
    count: u32,
    /// A cap over the node's patch holding its triangles (none below
    /// [`BALL_MIN_TRIANGLES`] or where no ball fits, see [`fit_ball`]).
    pub cap: Option<Cap>,
}

/// A ball holding a node's triangles cut by its slab's lower side `n . x >= lo`
/// (`n = axes[0]`): a cap over the patch.
#[derive(Debug, Clone, Copy)]
pub(super) struct Cap {
    /// The ball's centre.
    pub centre: Vector,
    /// Its radius.
    pub radius: f64,
    /// The side's height above the centre along `n` (negative below).
    height: f64,
    /// The radius of the circle where the side cuts the ball.
    rim: f64,
}

impl Cap {
    /// An interval holding `x . u` over the cap (`u` a unit vector, `along` its component
    /// `n . u`). The largest `x . u` is the ball's, where that point clears the side, else
    /// on the circle where the side cuts the ball; the smallest likewise along `-u`.
    #[inline]
    pub fn project(&self, u: Vector, along: f64) -> (f64, f64) {
        let mid = self.centre.dot(u);
        let (h, r, rho) = (self.height, self.rim, self.radius);
        let (up, down) = (rho * along >= h, -rho * along >= h);
        if up && down {
            return (mid - rho, mid + rho);
        }
        let rim = r * (1.0 - along * along).max(0.0).sqrt();
        let hi = if up { mid + rho } else { mid + h * along + rim };
        let lo = if down {
            mid - rho
        } else {
            mid + h * along - rim
        };
        (lo, hi)
    }
}

impl Node {
    /// The triangles of a leaf, as a range of [`SurfaceTree::order`] (empty for inner nodes).
    pub fn leaf(&self) -> std::ops::Range<usize> {
        let first = self.first as usize;
        first..first + self.count as usize
    }

    /// The children of an inner node.
    pub fn children(&self) -> Option<(usize, usize)> {
        (self.count == 0).then(|| (self.first as usize, self.first as usize + 1))
    }
}

/// The tree: nodes (the root first) and the triangle order its leaves index.
#[derive(Debug, Clone)]
pub(super) struct SurfaceTree {
    /// The nodes; node 0 is the root.
    pub nodes: Vec<Node>,
    /// Triangle ids in leaf order.
    pub order: Vec<u32>,
}

impl SurfaceTree {
    /// Builds the tree over `triangles` (corners per triangle), splitting at the median
    /// centroid along the longest side of the centroids' box.
    pub fn new(triangles: &[[Vector; 3]]) -> Self {
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let mut tree = Self {
            nodes: Vec::with_capacity(2 * triangles.len().max(1)),
            order: Vec::new(),
        };
        if triangles.is_empty() {
            return tree;
        }
        tree.nodes.push(bounds(triangles, &order));
        // (node index, range of `order`) still to split.
        let mut todo = vec![(0usize, 0usize, order.len())];
        while let Some((node, start, end)) = todo.pop() {
            if end - start <= LEAF_SIZE {
                if let Some(n) = tree.nodes.get_mut(node) {
                    n.first = start as u32;
                    n.count = (end - start) as u32;
                }
                continue;
            }
            let slice = order.get_mut(start..end).unwrap_or(&mut []);
            let centroid = |t: u32| {
                triangles
                    .get(t as usize)
                    .map_or(Vector::ZERO, |c| (c[0] + c[1] + c[2]) / 3.0)
            };
            let (mut lo, mut hi) = (
                Vector::splat(f64::INFINITY),
                Vector::splat(f64::NEG_INFINITY),
            );
            for &t in slice.iter() {
                let c = centroid(t);
                lo = lo.min(c);
                hi = hi.max(c);
            }
            let size = hi - lo;
            let axis = if size.x >= size.y && size.x >= size.z {
                0
            } else if size.y >= size.z {
                1
            } else {
                2
            };
            let mid = slice.len() / 2;
            // Ties broken by id so the tree (and every search) is deterministic.
            slice.select_nth_unstable_by(mid, |&a, &b| {
                centroid(a)[axis]
                    .total_cmp(&centroid(b)[axis])
                    .then(a.cmp(&b))
            });
            let left = tree.nodes.len();
            let (l, r) = (start..start + mid, start + mid..end);
            let bl = bounds(triangles, order.get(l.clone()).unwrap_or(&[]));
            let br = bounds(triangles, order.get(r.clone()).unwrap_or(&[]));
            tree.nodes.push(bl);
            tree.nodes.push(br);
            if let Some(n) = tree.nodes.get_mut(node) {
                n.first = left as u32;
                n.count = 0;
            }
            todo.push((left + 1, r.start, r.end));
            todo.push((left, l.start, l.end));
        }
        tree.order = order;
        tree
    }

    /// Visits the tree nearer child first: `node_bound(node, level)` is a lower bound on
    /// the cost of anything in a node (it may stop early once it reaches `level`), `leaf`
    /// what one triangle costs given the best so far, and `level(best)` the pruning level:
    /// subtrees whose bound is not below it are skipped. `level` must be non-decreasing
    /// and at most its argument. Returns the best triangle and cost, if any beat `start`,
    /// and the smallest bound of everything skipped: the minimum cost over every triangle
    /// is at least the smaller of the two (and of `start`), which with a relaxed level is
    /// usually much more than the level.
    pub fn find_best(
        &self,
        start: f64,
        level: impl Fn(f64) -> f64,
        node_bound: impl Fn(&Node, f64) -> f64,
        mut leaf: impl FnMut(u32, f64) -> Visit,
    ) -> Found {
        let mut found = Found {
            best: None,
            skipped: f64::INFINITY,
        };
        let mut best_cost = start;
        let Some(root) = self.nodes.first() else {
            return found;
        };
        let mut cut = level(best_cost);
        let root_bound = node_bound(root, cut);
        if root_bound >= cut {
            found.skipped = root_bound;
            return found;
        }
        // A depth-first stack of (node, bound), nearer child on top.
        let mut stack = [(0usize, 0.0f64); MAX_DEPTH + 1];
        let mut top = 1usize;
        stack[0] = (0, root_bound);
        while top > 0 {
            top -= 1;
            let (id, bound) = stack[top];
            if bound >= cut {
                found.skipped = found.skipped.min(bound);
                continue;
            }
            let Some(node) = self.nodes.get(id) else {
                continue;
            };
            match node.children() {
                None => {
                    for k in node.leaf() {
                        let Some(&t) = self.order.get(k) else {
                            continue;
                        };
                        match leaf(t, best_cost) {
                            Visit::Cost(c) if c < best_cost => {
                                best_cost = c;
                                cut = level(c);
                                found.best = Some((t, c));
                            }
                            // At least the best so far: the best covers it.
                            Visit::Cost(_) => {}
                            Visit::AtLeast(b) => found.skipped = found.skipped.min(b),
                        }
                    }
                }
                Some((a, b)) => {
                    let (Some(na), Some(nb)) = (self.nodes.get(a), self.nodes.get(b)) else {
                        continue;
                    };
                    let (mut ba, mut bb) = (node_bound(na, cut), node_bound(nb, cut));
                    let (mut a, mut b) = (a, b);
                    if ba < bb {
                        std::mem::swap(&mut ba, &mut bb);
                        std::mem::swap(&mut a, &mut b);
                    }
                    // Farther child below, nearer on top. The stack holds at most one
                    // entry per level plus one, so it never overflows.
                    for (n, nb) in [(a, ba), (b, bb)] {
                        if nb >= cut {
                            found.skipped = found.skipped.min(nb);
                        } else if top < stack.len() {
                            stack[top] = (n, nb);
                            top += 1;
                        }
                    }
                }
            }
        }
        found
    }

    /// Every triangle in a leaf whose node bounds pass `keep` all the way down, in leaf order.
    pub fn for_each_near(&self, keep: impl Fn(&Node) -> bool, mut each: impl FnMut(u32)) {
        let Some(root) = self.nodes.first() else {
            return;
        };
        if !keep(root) {
            return;
        }
        let mut stack = [0usize; MAX_DEPTH + 1];
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let Some(node) = self.nodes.get(stack[top]) else {
                continue;
            };
            match node.children() {
                None => {
                    for k in node.leaf() {
                        if let Some(&t) = self.order.get(k) {
                            each(t);
                        }
                    }
                }
                Some((a, b)) => {
                    // Right pushed first so the left subtree is visited first.
                    for n in [b, a] {
                        if self.nodes.get(n).is_some_and(&keep) && top < stack.len() {
                            stack[top] = n;
                            top += 1;
                        }
                    }
                }
            }
        }
    }
}

/// What a search's leaf test found for one triangle.
#[derive(Debug, Clone, Copy)]
pub(super) enum Visit {
    /// Its exact cost.
    Cost(f64),
    /// A lower bound on its cost (it was not worth computing exactly).
    AtLeast(f64),
}

/// The result of [`SurfaceTree::find_best`].
#[derive(Debug, Clone, Copy)]
pub(super) struct Found {
    /// The best triangle and its cost, if any beat the start.
    pub best: Option<(u32, f64)>,
    /// The smallest lower bound of the subtrees and triangles not costed exactly
    /// (infinite if none).
    pub skipped: f64,
}

/// The bounds of the triangles `ids` (leaf data left empty).
fn bounds(triangles: &[[Vector; 3]], ids: &[u32]) -> Node {
    let corners = || {
        ids.iter()
            .filter_map(|&t| triangles.get(t as usize))
            .flat_map(|c| c.iter().copied())
    };
    let (mut mins, mut maxs) = (
        Vector::splat(f64::INFINITY),
        Vector::splat(f64::NEG_INFINITY),
    );
    for v in corners() {
        mins = mins.min(v);
        maxs = maxs.max(v);
    }
    // Area-weighted mean normal: the sum of twice the area times the unit normal.
    let sum: Vector = ids
        .iter()
        .filter_map(|&t| triangles.get(t as usize))
        .map(|c| (c[1] - c[0]).cross(c[2] - c[0]))
        .sum();
    let axes = match sum.try_normalize() {
        Some(n) => {
            // Complete n to a frame with the world axis least aligned with it.
            let a = n.abs();
            let other = if a.x <= a.y && a.x <= a.z {
                Vector::X
            } else if a.y <= a.z {
                Vector::Y
            } else {
                Vector::Z
            };
            let t1 = n.cross(other).normalize();
            [n, t1, n.cross(t1)]
        }
        None => [Vector::X, Vector::Y, Vector::Z],
    };
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for v in corners() {
        for k in 0..3 {
            let h = axes[k].dot(v);
            lo[k] = lo[k].min(h);
            hi[k] = hi[k].max(h);
        }
    }
    let cap = (ids.len() >= BALL_MIN_TRIANGLES)
        .then(|| fit_ball(corners(), hi[0] - lo[0]))
        .flatten()
        .map(|(centre, radius)| {
            let height = lo[0] - centre.dot(axes[0]);
            // The difference of squares loses up to a few ulps of the radius squared: the
            // root's error is then under 2e-8 of the radius, which the margin covers.
            let rim = (radius * radius - height * height).max(0.0).sqrt() + 2e-8 * radius + 1e-12;
            Cap {
                centre,
                radius,
                height,
                rim,
            }
        });
    Node {
        mins,
        maxs,
        axes,
        mid: std::array::from_fn(|i| 0.5 * (lo[i] + hi[i])),
        half: std::array::from_fn(|i| 0.5 * (hi[i] - lo[i])),
        first: 0,
        count: 0,
        cap,
    }
}

/// Nodes of fewer triangles keep no ball: pruning one saves little, and the cap's bound
/// costs a few flops on every test (measured on the grasp timing: 16 beat 0 and 64).
const BALL_MIN_TRIANGLES: usize = 16;

/// Radii above this (m) are treated as no ball: no better than the node's slab, and its
/// projections' round-off would grow with it.
const MAX_BALL_RADIUS: f64 = 1e3;

/// A node's ball is kept where its shell (farthest less nearest corner distance from the
/// centre) is under this fraction of the node's slab thickness: there it follows the
/// patch more closely than the boxes do.
const BALL_SHELL: f64 = 0.5;

/// A ball holding `points` (a node's triangle corners, so it holds their triangles): its
/// centre is that of the least-squares sphere through them, its radius the farthest
/// point's distance from there. On a doubly curved patch the ball is the patch's own
/// sphere, and along a direction near the patch's normal its support is the dome's, where
/// a box's corners stand out towards a link lying over the patch by the patch's whole
/// sagitta (so near contact most nodes a search opened were farther than their boxes
/// said). `None` where no sphere fits well (a flat, cylindrical or degenerate patch: its
/// shell is not thin against `thickness`, the slab's): there the boxes stand.
fn fit_ball(points: impl Iterator<Item = Vector> + Clone, thickness: f64) -> Option<(Vector, f64)> {
    let first = points.clone().next()?;
    // |q|^2 = 2 c . q + k, linear in (c, k), with q about the first point for conditioning.
    let mut normal = nalgebra::Matrix4::<f64>::zeros();
    let mut rhs = nalgebra::Vector4::<f64>::zeros();
    for p in points.clone() {
        let q = p - first;
        let row = nalgebra::Vector4::new(2.0 * q.x, 2.0 * q.y, 2.0 * q.z, 1.0);
        normal += row * row.transpose();
        rhs += row * q.length_squared();
    }
    let x = normal.cholesky()?.solve(&rhs);
    let centre = first + Vector::new(x[0], x[1], x[2]);
    let (mut inner, mut radius) = (f64::INFINITY, 0.0f64);
    for p in points {
        let r = (p - centre).length();
        inner = inner.min(r);
        radius = radius.max(r);
    }
    if !(radius.is_finite()
        && radius <= MAX_BALL_RADIUS
        && radius - inner <= BALL_SHELL * thickness)
    {
        return None;
    }
    // Round-off in the distances (about 1e-16 of them) is far below this margin.
    Some((centre, radius * (1.0 + 1e-9) + 1e-12))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic soup of small triangles on a sphere of radius 0.04 (pseudo-random
    /// centres), the shape the closing phase's searches meet.
    fn soup(n: usize) -> Vec<[Vector; 3]> {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let mut corner = || {
                    let z = 2.0 * next() - 1.0;
                    let phi = std::f64::consts::TAU * next();
                    let r = (1.0 - z * z).sqrt();
                    Vector::new(r * phi.cos(), r * phi.sin(), z) * 0.04
                };
                let c = corner();
                let jitter = Vector::new(next(), next(), next()) * 0.003;
                [c, c + jitter, c + jitter.cross(c).normalize() * 0.002]
            })
            .collect()
    }

    /// The distance from `p` to the nearest corner of a triangle (a simple exact cost).
    fn corner_distance(t: &[Vector; 3], p: Vector) -> f64 {
        t.iter()
            .map(|c| (*c - p).length())
            .fold(f64::INFINITY, f64::min)
    }

    /// A lower bound on `corner_distance` over a node: its box and its oriented box.
    fn node_bound(node: &Node, p: Vector) -> f64 {
        let outside = (node.mins - p).max(p - node.maxs).max(Vector::ZERO);
        let mut gap = outside.length();
        for i in 0..3 {
            let h = node.axes[i].dot(p);
            // Less a hair, as the sides from the centre and half extent can be an ulp in.
            let (lo, hi) = (node.mid[i] - node.half[i], node.mid[i] + node.half[i]);
            gap = gap.max(lo - h - 1e-15).max(h - hi - 1e-15);
        }
        gap
    }

    #[test]
    fn every_node_holds_its_triangles() {
        let tris = soup(500);
        let tree = SurfaceTree::new(&tris);
        let mut seen = vec![0u32; tris.len()];
        // Walk every node with its parent chain: a triangle must lie in all its ancestors.
        let mut stack = vec![(0usize, Vec::<usize>::new())];
        while let Some((id, mut chain)) = stack.pop() {
            chain.push(id);
            let node = &tree.nodes[id];
            match node.children() {
                Some((a, b)) => {
                    stack.push((a, chain.clone()));
                    stack.push((b, chain));
                }
                None => {
                    assert!(node.leaf().len() <= LEAF_SIZE && !node.leaf().is_empty());
                    for k in node.leaf() {
                        let t = tree.order[k];
                        seen[t as usize] += 1;
                        for &anc in &chain {
                            let n = &tree.nodes[anc];
                            for v in &tris[t as usize] {
                                assert!(
                                    v.cmpge(n.mins - 1e-15).all() && v.cmple(n.maxs + 1e-15).all()
                                );
                                for i in 0..3 {
                                    let h = n.axes[i].dot(*v);
                                    assert!((h - n.mid[i]).abs() <= n.half[i] + 1e-15);
                                }
                            }
                        }
                    }
                }
            }
        }
        assert!(
            seen.iter().all(|&c| c == 1),
            "every triangle in exactly one leaf"
        );
    }

    /// The triangles of a mesh as corner triples.
    fn corners_of(mesh: &crate::mesh::TriMesh) -> Vec<[Vector; 3]> {
        let at = |i: u32| {
            let p = mesh.vertices[i as usize];
            Vector::new(p.x, p.y, p.z)
        };
        mesh.triangles
            .iter()
            .map(|t| [at(t[0]), at(t[1]), at(t[2])])
            .collect()
    }

    /// Every corner under each node, with the node.
    fn nodes_with_corners(tree: &SurfaceTree, tris: &[[Vector; 3]]) -> Vec<(Node, Vec<Vector>)> {
        tree.nodes
            .iter()
            .map(|node| {
                let mut corners = Vec::new();
                let mut stack = vec![*node];
                while let Some(n) = stack.pop() {
                    match n.children() {
                        Some((a, b)) => stack.extend([tree.nodes[a], tree.nodes[b]]),
                        None => {
                            for k in n.leaf() {
                                corners.extend(tris[tree.order[k] as usize]);
                            }
                        }
                    }
                }
                (*node, corners)
            })
            .collect()
    }

    #[test]
    fn balls_hold_their_nodes_and_fit_a_sphere() {
        let sphere = crate::objects::uv_sphere(nalgebra::Point3::origin(), 0.04, 100, 51);
        let tris = corners_of(&sphere);
        let tree = SurfaceTree::new(&tris);
        let (mut small, mut fitted) = (0, 0);
        for (node, corners) in nodes_with_corners(&tree, &tris) {
            if let Some(cap) = &node.cap {
                for v in &corners {
                    assert!((*v - cap.centre).length() <= cap.radius);
                }
            }
            let count = corners.len() / 3;
            if count < BALL_MIN_TRIANGLES {
                assert!(node.cap.is_none());
            } else if count <= 64 {
                small += 1;
                if let Some(cap) = &node.cap {
                    fitted += 1;
                    // The ball is the sphere itself.
                    assert!(cap.centre.length() < 1e-6, "{:?}", cap.centre);
                    assert!((cap.radius - 0.04).abs() < 1e-6, "{}", cap.radius);
                }
            }
        }
        assert!(
            fitted * 10 >= small * 9,
            "{fitted} of {small} patches keep a ball"
        );
        // Random triangles jittered off the sphere: whatever is kept still holds.
        let tris = soup(500);
        let tree = SurfaceTree::new(&tris);
        for (node, corners) in nodes_with_corners(&tree, &tris) {
            if let Some(cap) = &node.cap {
                for v in &corners {
                    assert!((*v - cap.centre).length() <= cap.radius);
                }
            }
        }
    }

    #[test]
    fn caps_hold_their_corners_along_every_direction() {
        let sphere = crate::objects::uv_sphere(nalgebra::Point3::origin(), 0.04, 40, 21);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut checked = 0;
        for tris in [corners_of(&sphere), soup(400)] {
            let tree = SurfaceTree::new(&tris);
            for (node, corners) in nodes_with_corners(&tree, &tris) {
                for _ in 0..40 {
                    let Some(u) = Vector::new(next(), next(), next()).try_normalize() else {
                        continue;
                    };
                    let Some((lo, hi)) = node.cap.map(|c| c.project(u, node.axes[0].dot(u))) else {
                        continue;
                    };
                    checked += 1;
                    for v in &corners {
                        let h = v.dot(u);
                        assert!(h >= lo && h <= hi, "{h} outside [{lo}, {hi}]");
                    }
                }
            }
        }
        assert!(checked > 1000, "only {checked} caps checked");
    }

    #[test]
    fn flat_and_cylindrical_patches_keep_few_balls() {
        // A 30 x 30 grid in z = 0 keeps none; a cylinder's side (radius 0.03, 0.1 long)
        // few, each holding its corners.
        let mut flat = Vec::new();
        for i in 0..30 {
            for j in 0..30 {
                let p = |a: usize, b: usize| Vector::new(a as f64 * 2e-3, b as f64 * 2e-3, 0.0);
                flat.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
                flat.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
            }
        }
        let tree = SurfaceTree::new(&flat);
        assert!(tree.nodes.iter().all(|n| n.cap.is_none()));
        let mut side = Vec::new();
        for i in 0..60 {
            for j in 0..25 {
                let p = |a: usize, b: usize| {
                    let phi = std::f64::consts::TAU * a as f64 / 60.0;
                    Vector::new(0.03 * phi.cos(), 0.03 * phi.sin(), b as f64 * 4e-3)
                };
                side.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
                side.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
            }
        }
        let tree = SurfaceTree::new(&side);
        let mut kept = 0;
        for (node, corners) in nodes_with_corners(&tree, &side) {
            if let Some(cap) = &node.cap {
                kept += 1;
                for v in &corners {
                    assert!((*v - cap.centre).length() <= cap.radius);
                }
            }
        }
        // A small patch bends little either way and can still fit a sphere; most cannot.
        assert!(
            kept * 4 < tree.nodes.len(),
            "{kept} of {} keep a ball",
            tree.nodes.len()
        );
    }

    #[test]
    fn searches_match_brute_force() {
        let tris = soup(800);
        let tree = SurfaceTree::new(&tris);
        for k in 0..40 {
            let f = f64::from(k);
            let p = Vector::new((0.7 * f).sin(), (1.3 * f).cos(), (0.4 * f).sin()) * 0.05;
            let brute = tris
                .iter()
                .map(|t| corner_distance(t, p))
                .fold(f64::INFINITY, f64::min);
            let found = tree.find_best(
                f64::INFINITY,
                |best| best,
                |node, _| node_bound(node, p),
                |t, _| Visit::Cost(corner_distance(&tris[t as usize], p)),
            );
            assert_eq!(found.best.map(|(_, d)| d), Some(brute));
            assert!(found.skipped >= brute);
            // Relaxed (prune at half the best): the best may be off, but the smaller of it
            // and the skipped bounds is a lower bound on the minimum, and at least half
            // the best found.
            let relaxed = tree.find_best(
                f64::INFINITY,
                |best| 0.5 * best,
                |node, _| node_bound(node, p),
                |t, best| {
                    let d = corner_distance(&tris[t as usize], p);
                    // Far triangles get only a bound, as the grasp's searches do.
                    if d > 2.0 * best {
                        Visit::AtLeast(0.9 * d)
                    } else {
                        Visit::Cost(d)
                    }
                },
            );
            let (_, best) = relaxed.best.unwrap();
            let bound = best.min(relaxed.skipped);
            assert!(bound <= brute && bound >= 0.5 * best && best >= brute);
            // The range query finds every triangle within 5 mm, and no other leaf fails the bound.
            let mut near = Vec::new();
            tree.for_each_near(|node| node_bound(node, p) < 0.005, |t| near.push(t));
            for (t, tri) in tris.iter().enumerate() {
                if corner_distance(tri, p) < 0.005 {
                    assert!(near.contains(&(t as u32)), "triangle {t} missed");
                }
            }
        }
    }
}

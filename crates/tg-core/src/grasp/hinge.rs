//! When a link turning about one hinge first comes within a gap of the object, found in
//! the plane of the turn instead of by distance steps.
//!
//! A link that turns about one fixed axis keeps every point's height along the axis and
//! distance from it. Seen along the axis, the link is a convex polygon (the projection of
//! its convex shapes, which holds every slice of them) turning about the origin, and only
//! the object's surface within the link's height range can meet it. Two points closer than
//! the gap in space are closer than it in the plane and in height, so the first turn at
//! which the polygon comes within the gap of a triangle cut to that height range and
//! projected is at most the first turn at which the link comes within the gap of the
//! triangle: a lower bound on the time of impact, exact for a prism about the axis (a
//! Barrett proximal link). Far from contact this replaces the many conservative-
//! advancement steps of a finger whose nearest object point lies off its path (beside
//! it, beyond its tip, or near the hinge where it moves slowly) by one search.
//!
//! The first contact in the plane is one of three events, each a point running on a
//! circle about the origin into a region it starts outside: a vertex of the polygon into
//! the gap-wide band along a triangle edge, or into the gap-wide disk about a triangle
//! corner, or (seen from the turning polygon, where the triangle turns back) a triangle
//! corner into the band along a polygon edge. Each is a circle meeting a line or a
//! circle, solved in closed form; the first crossing of a convex region's boundary from
//! outside is its entry, so every crossing of the band's outer side counts. The search
//! over the object's surface tree bounds a node (and a triangle, before its events are
//! solved) by the same events for the centre of a disk holding it in the plane, with the
//! gap grown by the disk's radius: exact for the disk, so only the disk's own looseness
//! is lost.

use std::f64::consts::TAU;

use parry3d_f64::math::Vector;

use super::tree::{Node, SurfaceTree, Visit};

/// Round-off in the events must not make a turn look longer than it is.
const SHORTEN: f64 = 1.0 - 1e-9;

/// A point of the plane of the turn (coordinates along the frame's `u` and `v`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct P2 {
    x: f64,
    y: f64,
}

impl P2 {
    const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }

    fn cross(self, o: Self) -> f64 {
        self.x * o.y - self.y * o.x
    }

    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }

    fn norm2(self) -> f64 {
        self.dot(self)
    }

    /// Turned a quarter counter-clockwise.
    fn perp(self) -> Self {
        Self::new(-self.y, self.x)
    }
}

/// The counter-clockwise angle in `[0, 2 pi)` that turns the direction of `a` onto that of `b`.
fn turn(a: P2, b: P2) -> f64 {
    let t = a.cross(b).atan2(a.dot(b));
    if t < 0.0 { t + TAU } else { t }
}

/// A key in `[0, 4)` increasing with [`turn`]`(a, b)` (the "diamond angle" of the turn's
/// sine and cosine, scaled by their 1-norm): the least of many turns is found by keys,
/// and only it pays for an `atan2`.
fn turn_key(a: P2, b: P2) -> f64 {
    let (sin, cos) = (a.cross(b), a.dot(b));
    let norm = sin.abs() + cos.abs();
    if norm <= 0.0 {
        return 0.0;
    }
    let q = sin / norm;
    if cos < 0.0 {
        2.0 - q
    } else if sin >= 0.0 {
        q
    } else {
        4.0 + q
    }
}

/// The turn of key `key` (see [`turn_key`]; infinite for an infinite key): the inverse
/// of the key, for the few turns a search reports rather than compares.
fn key_turn(key: f64) -> f64 {
    if key.is_nan() || key >= 4.0 {
        return f64::INFINITY;
    }
    let key = key.max(0.0);
    // The key's sine and cosine scaled to a 1-norm of one, by its quarter.
    let (sin, cos) = if key <= 1.0 {
        (key, 1.0 - key)
    } else if key < 3.0 {
        let q = 2.0 - key;
        (q, -(1.0 - q.abs()))
    } else {
        let q = key - 4.0;
        (q, 1.0 - q.abs())
    };
    turn(P2::new(1.0, 0.0), P2::new(cos, sin))
}

/// The key (see [`turn_key`]) of the turn `angle` (rad): infinite from a full turn on.
fn angle_key(angle: f64) -> f64 {
    if angle.is_nan() || angle >= TAU {
        return f64::INFINITY;
    }
    if angle <= 0.0 {
        return 0.0;
    }
    let (sin, cos) = angle.sin_cos();
    turn_key(P2::new(1.0, 0.0), P2::new(cos, sin))
}

/// The least of turns offered as direction pairs `(a, b)` (see [`turn`]), infinite if none.
/// Searches compare their keys; only the turn they report pays for an `atan2`.
#[derive(Debug, Clone, Copy)]
struct LeastTurn {
    key: f64,
    pair: Option<(P2, P2)>,
}

impl LeastTurn {
    fn new() -> Self {
        Self {
            key: f64::INFINITY,
            pair: None,
        }
    }

    /// No turn at all (the shapes are not proven apart now).
    fn zero() -> Self {
        let a = P2::new(1.0, 0.0);
        Self {
            key: 0.0,
            pair: Some((a, a)),
        }
    }

    fn offer(&mut self, a: P2, b: P2) {
        let key = turn_key(a, b);
        if key < self.key {
            self.key = key;
            self.pair = Some((a, b));
        }
    }

    fn turn(&self) -> f64 {
        self.pair.map_or(f64::INFINITY, |(a, b)| turn(a, b))
    }
}

/// An edge of a counter-clockwise convex polygon: the polygon lies where `n . x <= h`,
/// and the edge runs along `t = perp(n)` from `t0` to `t1`.
#[derive(Debug, Clone, Copy)]
struct Edge {
    n: P2,
    h: f64,
    t0: f64,
    t1: f64,
}

impl Edge {
    const ZERO: Self = Self {
        n: P2::new(0.0, 0.0),
        h: 0.0,
        t0: 0.0,
        t1: 0.0,
    };

    /// The edge from `a` to `b` of a counter-clockwise polygon, if they differ.
    fn new(a: P2, b: P2) -> Option<Self> {
        let d = b.sub(a);
        let len = d.norm2().sqrt();
        if len.is_nan() || len <= 1e-15 {
            return None;
        }
        let t = P2::new(d.x / len, d.y / len);
        let n = P2::new(t.y, -t.x);
        Some(Self {
            n,
            h: n.dot(a),
            t0: t.dot(a),
            t1: t.dot(b),
        })
    }

    fn tangent(&self) -> P2 {
        self.n.perp()
    }

    /// Where a point at squared radius `r2` running on its circle crosses the edge's band
    /// side `n . x = h + gap` within the edge's span, entering it: running
    /// counter-clockwise (`ccw`) or clockwise.
    fn entry(&self, r2: f64, gap: f64, ccw: bool) -> Option<P2> {
        let h = self.h + gap;
        let s2 = r2 - h * h;
        if s2 < 0.0 {
            return None;
        }
        // Entering the side n . x <= h: counter-clockwise at x = h n + s t, clockwise at -s.
        let s = if ccw { s2.sqrt() } else { -s2.sqrt() };
        if s < self.t0 || s > self.t1 {
            return None;
        }
        let t = self.tangent();
        Some(P2::new(h * self.n.x + s * t.x, h * self.n.y + s * t.y))
    }
}

/// The convex hull of `points`, counter-clockwise, without repeated or collinear points
/// (a lone point or a segment's two ends when flat): Andrew's monotone chain.
fn hull(points: &[P2]) -> Vec<P2> {
    let mut p: Vec<P2> = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    // Appends `q` to the chain from `start` on, dropping corners that do not turn left.
    fn push(h: &mut Vec<P2>, start: usize, q: P2) {
        while let [.., a, b] = h.get(start..).unwrap_or(&[]) {
            if b.sub(*a).cross(q.sub(*a)) > 0.0 {
                break;
            }
            h.pop();
        }
        h.push(q);
    }
    let mut h: Vec<P2> = Vec::with_capacity(2 * p.len());
    for &q in &p {
        push(&mut h, 0, q);
    }
    h.pop();
    let start = h.len();
    for &q in p.iter().rev() {
        push(&mut h, start, q);
    }
    h.pop();
    h
}

/// The edges of a counter-clockwise polygon (both sides of a segment, none of a point).
fn edges(poly: &[P2]) -> impl Iterator<Item = Edge> + '_ {
    let n = poly.len();
    (0..n).filter_map(move |i| Edge::new(poly[i], poly[(i + 1) % n]))
}

/// A link's polygon turning one way (counter-clockwise in its plane coordinates).
#[derive(Debug, Clone)]
struct Side {
    poly: Vec<P2>,
    edges: Vec<Edge>,
    /// The edges a point running clockwise about the origin can enter the band of: those
    /// reaching before the foot of the origin's perpendicular (`t0 < 0`).
    entered: Vec<Edge>,
    /// The vertices (with squared radius) whose motion leaves the polygon along an
    /// adjacent edge's normal: a trailing vertex has the polygon just ahead of it, so
    /// nothing outside meets it first.
    leading: Vec<(P2, f64)>,
}

impl Side {
    fn new(points: &[P2]) -> Self {
        let poly = hull(points);
        let edges: Vec<Edge> = edges(&poly).collect();
        let n = poly.len();
        let leading = poly
            .iter()
            .enumerate()
            .filter(|&(k, p)| {
                let (a, b) = (poly[(k + n - 1) % n], poly[(k + 1) % n]);
                // Outward normals of the edges into and out of p (any, for a lone point).
                let into = Edge::new(a, *p).map(|e| p.cross(e.n) > 0.0);
                let out = Edge::new(*p, b).map(|e| p.cross(e.n) > 0.0);
                n < 3 || into.unwrap_or(true) || out.unwrap_or(true)
            })
            .map(|(_, p)| (*p, p.norm2()))
            .collect();
        Self {
            entered: edges.iter().copied().filter(|e| e.t0 < 0.0).collect(),
            edges,
            leading,
            poly,
        }
    }
}

/// A link seen along its own hinge axis, built once per hand: the frame of the plane, the
/// link's height range along the axis and its polygon for either sense of turning.
#[derive(Debug, Clone)]
pub(super) struct Profile {
    /// The plane's frame in the link frame: a point on the axis, `u`, `v`, and the axis `w`
    /// (`u x v = w`).
    origin: [f64; 3],
    axes: [[f64; 3]; 3],
    /// The gap the events keep: the caller's gap plus the round shapes' pads.
    grow: f64,
    /// The link's extent along `w` (pads included).
    z: (f64, f64),
    /// The farthest any point within the gap of the link lies from the axis.
    reach: f64,
    /// Turning with the axis (counter-clockwise seen from `+w`) and against it.
    sides: [Side; 2],
}

impl Profile {
    /// The profile of a link whose shapes' bounding points (link frame, with pads) are
    /// `points`, turning about the axis through `origin` along `axis`; `gap` is how near
    /// the object the events stop. `None` for a zero axis or no points.
    pub(super) fn new(
        points: &[([f64; 3], f64)],
        origin: [f64; 3],
        axis: [f64; 3],
        gap: f64,
    ) -> Option<Self> {
        let w = Vector::from(axis).try_normalize()?;
        let seed = if w.x.abs() < 0.9 {
            Vector::X
        } else {
            Vector::Y
        };
        let u = seed.cross(w).normalize();
        let v = w.cross(u);
        let o = Vector::from(origin);
        let pad = points.iter().map(|p| p.1).fold(0.0, f64::max);
        let grow = gap + pad;
        let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut plane = Vec::with_capacity(points.len());
        for (p, pad) in points {
            let d = Vector::from(*p) - o;
            zlo = zlo.min(d.dot(w) - pad);
            zhi = zhi.max(d.dot(w) + pad);
            plane.push(P2::new(d.dot(u), d.dot(v)));
        }
        if plane.is_empty() {
            return None;
        }
        let reach = plane.iter().map(|p| p.norm2()).fold(0.0, f64::max).sqrt() + grow;
        let mirrored: Vec<P2> = plane.iter().map(|p| P2::new(p.x, -p.y)).collect();
        Some(Self {
            origin,
            axes: [u.to_array(), v.to_array(), w.to_array()],
            grow,
            z: (zlo, zhi),
            reach,
            sides: [Side::new(&plane), Side::new(&mirrored)],
        })
    }
}

/// A small convex polygon on the stack: a triangle cut by two planes has at most five corners.
#[derive(Debug, Clone, Copy)]
struct Small {
    p: [P2; 5],
    n: usize,
}

impl Small {
    fn points(&self) -> &[P2] {
        self.p.get(..self.n).unwrap_or(&[])
    }
}

/// The plane frame of a profile at one pose, in the object frame.
struct Frame<'a> {
    side: &'a Side,
    o: Vector,
    u: Vector,
    v: Vector,
    w: Vector,
    /// The heights an object point must lie within to come within the gap.
    zlo: f64,
    zhi: f64,
    grow: f64,
    reach: f64,
}

impl Frame<'_> {
    fn plane(&self, x: Vector) -> (P2, f64) {
        let d = x - self.o;
        (P2::new(d.dot(self.u), d.dot(self.v)), d.dot(self.w))
    }

    /// The first turn at which the polygon comes within the gap of the disk of radius `rho`
    /// about `c` (plane) whose heights span `z0..z1`: within the gap grown by `rho` of `c`.
    fn disk_turn(&self, c: P2, rho: f64, z0: f64, z1: f64) -> LeastTurn {
        if z1 < self.zlo || z0 > self.zhi || c.norm2().sqrt() - rho > self.reach {
            return LeastTurn::new();
        }
        point_turn(self.side, c, self.grow + rho)
    }

    /// The node bound: the smallest of the disks holding its axis-aligned box, its
    /// oriented box and the ball of its cap (where it keeps one; the ball, tighter on a
    /// doubly curved patch, took 3.1% of the instructions per grasp off on the sphere,
    /// within 0.3% either way on the mug, hammer and wine bottle).
    fn node_turn(&self, node: &Node) -> LeastTurn {
        let c = (node.mins + node.maxs) * 0.5;
        let h = (node.maxs - node.mins) * 0.5;
        let mut centre = c;
        let mut rho = h.length();
        let zh = self.w.abs().dot(h);
        let (mut z0, mut z1) = {
            let z = (c - self.o).dot(self.w);
            (z - zh, z + zh)
        };
        let half = node.half;
        let slab = (half[0] * half[0] + half[1] * half[1] + half[2] * half[2]).sqrt();
        if slab < rho {
            rho = slab;
            centre = node.axes[0] * node.mid[0]
                + node.axes[1] * node.mid[1]
                + node.axes[2] * node.mid[2];
            let z = (centre - self.o).dot(self.w);
            let zs: f64 = (0..3)
                .map(|k| half[k] * node.axes[k].dot(self.w).abs())
                .sum();
            z0 = z0.max(z - zs);
            z1 = z1.min(z + zs);
        }
        if let Some(cap) = node.cap.filter(|cap| cap.radius < rho) {
            rho = cap.radius;
            centre = cap.centre;
            let z = (centre - self.o).dot(self.w);
            z0 = z0.max(z - rho);
            z1 = z1.min(z + rho);
        }
        let (p, _) = self.plane(centre);
        self.disk_turn(p, rho, z0, z1)
    }

    /// The first turn at which the polygon comes within the gap of triangle `t` cut to
    /// the height range (0 when not proven apart now, infinite if never), or a lower bound
    /// on it when that is at least the key `cut` (then with `false`).
    fn triangle_turn(&self, t: &[Vector; 3], cut: f64) -> (bool, LeastTurn) {
        let mut pts = [P2::new(0.0, 0.0); 3];
        let mut zs = [0.0; 3];
        for (k, x) in t.iter().enumerate() {
            let (p, z) = self.plane(*x);
            pts[k] = p;
            zs[k] = z;
        }
        let z0 = zs.iter().copied().fold(f64::INFINITY, f64::min);
        let z1 = zs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // The cheap bound first: the triangle's bounding disk about its centroid.
        let c = P2::new(
            (pts[0].x + pts[1].x + pts[2].x) / 3.0,
            (pts[0].y + pts[1].y + pts[2].y) / 3.0,
        );
        let rho = pts
            .iter()
            .map(|p| p.sub(c).norm2())
            .fold(0.0, f64::max)
            .sqrt();
        let cheap = self.disk_turn(c, rho, z0, z1);
        if cheap.key >= cut {
            return (false, cheap);
        }
        let Some(q) = clip(&pts, &zs, self.zlo, self.zhi) else {
            return (false, LeastTurn::new());
        };
        let mut q_edges = [Edge::ZERO; 5];
        let mut count = 0;
        let corners = q.points();
        for (e, slot) in edges(corners).zip(q_edges.iter_mut()) {
            *slot = e;
            count += 1;
        }
        let q_edges = q_edges.get(..count).unwrap_or(&[]);
        (true, first_turn(self.side, corners, q_edges, self.grow))
    }
}

/// The part of the triangle (plane points `p`, heights `z`) with heights in `lo..=hi`, as
/// a counter-clockwise convex polygon (a segment when it is flat); `None` if empty.
fn clip(p: &[P2; 3], z: &[f64; 3], lo: f64, hi: f64) -> Option<Small> {
    let mut cur = Small {
        p: [p[0], p[1], p[2], p[2], p[2]],
        n: 3,
    };
    let mut heights = [z[0], z[1], z[2], z[2], z[2]];
    if !z.iter().all(|h| (lo..=hi).contains(h)) {
        for (level, keep_above) in [(lo, true), (hi, false)] {
            let inside = |h: f64| if keep_above { h >= level } else { h <= level };
            let mut out = Small {
                p: [P2::new(0.0, 0.0); 5],
                n: 0,
            };
            let mut out_h = [0.0; 5];
            let mut push = |x: P2, h: f64| {
                if let (Some(slot), Some(hs)) = (out.p.get_mut(out.n), out_h.get_mut(out.n)) {
                    *slot = x;
                    *hs = h;
                    out.n += 1;
                }
            };
            for k in 0..cur.n {
                let (a, za) = (cur.p[k], heights[k]);
                let next = (k + 1) % cur.n;
                let (b, zb) = (cur.p[next], heights[next]);
                if inside(za) {
                    push(a, za);
                }
                if inside(za) != inside(zb) {
                    let f = (level - za) / (zb - za);
                    push(P2::new(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y)), level);
                }
            }
            cur = out;
            heights = out_h;
            if cur.n == 0 {
                return None;
            }
        }
    }
    // Counter-clockwise, or the two farthest corners of a flat one.
    let pts = cur.points();
    let mut area = 0.0;
    for (k, &a) in pts.iter().enumerate() {
        let b = pts.get(k + 1).or(pts.first()).copied().unwrap_or(a);
        area += a.cross(b);
    }
    let span = pts
        .iter()
        .flat_map(|a| pts.iter().map(move |b| a.sub(*b).norm2()))
        .fold(0.0, f64::max);
    if area.abs() <= 1e-12 * span {
        let mut far = (0, 0, -1.0);
        for (i, a) in pts.iter().enumerate() {
            for (k, b) in pts.iter().enumerate() {
                let d = a.sub(*b).norm2();
                if d > far.2 {
                    far = (i, k, d);
                }
            }
        }
        let (a, b) = (pts[far.0], pts[far.1]);
        let n = if a == b { 1 } else { 2 };
        return Some(Small {
            p: [a, b, b, b, b],
            n,
        });
    }
    if area < 0.0 {
        cur.p.get_mut(..cur.n).unwrap_or(&mut []).reverse();
    }
    Some(cur)
}

/// Whether the polygons are proven farther apart than `gap` by one of their edge normals.
fn separated(side: &Side, q: &[P2], q_edges: &[Edge], gap: f64) -> bool {
    side.edges
        .iter()
        .any(|e| q.iter().all(|x| e.n.dot(*x) - e.h > gap))
        || q_edges
            .iter()
            .any(|f| side.poly.iter().all(|x| f.n.dot(*x) - f.h > gap))
}

/// The first counter-clockwise turn of the side's polygon at which it comes within `gap`
/// of the fixed convex polygon `q` (counter-clockwise, with its edges `q_edges`); 0 unless
/// proven apart now.
fn first_turn(side: &Side, q: &[P2], q_edges: &[Edge], gap: f64) -> LeastTurn {
    if !separated(side, q, q_edges, gap) {
        return LeastTurn::zero();
    }
    let mut best = LeastTurn::new();
    // Per corner of q: its disk's data (see `Disk`), for the polygon's vertices below.
    let mut corners = [None; 5];
    for (&x, slot) in q.iter().zip(corners.iter_mut()) {
        *slot = corner_events(side, x, gap, &mut best);
    }
    // A polygon vertex runs counter-clockwise into a band along an edge of q or the disk
    // about a corner of q.
    for &(p, r2) in &side.leading {
        for f in q_edges {
            if let Some(at) = f.entry(r2, gap, true) {
                best.offer(p, at);
            }
        }
        for disk in corners.iter().flatten() {
            disk.offer(p, r2, gap, &mut best);
        }
    }
    best
}

/// [`first_turn`] for a lone point `x` (the centre of a node's or triangle's bounding
/// disk, the gap grown by its radius): the same events in the same order, without the
/// loops over a polygon's corners and edges.
fn point_turn(side: &Side, x: P2, gap: f64) -> LeastTurn {
    if !side.edges.iter().any(|e| e.n.dot(x) - e.h > gap) {
        return LeastTurn::zero();
    }
    let mut best = LeastTurn::new();
    if let Some(disk) = corner_events(side, x, gap, &mut best) {
        for &(p, r2) in &side.leading {
            disk.offer(p, r2, gap, &mut best);
        }
    }
    best
}

/// A corner of the fixed polygon, for the events of the polygon's vertices entering the
/// gap-wide disk about it: the corner, its squared radius, its direction and half the
/// reciprocal radius.
#[derive(Debug, Clone, Copy)]
struct Disk {
    rho2: f64,
    dir: P2,
    half_inv: f64,
}

impl Disk {
    /// Offers the turn at which the polygon vertex `p` (squared radius `r2`), running
    /// counter-clockwise, enters the disk, if its circle meets it.
    fn offer(&self, p: P2, r2: f64, gap: f64, best: &mut LeastTurn) {
        let a = (r2 + self.rho2 - gap * gap) * self.half_inv;
        let b2 = r2 - a * a;
        if b2 < 0.0 {
            return;
        }
        let b = b2.sqrt();
        let dir = self.dir;
        // The clockwise end of the arc within the disk: where a counter-clockwise run enters.
        let at = P2::new(a * dir.x + b * dir.y, a * dir.y - b * dir.x);
        best.offer(p, at);
    }
}

/// Offers the turns at which corner `x` of the fixed polygon, seen from the turning one
/// (running clockwise), enters the band of one of its edges; returns the corner's disk
/// for the vertex events (none at the origin, which does not move).
fn corner_events(side: &Side, x: P2, gap: f64, best: &mut LeastTurn) -> Option<Disk> {
    let r2 = x.norm2();
    for e in &side.entered {
        if let Some(at) = e.entry(r2, gap, false) {
            best.offer(at, x);
        }
    }
    (r2 > 0.0).then(|| {
        let inv = 1.0 / r2.sqrt();
        Disk {
            rho2: r2,
            dir: P2::new(x.x * inv, x.y * inv),
            half_inv: 0.5 * inv,
        }
    })
}

/// The least turn (rad, at most `limit`) before the link of `profile`, its frame at
/// `rotation` (rows) and `translation` in the object frame, turning with its axis
/// (`with_axis`) or against it, comes within the profile's gap of the object's triangles
/// (`corners`, indexed as the leaves of `tree`), with the triangle that bounds it.
///
/// The turn is a lower bound on the least over the triangles, not the least itself: the
/// search skips a node that cannot be met before 90% of the best turn so far (half of
/// `limit` while none is found) or `least / 2` short of it, and then returns at most the
/// least bound it skipped. A caller that only uses turns of at least `least` need not
/// have the search tell apart the many triangles of a patch that the link meets at
/// nearly the same turn. Once a triangle below `least` is found the search stops with it.
#[allow(clippy::too_many_arguments)]
pub(super) fn least_turn(
    profile: &Profile,
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    with_axis: bool,
    tree: &SurfaceTree,
    corners: impl Fn(u32) -> Option<[Vector; 3]>,
    least: f64,
    limit: f64,
) -> (f64, Option<u32>) {
    let rot = |v: [f64; 3]| {
        Vector::new(
            rotation[0][0] * v[0] + rotation[0][1] * v[1] + rotation[0][2] * v[2],
            rotation[1][0] * v[0] + rotation[1][1] * v[1] + rotation[1][2] * v[2],
            rotation[2][0] * v[0] + rotation[2][1] * v[1] + rotation[2][2] * v[2],
        )
    };
    let o = rot(profile.origin) + Vector::from(translation);
    let [u, v, w] = profile.axes.map(rot);
    let (side, v) = if with_axis {
        (&profile.sides[0], v)
    } else {
        (&profile.sides[1], -v)
    };
    let frame = Frame {
        side,
        o,
        u,
        v,
        w,
        zlo: profile.z.0 - profile.grow,
        zhi: profile.z.1 + profile.grow,
        grow: profile.grow,
        reach: profile.reach,
    };
    // The search compares turn keys (monotone in the turn); the pruning level is set on
    // turns, so it is converted at each new best, where the triangle tests reuse it.
    // While no triangle is found the best is the limit, and a node is searched only if
    // it can be met within half of it: the caller's distance steps finish a long turn
    // that meets nothing early more cheaply than a search of every node within 90% of
    // it (measured, wall time per Barrett grasp: sphere -5%, mug -3.5%, wine bottle
    // -2.3%, hammer -0.3%; 0.3 was no better). Once one is found, within 90% of it.
    let limit_key = angle_key(limit);
    let level = |key: f64| {
        let b = key_turn(key);
        let keep = if key >= limit_key { 0.5 } else { 0.9 };
        if b < least {
            f64::NEG_INFINITY
        } else {
            angle_key((keep * b).min(b - 0.5 * least).max(least))
        }
    };
    let cut = std::cell::Cell::new((f64::NAN, f64::NAN));
    let best_turn = std::cell::Cell::new(None);
    let found = tree.find_best(
        angle_key(limit),
        level,
        |node, _| frame.node_turn(node).key,
        |id, best| {
            let Some(t) = corners(id) else {
                return Visit::AtLeast(f64::INFINITY);
            };
            let (at, key) = cut.get();
            let key = if at == best {
                key
            } else {
                let key = level(best);
                cut.set((best, key));
                key
            };
            match frame.triangle_turn(&t, key) {
                (true, turn) => {
                    if turn.key < best {
                        best_turn.set(Some(turn));
                    }
                    Visit::Cost(turn.key)
                }
                (false, bound) => Visit::AtLeast(bound.key),
            }
        },
    );
    let best = found
        .best
        .and(best_turn.get())
        .map_or(limit, |turn| turn.turn() * SHORTEN);
    let angle = best.min(key_turn(found.skipped) * SHORTEN).min(limit);
    (angle.max(0.0), found.best.map(|(t, _)| t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The distance between a point and a segment.
    fn point_segment(p: P2, a: P2, b: P2) -> f64 {
        let d = b.sub(a);
        let l2 = d.norm2();
        let f = if l2 > 0.0 {
            (p.sub(a).dot(d) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        p.sub(P2::new(a.x + f * d.x, a.y + f * d.y)).norm2().sqrt()
    }

    fn inside(poly: &[P2], p: P2) -> bool {
        poly.len() >= 3 && edges(poly).all(|e| e.n.dot(p) <= e.h)
    }

    /// The distance between two convex polygons (0 when they overlap), by brute force.
    fn polygon_distance(a: &[P2], b: &[P2]) -> f64 {
        if a.iter().any(|&p| inside(b, p)) || b.iter().any(|&p| inside(a, p)) {
            return 0.0;
        }
        let mut d = f64::INFINITY;
        for (x, y) in [(a, b), (b, a)] {
            for &p in x {
                for k in 0..y.len() {
                    d = d.min(point_segment(p, y[k], y[(k + 1) % y.len()]));
                }
            }
        }
        // Crossing edges without a vertex inside the other polygon.
        for i in 0..a.len() {
            for k in 0..b.len() {
                let (p, q) = (a[i], a[(i + 1) % a.len()]);
                let (r, s) = (b[k], b[(k + 1) % b.len()]);
                let d1 = q.sub(p).cross(r.sub(p));
                let d2 = q.sub(p).cross(s.sub(p));
                let d3 = s.sub(r).cross(p.sub(r));
                let d4 = s.sub(r).cross(q.sub(r));
                if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
                    return 0.0;
                }
            }
        }
        d
    }

    fn rotated(poly: &[P2], a: f64) -> Vec<P2> {
        let (s, c) = a.sin_cos();
        poly.iter()
            .map(|p| P2::new(c * p.x - s * p.y, s * p.x + c * p.y))
            .collect()
    }

    fn pts(n: usize, lo: f64, hi: f64) -> impl Strategy<Value = Vec<P2>> {
        prop::collection::vec((lo..hi, lo..hi), n)
            .prop_map(|v| v.into_iter().map(|(x, y)| P2::new(x, y)).collect())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn the_first_turn_is_the_first_sampled_contact(
            link in pts(6, -0.03, 0.08),
            tri in pts(3, -0.1, 0.1),
            gap in 0.0f64..0.004,
        ) {
            let side = Side::new(&link);
            let q = hull(&tri);
            let turn = first_turn(&side, &q, &edges(&q).collect::<Vec<_>>(), gap).turn();
            let steps = if turn > 0.0 { 4000 } else { 0 };
            let end = if turn.is_finite() { turn } else { TAU };
            // Never within the gap before the turn found.
            for k in 0..steps {
                let a = end * f64::from(k) / f64::from(steps);
                let d = polygon_distance(&rotated(&side.poly, a), &q);
                prop_assert!(d > gap - 1e-9, "within the gap at {a} before {turn}: {d}");
            }
            // At the turn found, within the gap, unless the pair was not proven apart.
            if turn.is_finite() && turn > 0.0 {
                let d = polygon_distance(&rotated(&side.poly, turn), &q);
                prop_assert!(d <= gap + 1e-9, "at {turn}: {d} > {gap}");
            }
        }

        #[test]
        fn a_lone_points_turn_is_the_general_one(
            link in pts(6, -0.03, 0.08),
            x in (-0.1f64..0.1, -0.1f64..0.1),
            gap in 0.0f64..0.004,
        ) {
            let side = Side::new(&link);
            let x = P2::new(x.0, x.1);
            let (a, b) = (point_turn(&side, x, gap), first_turn(&side, &[x], &[], gap));
            prop_assert_eq!(a.key.to_bits(), b.key.to_bits());
            prop_assert_eq!(a.turn().to_bits(), b.turn().to_bits());
        }

        #[test]
        fn turn_keys_order_turns_as_the_angles_do(
            angles in prop::array::uniform2(0.0f64..TAU),
            lengths in prop::array::uniform2(1e-6f64..10.0),
            start in 0.0f64..TAU,
        ) {
            let dir = |a: f64, r: f64| P2::new(r * a.cos(), r * a.sin());
            let a = dir(start, lengths[0]);
            let turns = angles.map(|t| {
                let b = dir(start + t, lengths[1]);
                (turn(a, b), turn_key(a, b))
            });
            for (t, key) in turns {
                prop_assert!((0.0..4.0).contains(&key), "key {key} of turn {t}");
                // The key's inverse gives the turn back, and the turn the key.
                let back = key_turn(key);
                prop_assert!((back - t).abs() < 1e-12 || (back - t).abs() > TAU - 1e-12, "{back} from {key} of {t}");
                let again = angle_key(t);
                prop_assert!((again - key).abs() < 1e-12 || (again - key).abs() > 4.0 - 1e-12, "{again} for {t}, {key}");
            }
            let [(t0, k0), (t1, k1)] = turns;
            // Apart by more than round-off, the keys order the turns the same way.
            if (t0 - t1).abs() > 1e-12 {
                prop_assert_eq!(t0 < t1, k0 < k1, "turns {} {}, keys {} {}", t0, t1, k0, k1);
            }
        }
    }

    #[test]
    fn turn_keys_rise_through_each_quarter() {
        let a = P2::new(2.0, 0.0);
        let mut last = -1.0;
        for k in 0..64 {
            let t = TAU * f64::from(k) / 64.0;
            let key = turn_key(a, P2::new(t.cos(), t.sin()));
            assert!(key > last, "key {key} at {t} after {last}");
            last = key;
        }
        assert_eq!(turn_key(a, a), 0.0);
        assert_eq!(turn_key(a, P2::new(-1.0, 0.0)), 2.0);
        let mut least = LeastTurn::new();
        assert_eq!(least.turn(), f64::INFINITY);
        least.offer(a, P2::new(0.0, -1.0));
        least.offer(a, P2::new(0.0, 1.0));
        least.offer(a, P2::new(-1.0, 0.0));
        assert!((least.turn() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    /// The least exact turn over the triangles under node `id`, checking on the way that
    /// every node's bound is at most it.
    fn checked(frame: &Frame<'_>, tree: &SurfaceTree, tris: &[[Vector; 3]], id: usize) -> f64 {
        let node = &tree.nodes[id];
        let least = match node.children() {
            Some((a, b)) => checked(frame, tree, tris, a).min(checked(frame, tree, tris, b)),
            None => node
                .leaf()
                .map(|k| {
                    frame
                        .triangle_turn(&tris[tree.order[k] as usize], f64::INFINITY)
                        .1
                        .turn()
                })
                .fold(f64::INFINITY, f64::min),
        };
        let bound = frame.node_turn(node).turn();
        assert!(
            bound <= least,
            "node {id}: bound {bound} > least turn {least}"
        );
        least
    }

    #[test]
    fn node_bounds_never_exceed_the_turns_of_their_triangles() {
        let mesh = crate::objects::uv_sphere(nalgebra::Point3::new(0.05, 0.02, 0.0), 0.04, 24, 13);
        let tris: Vec<[Vector; 3]> = mesh
            .triangles
            .iter()
            .map(|t| {
                t.map(|i| {
                    let v = mesh.vertices[i as usize];
                    Vector::new(v.x, v.y, v.z)
                })
            })
            .collect();
        let tree = SurfaceTree::new(&tris);
        let points: Vec<([f64; 3], f64)> = [-0.012, 0.08]
            .into_iter()
            .flat_map(|x| [-0.012, 0.014].map(move |y| (x, y)))
            .flat_map(|(x, y)| [-0.01, 0.01].map(move |z| ([x, y, z], 0.0)))
            .collect();
        let profile = Profile::new(&points, [0.0; 3], [0.0, 0.0, 1.0], 5e-5).unwrap();
        let mut met = 0;
        for k in 0..24 {
            let a = f64::from(k) * 0.7;
            let (s, c) = a.sin_cos();
            // The axis tilted about x by a varying angle and the link turned about it.
            let (st, ct) = (0.3 * a).sin_cos();
            let rotation = [[c, -s * ct, s * st], [s, c * ct, -c * st], [0.0, st, ct]];
            for with_axis in [true, false] {
                let (side, sign) = if with_axis {
                    (&profile.sides[0], 1.0)
                } else {
                    (&profile.sides[1], -1.0)
                };
                let col = |j: usize| Vector::new(rotation[0][j], rotation[1][j], rotation[2][j]);
                let frame = Frame {
                    side,
                    o: Vector::ZERO,
                    u: col(0),
                    v: col(1) * sign,
                    w: col(2),
                    zlo: profile.z.0 - profile.grow,
                    zhi: profile.z.1 + profile.grow,
                    grow: profile.grow,
                    reach: profile.reach,
                };
                if checked(&frame, &tree, &tris, 0).is_finite() {
                    met += 1;
                }
            }
        }
        assert!(met >= 12, "{met} frames meet the sphere");
    }

    #[test]
    fn a_box_about_an_inner_axis_meets_a_point_ahead_where_its_face_does() {
        // A box x in [-0.01, 0.08], y in [-0.01, 0.012] about the origin: a triangle
        // corner at radius 0.05 and angle 0.6 is first met by the face y = 0.012 grown by
        // the gap, at the turn 0.6 - asin((0.012 + gap) / 0.05).
        let gap = 1e-3;
        let link = [
            P2::new(-0.01, -0.01),
            P2::new(0.08, -0.01),
            P2::new(0.08, 0.012),
            P2::new(-0.01, 0.012),
        ];
        let side = Side::new(&link);
        let c = P2::new(0.05 * 0.6f64.cos(), 0.05 * 0.6f64.sin());
        let q = [
            c,
            P2::new(c.x + 0.01, c.y + 0.02),
            P2::new(c.x - 0.005, c.y + 0.02),
        ];
        let want = 0.6 - ((0.012 + gap) / 0.05f64).asin();
        let q = hull(&q);
        let got = first_turn(&side, &q, &edges(&q).collect::<Vec<_>>(), gap).turn();
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }

    #[test]
    fn clipping_keeps_the_part_within_the_heights_counter_clockwise() {
        // Clockwise corners with heights 2(x + y): the band 0.5..1 lies between the lines
        // x + y = 0.25 and 0.5.
        let p = [P2::new(0.0, 0.0), P2::new(0.0, 1.0), P2::new(1.0, 0.0)];
        let cut = clip(&p, &[0.0, 2.0, 2.0], 0.5, 1.0).unwrap();
        let pts = cut.points();
        assert_eq!(pts.len(), 4);
        for x in pts {
            let s = x.x + x.y;
            assert!((0.25 - 1e-12..=0.5 + 1e-12).contains(&s), "{x:?}");
        }
        let area: f64 = (0..4).map(|k| pts[k].cross(pts[(k + 1) % 4])).sum();
        assert!(area > 0.0);
        assert!(clip(&p, &[3.0, 4.0, 5.0], 0.5, 1.0).is_none());
        // Seen edge-on: the segment between its farthest corners.
        let flat = [P2::new(0.0, 0.0), P2::new(2.0, 0.0), P2::new(1.0, 0.0)];
        let seg = clip(&flat, &[0.0; 3], -1.0, 1.0).unwrap();
        assert_eq!(seg.points().len(), 2);
        assert_eq!((seg.points()[0].x - seg.points()[1].x).abs(), 2.0);
    }
}

//! The grasp policy GP(p0, O) of thesis 4.1.1.1 and 5.3.2: from a pregrasp with the
//! fingers open, advance along the approach direction to the first contact, close every
//! finger until it touches or reaches its limit, and collect the contacts.
//!
//! How each phase is done (GraspIt!'s procedures are in the reference sheet, section 4):
//!
//! 1. **Placement.** The palm goes to the pregrasp pose (object frame), posture DoFs (the
//!    Barrett spread) to the pregrasp value, closing DoFs open. If any link overlaps the
//!    object (meets a triangle, or lies inside a closed mesh), the hand backs off along
//!    -approach in steps of [`GraspConfig::backoff_step`] until free, as GraspIt!'s
//!    `findInitialContact`; past [`GraspConfig::max_backoff`] the result is
//!    [`GraspStatus::StartInCollision`].
//! 2. **Approach.** Every link shape is swept along +approach with parry's linear shape
//!    cast against the object's triangle mesh (exact time of impact, so no thin part can
//!    be tunnelled through); the hand moves to the earliest impact, stopping a quarter of
//!    the contact threshold short. No impact before the hand has passed the object (or
//!    [`GraspConfig::max_approach`]) gives [`GraspStatus::Missed`].
//! 3. **Closing.** All closing DoFs advance together at one unit (rad or m) per unit of a
//!    common time `s`, as GraspIt!'s autoGrasp with its default DoF velocities. Each
//!    (moving link, object) and (link, link) pair is advanced by *conservative
//!    advancement*: with `d` the current distance and `B` a bound on how fast any point
//!    of the pair can move per unit `s`, the pair cannot meet before `s + d / B`. `B`
//!    sums, over the moving joints from the palm to the link, |joint rate| times a lever
//!    arm that holds in every configuration (chain lengths plus the link's bounding
//!    sphere), or, where tighter, the bound of the configuration at hand: the largest over
//!    the link's shape vertices of the summed |rate| times distance to each moving axis,
//!    grown by how fast those distances can change until the next stop (a bent Barrett
//!    distal link moves at about 70% of its lever bound). This is exact in the sense the
//!    approach is (a pair is never advanced past its first contact, whatever the
//!    geometry's thickness) and it handles every joint chain: a Barrett distal link
//!    turns about two parallel axes at once while its proximal joint still moves, which
//!    is no single fixed-centre rotation, so parry's
//!    `cast_shapes_nonlinear` cannot express it (a test checks the two agree where parry's
//!    can: one hinge). Distances come from GJK against the candidate triangles of a
//!    nearer-first search of the object's surface tree (boxes plus normal slabs, see
//!    `tree`), started from the pair's last closest triangle (for boxes and hulls a GJK
//!    on their vertices in the object frame, `gjk`, about a third cheaper than parry's
//!    through a pose and a virtual support map, started from the simplex of the pair's
//!    last query, which usually holds the closest feature already; parry's for round
//!    shapes). Up to the
//!    contact threshold the search prunes at the best distance less the target gap (a
//!    quarter of the threshold), beyond it at 80% of the excess over the target gap (up
//!    to 2 mm) or half the distance (beyond), returning the smaller of the best distance
//!    found and the smallest bound it pruned at (at least that level, usually near the
//!    distance), which only shortens the steps. A pair whose bound is under half the
//!    contact threshold is a contact unless the link is clearly moving away from it
//!    (GraspIt!'s `contactsPreventMotion`): its distance is then under three quarters
//!    of the threshold, so the contacts phase finds it. (Searching exactly there opened
//!    five times the nodes: a flat face almost tangent to a fine mesh has many triangles
//!    within a few hundredths of a millimetre of the closest.)
//!    A link turning about its own hinge alone (a proximal link; a distal one once its
//!    proximal joint is held) first takes its due time from the first turn at which it
//!    can come within the target gap, found in the plane of the turn (`hinge`: exact for
//!    a prism about the axis, a lower bound for any convex link): one search in place of
//!    the many steps of a link whose nearest object point lies off its path. It is
//!    found once per pair, and used where it lets the link travel at least
//!    `SWEEP_MIN_STEP` (3 mm); the distance steps finish the approach.
//!    Stop rules (sheet 1.5): a contact on a link stops the moving joints from the palm to
//!    that link. With a breakaway DoF only those joints stop and the DoF's other joints
//!    keep closing (a Barrett proximal contact lets the distal joint wrap on); without
//!    breakaway the whole DoF stops. Self-collisions (pairs the hand enables, and not
//!    already within the threshold in the open hand, as GraspIt!'s load-time rule) stop
//!    fingers the same way.
//! 4. **Contacts.** parry contact manifolds of every link shape against each nearby
//!    triangle with the contact threshold as prediction: a face lying on the object gives
//!    the clipped patch corners, not one point (a hull's manifold is parry's feature
//!    clipping along the vertex GJK's separating direction, the same points up to
//!    round-off; the clipping of box and hull features is `patch`, which gives parry's
//!    points in parry's order up to round-off: 13% fewer instructions in the contacts
//!    phase on the sphere, 0.9-3.7% fewer per grasp on the sphere, mug, hammer and wine
//!    bottle). (The nearby triangles are found with the
//!    link's last separating direction from the closing phase as one more separating
//!    axis, which only rules out triangles farther than the threshold.) Points closer than the threshold are
//!    contacts; on a curved surface that includes the band around the tangent point where
//!    the gap is still under the threshold, as in GraspIt!. Duplicates within
//!    [`GraspConfig::merge_radius`] on both bodies (same link) are merged keeping the
//!    closer pair (GraspIt!'s `CONTACT_DUPLICATE_THRESHOLD`): points are taken closest
//!    first and one is dropped if a kept one lies within the radius on both bodies.
//!    GraspIt!'s optional reduction of coplanar groups to their outline is not done. Each
//!    contact gets the static friction coefficient of (link material, object material)
//!    from the [`FrictionTable`].
//!
//! Everything is deterministic (single-threaded, no hashing-order dependence, fresh
//! parry workspaces): the same inputs give bit-identical outcomes.
//!
//! Performance (bench `grasp` and example `grasp_timing`, one core). The figures of this
//! paragraph predate the bound changes measured at its end, which took a quarter of the
//! instructions off (a Barrett grasp on the sphere went from 3.61 M to 2.70 M, counted
//! with valgrind over `grasp_timing`), and the changes after them another tenth (2.70 M
//! to 2.42 M): GJK starting from the last simplex of the same pair, of the same cast or
//! of the neighbouring triangle of a contact patch (4-6% on the sphere, mug, hammer and
//! wine bottle; from a direction it took five to seven iterations), a static link's
//! extent along a finger's plane normal and a finger link's along its own kept from the
//! start of closing (1.1-1.7%), the links' lever speeds kept from one frozen joint to the
//! next (1.8-1.9%), one codegen unit for tg-core and parry (1.35%), and the nodes'
//! oriented boxes kept as centre and half extents (0.6-1.2%); and then 2.42 M to 2.14 M
//! (11.5%): the contacts' own feature clipping (`patch`, 3.7% on the sphere), the hinge
//! search on turn keys without an `atan2` per bound (0.6-1.9%) and with a lone-point
//! routine for its disk bounds (0.5-1.7%), link extents and speed bounds walking the
//! corners directly instead of an iterator chain (2.1-2.8%), the approach's box bound
//! stopping at its first settling axis (0.2-1.0%) and its triangles' normal axis tried
//! last (0.1-0.6%), and fewer moves and reallocations of per-query buffers and passes
//! over a hull's vertices (0.9-1.0%).
//! An approach search over the surface tree instead of parry's BVH took 5% off on the
//! sphere but cost 0.5-1.1% on every other object measured, so it was left out. Where the figures were
//! taken (a Barrett grasp on the 10k-triangle sphere, measured with throwaway timers on
//! a machine where its median was about 630 us), the approach is about a tenth (3.5
//! casts, 1.4 of them hits: shapes go in the order they can reach the object's box, so
//! the earliest hit usually bounds the rest), the contacts over a quarter, and the closing phase the rest, of which the
//! object distances are most (about 67 per grasp: 44 farther than 2 mm at about 2.7 us
//! each, where a finger sweeping past the object shortens its distance slowly against
//! its speed bound; 16 between 0.2 and 2 mm at about 7 us, where a flat link face almost
//! tangent to a finely tessellated surface leaves many near-best triangles per query,
//! with about 5 GJK calls of which 3 find nothing better; 7 nearer at about 4 us), then
//! the link pairs (about 85 evaluations, nearly all far apart, for about a fifth of the
//! closing phase with their poses and bounds). Link pairs are cheap to query, so they
//! skip the configuration's speed bound beyond 3 mm; a pair whose links both
//! keep their extents along one plane normal (a Barrett finger turns in its plane) is
//! dropped when those extents are apart, and otherwise is also kept apart for as long as
//! that gap lasts at the other link's speed across the plane (141 evaluations before
//! these two). A pair stops trying that slab bound once it gives no longer step than
//! the distance: it almost never wins after that (link-pair evaluations grow by 0.2%
//! or less), and dropping it saves 1-3% of the instructions per grasp on every object
//! measured.
//! A link is placed again only when its joint value or its parent moved.
//! The lone-hinge turns (about 3.5 searches per grasp, of about 90 node bounds each on
//! the sphere) cut the object evaluations from about 66 to 41 per grasp on the sphere
//! and from 71 to 42 on the mug; they cost about what they save on the finely
//! tessellated sphere (2.7% more instructions per grasp) and save 6-14% elsewhere (the
//! built-in mug, wine bottle, hammer and screwdriver, the scanned mug and drill). A
//! second turn per pair, or a search stopping farther short of the least turn than a
//! tenth, cost more than they saved; but until it meets a triangle a search need only
//! look within half of its limit (the turn to the DoF's end, often far past any
//! contact): the distance steps finish a long turn that meets nothing early for less
//! than the nodes out to 90% of it cost (wall time per Barrett grasp, median of
//! `grasp_timing`: sphere -5%, mug -3.5%, wine bottle -2.3%, hammer -0.3%).
//! The surface tree's slabs, the warm start, the hint axis updated by each better
//! triangle and the relaxed bounds keep the searches short. A hull's face planes rule
//! a triangle out before its GJK where one proves it at least the best distance away
//! (all that GJK would prove there, so outcomes are bit-identical): on the sphere 86%
//! of the near GJK calls of a hull found nothing better, and the faces save 3.7% of the
//! instructions per grasp there, 0.5% on the mug and within 0.1% either way on the
//! hammer and wine bottle. Ruling out at the pruning level instead (bounds below the
//! best shorten the steps), or the front face as one more node axis, cost more on the
//! mug than they saved. Tests that cost more than they pruned were then taken out of the
//! bounds, each measured by instructions per grasp on the sphere, mug, hammer and wine
//! bottle (see `Extents::gap_to_node` and `Extents::gap_to_triangle`): the exact
//! projection of a hull onto a node's slab normal (3-4.5%), a triangle's normal for
//! hulls and round shapes (1-5%), and the node's slab normal against the link's box,
//! the node's axis-aligned box along the link's axes, with the hint tried first (2.6-4.9%
//! together); and a triangle's bound stops at its first axis that reaches the pruning
//! level, the hint first (3-10%). Bounds that differ change the steps, so a finger stops
//! elsewhere in the contact band: over 2,400 grasps no status changed; most joints moved
//! by a few mrad (a distal link wrapping onto a grazing contact moves most), and in one
//! grasp a distal link that had stopped 0.1 mm from another finger's distal link passed
//! it, its proximal joint having stopped 5 mrad earlier, and closed on to its limit
//! (82 mrad further).
//! Three ways to take fewer steps were measured and dropped, because each search grew
//! dearer by more than the steps shrank: evaluating a pair ahead of its due time (the
//! bound holds both ways in time), cutting the proximal boxes into slabs with their own
//! speeds, and a search keyed by time to impact in which every object point moves, seen
//! from a link turning about one hinge, at the rate times its distance from the axis
//! (half the proximal evaluations, but each search had to open the fast-moving far nodes).
//! Also measured and dropped: a search that climbs from the warm triangle's leaf instead
//! of descending from the root (5% fewer node bounds, no faster), letting GJK give up at
//! the search's pruning level rather than at the best distance (slower: the search prunes
//! by the best it has found, so a better triangle found early pays for itself), and the
//! approach's casts on the surface tree with its slab bounds instead of parry's tree (no
//! faster).
//! Directional conservative advancement (the C2A idea: along the last separating
//! direction `n` a triangle's separation shrinks only at the link's approach speed along
//! `n`, which grows at most at the link's acceleration bound, 3 |omega| times its lever
//! speed; each triangle is safe until the later of that and its plain bound) was also
//! measured and dropped. Exact over every triangle it would cut the object evaluations
//! from 69 to 47 per grasp; as a search keyed by that time it cut them to 59-63, but each
//! search opened 50-60 nodes with 12-16 GJK calls (over 100 nodes between 0.5 and 2 mm)
//! where a distance search opens 23, so grasps were 2.5 times slower. Beyond about a
//! third of a radian the quadratic growth term makes the directional bound weaker than
//! the plain one, so far away only the plain bound prunes, and near the object the search
//! has to open the whole patch under the link. Padding the tree nodes by 55% changed
//! nothing (the node bounds are not memory-bound), and the relaxation constants sit on a
//! plateau (`RELAX` 1.25 to 3, `NEAR_FRACTION` 0.6 to 0.9 in `parry`: within noise).
//! Within noise too (about 3% or less, each way): a triangle's separating-axis bound
//! standing in for its distance beyond 4 mm (no GJK far away, but looser steps), a
//! link's speed bound reused while its growth term stays within 5-20% of it (half the
//! bound computations, 5% more evaluations), the contact search's GJK started from the
//! closing phase's separating direction, and at 0.2 to 0.3 mm pruning at the best less
//! the target gap instead of at the threshold. Also dropped, by instructions per grasp: tree
//! leaves of 12 or 16 triangles (1.5% fewer on the sphere but 2.2% more on the mug), the
//! approach direction as a seventh cast axis (0.6% more), ordering the casts by a few
//! levels of the surface tree (no better than by the object's box), and the lever bound
//! for every link pair (worse than only beyond 3 mm).
//! Measured and dropped later, by instructions per grasp against the same head: the
//! lone-hinge turn extended to a distal link carried by its turning proximal joint (the
//! distal polygon's arcs through a window of the proximal turn, covered by their end
//! and tangent points and searched about the proximal axis: a third fewer distal
//! evaluations, but each search costs what the far evaluations it replaces did, so -5%
//! on the sphere and hammer and +1.7 to +11% on the mug, wine bottle, PSB m1101 and the
//! scanned pitcher; narrower windows after a hit were worse); a plane bound for the
//! near phase (every triangle within three distances of the link below a height along
//! the separating direction, and each link vertex timed by its own speed, since the
//! closest point approaches at a third to a half of the link's bound: finding the height
//! costs two distance searches, +7 to +22%); the lone-hinge search stopping nearer the
//! least turn (+1 to +14%); the search descending the warm triangle's leaf path without
//! bounds (no gain at any distance below which it was used: far searches prune at the
//! root); world-axis-only bounds for nodes over 40 mm across (+4% on the sphere, -2.5%
//! on the mug, worse for smaller nodes). Whole-program LTO saved 2% and `x86-64-v3` code
//! 17% of the instructions, neither clearly out of this machine's timing noise (later,
//! fat LTO saved 2.6%, and 1.2% once tg-core and parry had one codegen unit each; and
//! `target-cpu=native` on a Zen 3 cost 6.7% more: its fused multiply-adds round
//! differently, so the steps differ).
//! Also measured and dropped: in the contacts phase, three quarters of the triangles
//! with points under the threshold give only duplicates (on the sphere, 43 of 49), so
//! taking triangles by rising separation bounds and skipping one whose corners all lie
//! within the merge radius (less both separations) of a kept point is exact, but it
//! skipped 3 of 55 manifolds there (the triangles are about as wide as the radius) and
//! cost 3.7% more than it saved; and an exact shortcut for GJK where the closest pair
//! is a face and a vertex would apply to about a quarter of the calls (edges meet in
//! the rest).

pub mod friction;
mod gjk;
mod hinge;
mod parry;
mod patch;
#[cfg(test)]
mod tests;
mod tree;

use std::cell::Cell;

use nalgebra::{Isometry3, Point3, Translation3, Unit, Vector3};

pub use friction::FrictionTable;
pub(crate) use parry::hull_vertices;

use crate::hand::{Closing as ClosingDir, Hand, HandError, JointKind};
use crate::mesh::TriMesh;
use crate::sample::{Pose, Pregrasp};
use parry::{LinkShape, ObjectShape, RawContact};

/// GraspIt!'s contact threshold, 0.2 mm (reference sheet 4, `Contact::THRESHOLD`).
pub const DEFAULT_CONTACT_THRESHOLD: f64 = 0.2e-3;

/// GraspIt!'s duplicate-contact radius, 3 mm (`CONTACT_DUPLICATE_THRESHOLD`).
pub const DEFAULT_MERGE_RADIUS: f64 = 3e-3;

/// The default object material: the thesis assumes hard plastic objects (5.3.3).
pub const DEFAULT_OBJECT_MATERIAL: &str = "plastic";

/// A failure to set up or run the grasp policy (bad input, never a grasp outcome).
#[derive(Debug, thiserror::Error)]
pub enum GraspError {
    /// The object mesh cannot be used (non-finite vertex, index out of range, no area).
    #[error("object mesh: {0}")]
    BadMesh(String),
    /// A hand shape that parry cannot represent.
    #[error("hand: {0}")]
    BadHand(String),
    /// The hand rejected a DoF vector.
    #[error(transparent)]
    Hand(#[from] HandError),
    /// The pregrasp is not usable (non-finite pose, non-unit rotation, spread outside [0, 1]).
    #[error("pregrasp: {0}")]
    BadPregrasp(String),
    /// A material missing from the friction table.
    #[error("unknown material '{name}' (not in the friction table)")]
    UnknownMaterial {
        /// The material name (or pair).
        name: String,
    },
    /// A configuration value out of range.
    #[error("{name} = {value}: {reason}")]
    InvalidConfig {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A collision query parry does not support for these shapes.
    #[error("collision query failed: {0}")]
    Query(String),
}

/// Settings of the grasp policy (SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct GraspConfig {
    /// Pairs closer than this are in contact (m); GraspIt!'s 0.2 mm.
    pub contact_threshold: f64,
    /// Contacts of one link closer than this on both bodies are merged (m); 3 mm.
    pub merge_radius: f64,
    /// The longest approach travel (m); infinite means "until the hand has passed the object".
    pub max_approach: f64,
    /// The longest back-off from a pregrasp in collision (m).
    pub max_backoff: f64,
    /// The back-off step (m).
    pub backoff_step: f64,
    /// Static friction coefficients by material.
    pub friction: FrictionTable,
    /// A cap on pair distance evaluations while closing, so no input can loop for long.
    pub max_evaluations: usize,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            contact_threshold: DEFAULT_CONTACT_THRESHOLD,
            merge_radius: DEFAULT_MERGE_RADIUS,
            max_approach: f64::INFINITY,
            // GraspIt!'s findInitialContact(200 mm) backs off in moveDist/2 steps; finer
            // steps keep the start closer to the pregrasp.
            max_backoff: 0.2,
            backoff_step: 0.01,
            friction: FrictionTable::graspit(),
            max_evaluations: 20_000,
        }
    }
}

impl GraspConfig {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), GraspError> {
        let check = |name: &'static str, value: f64, ok: bool, reason: &'static str| {
            if ok {
                Ok(())
            } else {
                Err(GraspError::InvalidConfig {
                    name,
                    value,
                    reason,
                })
            }
        };
        let t = self.contact_threshold;
        check(
            "contact_threshold",
            t,
            t.is_finite() && t > 0.0,
            "must be a positive finite length (m)",
        )?;
        let r = self.merge_radius;
        check(
            "merge_radius",
            r,
            r.is_finite() && r >= 0.0,
            "must be a finite non-negative length (m)",
        )?;
        let a = self.max_approach;
        check(
            "max_approach",
            a,
            !a.is_nan() && a > 0.0,
            "must be positive (infinite allowed)",
        )?;
        let b = self.max_backoff;
        check(
            "max_backoff",
            b,
            b.is_finite() && b >= 0.0,
            "must be a finite non-negative length (m)",
        )?;
        let s = self.backoff_step;
        check(
            "backoff_step",
            s,
            s.is_finite() && s > 0.0,
            "must be a positive finite length (m)",
        )?;
        check(
            "max_backoff / backoff_step",
            b / s,
            b / s <= 1e5,
            "at most 100000 back-off steps",
        )?;
        check(
            "max_evaluations",
            self.max_evaluations as f64,
            self.max_evaluations > 0,
            "must be positive",
        )
    }
}

/// An object prepared for grasping: its parry mesh (built once) and its material.
pub struct GraspObject {
    shape: ObjectShape,
    material: String,
}

impl std::fmt::Debug for GraspObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GraspObject")
            .field("material", &self.material)
            .field("closed", &self.shape.is_closed())
            .finish_non_exhaustive()
    }
}

impl GraspObject {
    /// Prepares `mesh` (object frame, metres) with the default material (plastic).
    pub fn new(mesh: &TriMesh) -> Result<Self, GraspError> {
        Ok(Self {
            shape: ObjectShape::new(mesh)?,
            material: DEFAULT_OBJECT_MATERIAL.to_string(),
        })
    }

    /// The same object made of `material` (a name in the friction table).
    pub fn with_material(mut self, material: &str) -> Self {
        self.material = material.to_string();
        self
    }

    /// The object's material name.
    pub fn material(&self) -> &str {
        &self.material
    }

    /// Whether the mesh is closed (every edge in two triangles), so "inside" is defined.
    pub fn is_closed(&self) -> bool {
        self.shape.is_closed()
    }
}

/// How the policy ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspStatus {
    /// The hand touched the object, closed, and has contacts with it.
    Ok,
    /// No contact along the whole approach.
    Missed,
    /// The hand overlapped the object at the pregrasp and backing off did not free it.
    StartInCollision,
    /// The approach touched but no contact with the object remained after closing.
    NoContactAfterClose,
}

impl GraspStatus {
    /// The status as a lowercase word (`ok`, `missed`, `start_in_collision`, `no_contact_after_close`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Missed => "missed",
            Self::StartInCollision => "start_in_collision",
            Self::NoContactAfterClose => "no_contact_after_close",
        }
    }
}

/// One hand-object contact, in the object frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// The contact point on the object's surface.
    pub point: Point3<f64>,
    /// The matching point on the link's surface.
    pub hand_point: Point3<f64>,
    /// The contact normal, pointing into the object (the direction the link pushes).
    pub normal: Unit<Vector3<f64>>,
    /// The hand link's index.
    pub link: usize,
    /// The object triangle's index in the mesh given to [`GraspObject::new`].
    pub triangle: usize,
    /// The signed gap between the bodies (m; negative is penetration).
    pub separation: f64,
    /// The static friction coefficient (link material against object material).
    pub mu: f64,
}

/// The result of the grasp policy: status, final hand configuration and contacts.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspOutcome {
    /// How the policy ended.
    pub status: GraspStatus,
    /// The final DoF values.
    pub dofs: Vec<f64>,
    /// The final joint values (breakaway can put them off the DoF couplings).
    pub joints: Vec<f64>,
    /// Every link's pose in the object frame, by link index.
    pub link_poses: Vec<Isometry3<f64>>,
    /// The final palm pose in the object frame.
    pub palm_pose: Pose,
    /// Signed palm travel along the approach from the pregrasp (m; negative after a back-off).
    pub approach_travel: f64,
    /// The hand-object contacts (empty unless the status is `Ok`).
    pub contacts: Vec<Contact>,
}

/// The grasp policy for one hand: its parry shapes and motion bounds, built once.
pub struct GraspSim {
    hand: Hand,
    config: GraspConfig,
    /// Parry shapes per link.
    shapes: Vec<Vec<LinkShape>>,
    /// Per link, for each joint from the palm to it: (joint, lever arm bound), see [`lever_arms`].
    levers: Vec<Vec<(usize, f64)>>,
    /// Link pairs whose collisions the hand enables, both with shapes.
    self_pairs: Vec<(usize, usize)>,
    /// Per link, the joints on its path from the palm, palm first.
    chains: Vec<Vec<usize>>,
    /// Per link, its own revolute joint (the one it hangs from), see [`OwnHinge`].
    own: Vec<Option<OwnHinge>>,
    /// Per link with an own revolute joint, the link seen along its axis (see `hinge`).
    profiles: Vec<Option<hinge::Profile>>,
}

/// A link's own revolute joint: its axis is fixed in the link frame, so the distance of
/// every shape vertex from it is a constant that [`CloseState::link_motion`] need not
/// recompute.
#[derive(Debug, Clone)]
struct OwnHinge {
    /// The joint.
    joint: usize,
    /// Per bounding point of the link's shapes ([`LinkShape::bounding_points`], in order,
    /// its pad added): the distance from the axis (m).
    dist: Vec<f64>,
    /// The largest of them.
    max: f64,
    /// The axis and a point on it, in the link frame.
    axis: Vector3<f64>,
    origin: Point3<f64>,
}

impl OwnHinge {
    /// The own hinge of `link`, if it hangs from a revolute joint.
    fn of(hand: &Hand, link: usize, shapes: &[LinkShape]) -> Option<Self> {
        let (joint, j) = hand
            .joints()
            .iter()
            .enumerate()
            .find(|(_, j)| j.child == link && j.kind == JointKind::Revolute)?;
        // The child frame is parent * origin * rotation(q) * post; the rotation keeps its
        // own axis, so in the child frame the axis is post^-1 of the line through the
        // joint frame's origin.
        let back = j.post.inverse();
        let axis = back.rotation * j.axis.into_inner();
        let origin = Point3::from(back.translation.vector);
        let dist: Vec<f64> = shapes
            .iter()
            .flat_map(LinkShape::bounding_points)
            .map(|(p, pad)| axis.cross(&(p - origin)).norm() + pad)
            .collect();
        let max = dist.iter().copied().fold(0.0, f64::max);
        Some(Self {
            joint,
            dist,
            max,
            axis,
            origin,
        })
    }

    /// The link seen along this axis, its events stopping `gap` short.
    fn profile(&self, shapes: &[LinkShape], gap: f64) -> Option<hinge::Profile> {
        let points: Vec<([f64; 3], f64)> = shapes
            .iter()
            .flat_map(LinkShape::bounding_points)
            .map(|(p, pad)| ([p.x, p.y, p.z], pad))
            .collect();
        let (o, w) = (self.origin, self.axis);
        hinge::Profile::new(&points, [o.x, o.y, o.z], [w.x, w.y, w.z], gap)
    }
}

impl std::fmt::Debug for GraspSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GraspSim")
            .field("hand", &self.hand.name())
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl GraspSim {
    /// Prepares the policy for `hand`; every link material must be in the friction table.
    pub fn new(hand: Hand, config: GraspConfig) -> Result<Self, GraspError> {
        config.validate()?;
        let mut shapes = Vec::with_capacity(hand.links().len());
        for link in hand.links() {
            if !config.friction.materials().contains(&link.material) {
                return Err(GraspError::UnknownMaterial {
                    name: link.material.clone(),
                });
            }
            let mut converted = Vec::with_capacity(link.shapes.len());
            for (i, s) in link.shapes.iter().enumerate() {
                converted.push(LinkShape::new(
                    s,
                    &format!("link '{}' shape {i}", link.name),
                )?);
            }
            shapes.push(converted);
        }
        let levers = lever_arms(&hand, &shapes)?;
        let has_shapes = |l: usize| shapes.get(l).is_some_and(|s| !s.is_empty());
        let self_pairs = hand
            .self_collision_pairs()
            .into_iter()
            .filter(|&(a, b)| has_shapes(a) && has_shapes(b))
            .collect();
        let chains = (0..hand.links().len())
            .map(|l| hand.joint_path(l))
            .collect();
        let own: Vec<Option<OwnHinge>> = (0..hand.links().len())
            .map(|l| OwnHinge::of(&hand, l, shapes.get(l).map_or(&[][..], |s| s.as_slice())))
            .collect();
        let target = 0.25 * config.contact_threshold;
        let profiles = own
            .iter()
            .enumerate()
            .map(|(l, o)| {
                let link = shapes.get(l).map_or(&[][..], |s| s.as_slice());
                o.as_ref().and_then(|o| o.profile(link, target))
            })
            .collect();
        Ok(Self {
            hand,
            config,
            shapes,
            levers,
            self_pairs,
            chains,
            own,
            profiles,
        })
    }

    /// The hand.
    pub fn hand(&self) -> &Hand {
        &self.hand
    }

    /// The configuration.
    pub fn config(&self) -> &GraspConfig {
        &self.config
    }

    /// Runs the policy from a pregrasp: its `spread` in [0, 1] maps linearly onto the range
    /// of every posture DoF (Barrett: spread 0..180 degrees).
    pub fn simulate(
        &self,
        object: &GraspObject,
        pregrasp: &Pregrasp,
    ) -> Result<GraspOutcome, GraspError> {
        let s = pregrasp.spread;
        if !(0.0..=1.0).contains(&s) {
            return Err(GraspError::BadPregrasp(format!(
                "spread {s} is outside [0, 1]"
            )));
        }
        let dofs: Vec<f64> = self
            .hand
            .dofs()
            .iter()
            .map(|d| match d.closing {
                ClosingDir::None => d.lower + s * (d.upper - d.lower),
                _ => d.open_value(),
            })
            .collect();
        self.simulate_at(object, &pregrasp.pose, &dofs)
    }

    /// Runs the policy from a palm pose (object frame) and a DoF vector whose posture
    /// DoFs are used as given (clamped); closing DoFs start open whatever their value.
    pub fn simulate_at(
        &self,
        object: &GraspObject,
        pose: &Pose,
        dofs: &[f64],
    ) -> Result<GraspOutcome, GraspError> {
        let palm0 = checked_isometry(pose)?;
        let mut dofs = self.hand.clamp_dofs(dofs)?;
        for (q, d) in dofs.iter_mut().zip(self.hand.dofs()) {
            if d.closing != ClosingDir::None {
                *q = d.open_value();
            }
        }
        let mut mu = Vec::with_capacity(self.hand.links().len());
        for link in self.hand.links() {
            mu.push(
                self.config
                    .friction
                    .lookup(&link.material, &object.material)?,
            );
        }
        let joints0 = self.hand.joint_values(&dofs)?;
        let rel: Vec<Isometry3<f64>> = self
            .hand
            .forward_joints(&joints0)?
            .into_iter()
            .map(|p| p.pose)
            .collect();
        let approach = palm0.rotation * self.hand.approach().direction.into_inner();
        let along = |palm: &Isometry3<f64>, t: f64| Translation3::from(approach * t) * palm;
        let tau = self.config.contact_threshold;
        let outcome = |status, palm: Isometry3<f64>, travel, joints: Vec<f64>, dofs, contacts| {
            let link_poses = self
                .hand
                .forward_joints(&joints)?
                .into_iter()
                .map(|p| palm * p.pose)
                .collect();
            Ok(GraspOutcome {
                status,
                dofs,
                joints,
                link_poses,
                palm_pose: Pose {
                    position: Point3::from(palm.translation.vector),
                    orientation: palm.rotation,
                },
                approach_travel: travel,
                contacts,
            })
        };

        // 1. Back off until free (GraspIt!'s findInitialContact).
        let mut steps = 0u32;
        let palm_b = loop {
            let back = f64::from(steps) * self.config.backoff_step;
            if back > self.config.max_backoff * (1.0 + 1e-12) {
                return outcome(
                    GraspStatus::StartInCollision,
                    palm0,
                    0.0,
                    joints0,
                    dofs,
                    Vec::new(),
                );
            }
            let palm = along(&palm0, -back);
            if !self.overlaps(&object.shape, &palm, &rel)? {
                break palm;
            }
            steps += 1;
        };
        let back = f64::from(steps) * self.config.backoff_step;

        // 2. Approach: the earliest linear time of impact over all link shapes.
        let mut rear = f64::INFINITY;
        for (l, shapes) in self.shapes.iter().enumerate() {
            let link = palm_b * rel.get(l).copied().unwrap_or_else(Isometry3::identity);
            for s in shapes {
                rear = rear.min((link * s.centre).coords.dot(&approach) - s.radius);
            }
        }
        let pass = object.shape.support(&approach) - rear + tau;
        let max_travel = self.config.max_approach.min(pass);
        let mut hit: Option<f64> = None;
        if max_travel > 0.0 {
            // Shapes in the order they can first reach the object's box: the earliest hit
            // usually comes first, and the earliest hit so far bounds every later cast
            // (a shape that cannot reach the box before it is not cast at all).
            let mut order: Vec<(f64, Isometry3<f64>, &LinkShape)> = Vec::new();
            for (l, shapes) in self.shapes.iter().enumerate() {
                let link = palm_b * rel.get(l).copied().unwrap_or_else(Isometry3::identity);
                for s in shapes {
                    let soonest =
                        parry::cast_lower_bound(&link, s, &approach, &object.shape, 0.25 * tau);
                    order.push((soonest, link, s));
                }
            }
            order.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (soonest, link, s) in order {
                let limit = hit.unwrap_or(max_travel);
                if soonest >= limit {
                    break;
                }
                if let Some(t) =
                    parry::cast_linear(&link, s, &approach, &object.shape, limit, 0.25 * tau)?
                    && hit.is_none_or(|h| t < h)
                {
                    hit = Some(t);
                }
            }
        }
        let Some(travel) = hit else {
            return outcome(
                GraspStatus::Missed,
                palm_b,
                -back,
                joints0,
                dofs,
                Vec::new(),
            );
        };
        let palm = along(&palm_b, travel);

        // 3. Close.
        let mut closing = CloseState::new(self, &object.shape, palm, &joints0, &dofs);
        closing.run()?;
        let (joints, dofs) = closing.finish();
        let hints = closing.hints();

        // 4. Contacts.
        let poses: Vec<Isometry3<f64>> = self
            .hand
            .forward_joints(&joints)?
            .into_iter()
            .map(|p| palm * p.pose)
            .collect();
        let contacts = self.contacts(&object.shape, &poses, &hints, &mu)?;
        let status = if contacts.is_empty() {
            GraspStatus::NoContactAfterClose
        } else {
            GraspStatus::Ok
        };
        outcome(status, palm, travel - back, joints, dofs, contacts)
    }

    /// Whether any link overlaps the object with the palm at `palm` (links at `rel`).
    fn overlaps(
        &self,
        object: &ObjectShape,
        palm: &Isometry3<f64>,
        rel: &[Isometry3<f64>],
    ) -> Result<bool, GraspError> {
        for (shapes, r) in self.shapes.iter().zip(rel) {
            let link = palm * r;
            for s in shapes {
                if parry::overlaps(&link, s, object)? {
                    return Ok(true);
                }
            }
        }
        Ok(false)
    }

    /// The merged contacts of every link with the object (links at `poses`, object frame);
    /// `hints` (per link, a direction from the object to the link, e.g. the closing
    /// phase's last) sharpen the search's bounds and change nothing else.
    fn contacts(
        &self,
        object: &ObjectShape,
        poses: &[Isometry3<f64>],
        hints: &[Option<Vector3<f64>>],
        mu: &[f64],
    ) -> Result<Vec<Contact>, GraspError> {
        let tau = self.config.contact_threshold;
        let r = self.config.merge_radius;
        let mut contacts: Vec<Contact> = Vec::new();
        let mut raw: Vec<RawContact> = Vec::new();
        let mut order: Vec<(f64, usize)> = Vec::new();
        for (l, (shapes, pose)) in self.shapes.iter().zip(poses).enumerate() {
            raw.clear();
            let hint = hints.get(l).copied().flatten();
            for s in shapes {
                parry::manifold_contacts(pose, s, object, tau, hint.as_ref(), &mut raw)?;
            }
            // Closest first (ties in parry's order): each point then survives only if no
            // closer one lies within the radius on both bodies. The keys are sorted, not
            // the points, which are many times larger.
            order.clear();
            order.extend(raw.iter().enumerate().map(|(i, c)| (c.separation, i)));
            order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let mu = mu.get(l).copied().unwrap_or(0.0);
            let first = contacts.len();
            for c in order.iter().filter_map(|&(_, i)| raw.get(i)) {
                let twin = contacts.get(first..).unwrap_or(&[]).iter().any(|e| {
                    (e.point - c.object_point).norm() < r
                        && (e.hand_point - c.hand_point).norm() < r
                });
                if !twin {
                    contacts.push(Contact {
                        point: c.object_point,
                        hand_point: c.hand_point,
                        normal: Unit::new_unchecked(c.normal),
                        link: l,
                        triangle: c.triangle,
                        separation: c.separation,
                        mu,
                    });
                }
            }
        }
        Ok(contacts)
    }
}

/// The palm isometry of a pose, or an error if it is not finite or not a unit rotation.
fn checked_isometry(pose: &Pose) -> Result<Isometry3<f64>, GraspError> {
    let q = pose.orientation.quaternion();
    if !(pose.position.iter().all(|c| c.is_finite()) && q.coords.iter().all(|c| c.is_finite())) {
        return Err(GraspError::BadPregrasp(
            "the palm pose is not finite".into(),
        ));
    }
    if (q.norm() - 1.0).abs() > 1e-9 {
        return Err(GraspError::BadPregrasp(format!(
            "the palm orientation is not a unit quaternion (norm {})",
            q.norm()
        )));
    }
    Ok(Isometry3::from_parts(
        Translation3::from(pose.position.coords),
        pose.orientation,
    ))
}

/// For each link and each joint on its path from the palm, a bound on the distance from
/// any point of the link to that joint's axis, valid in every configuration (for a
/// prismatic joint the entry is 1: its points move exactly as fast as the joint).
///
/// For revolute joint `j_i` on the path `j_1 .. j_k` to link L the bound is
/// `sum_{m=i}^{k-1} |o_m - o_{m+1}| + max_shapes(|c - o_k| + r) + sum of the travel of
/// prismatic joints after j_i`, where `o_m` is joint m's origin (on its axis) and (c, r)
/// the bounding spheres of L's shapes: a revolute joint keeps its origin fixed in both
/// links it joins, so each term is a rigid distance, and prismatic travel is added.
fn lever_arms(
    hand: &Hand,
    shapes: &[Vec<LinkShape>],
) -> Result<Vec<Vec<(usize, f64)>>, GraspError> {
    let joints = hand.joints();
    let reference = vec![0.0; joints.len()];
    let poses: Vec<Isometry3<f64>> = hand
        .forward_joints(&reference)?
        .into_iter()
        .map(|p| p.pose)
        .collect();
    let pose = |l: usize| poses.get(l).copied().unwrap_or_else(Isometry3::identity);
    let origin = |j: usize| {
        joints.get(j).map_or_else(Point3::origin, |jt| {
            pose(jt.parent) * Point3::from(jt.origin.translation.vector)
        })
    };
    let travel = |j: usize| {
        joints
            .get(j)
            .map_or(0.0, |jt| match (jt.kind, jt.coupling) {
                (JointKind::Prismatic, Some(c)) => {
                    let dof_range = hand
                        .dofs()
                        .get(c.dof)
                        .map_or(f64::INFINITY, |d| c.ratio.abs() * (d.upper - d.lower));
                    (jt.upper - jt.lower).min(dof_range)
                }
                _ => 0.0,
            })
    };
    let mut out = Vec::with_capacity(hand.links().len());
    for l in 0..hand.links().len() {
        let path = hand.joint_path(l);
        let link_shapes = shapes.get(l).map_or(&[][..], |s| s.as_slice());
        let last = path.last().copied();
        let tip = last.map_or(0.0, |k| {
            let o = origin(k);
            link_shapes
                .iter()
                .map(|s| (pose(l) * s.centre - o).norm() + s.radius)
                .fold(0.0, f64::max)
        });
        let mut levers = Vec::with_capacity(path.len());
        for (i, &j) in path.iter().enumerate() {
            let Some(joint) = joints.get(j) else { continue };
            match joint.kind {
                JointKind::Fixed => {}
                JointKind::Prismatic => levers.push((j, 1.0)),
                JointKind::Revolute => {
                    let rest = path.get(i..).unwrap_or(&[]);
                    let chain: f64 = rest
                        .windows(2)
                        .map(|w| (origin(w[0]) - origin(w[1])).norm())
                        .sum();
                    let slide: f64 = rest.iter().skip(1).map(|&m| travel(m)).sum();
                    let arm = chain + tip + slide;
                    if !arm.is_finite() {
                        return Err(GraspError::BadHand(format!(
                            "link '{}': unbounded lever arm about joint '{}'",
                            hand.links().get(l).map_or("?", |k| k.name.as_str()),
                            joint.name
                        )));
                    }
                    levers.push((j, arm));
                }
            }
        }
        out.push(levers);
    }
    Ok(out)
}

/// [`CloseState::link_motion`] keeps this many moving hinges per link (more: the lever
/// bound is used).
const MAX_HINGES: usize = 8;

/// Above this bounding-box gap (m) a link pair's distance bound is that gap, not GJK's
/// exact distance: steps a little shorter, each far cheaper.
const FAR_LINK_GAP: f64 = 3e-3;

/// An object pair takes its due time from its link's turn about a lone hinge while that
/// turn lets the link travel at least this far (m) at its speed bound: a step a distance
/// query of this length would give. Nearer, the distance steps are the better ones.
const SWEEP_MIN_STEP: f64 = 3e-3;

/// The speed bound and time to travel `step` under a bound `now + growth * dt` on the
/// speed over the step, or the lever-arm bound `lever` where that is no tighter.
fn step_within(now: f64, growth: f64, lever: f64, step: f64) -> (f64, f64) {
    let fallback = (lever, step / lever);
    if now <= 0.0 || now >= lever {
        return fallback;
    }
    // The travel within dt is at most (now + growth dt) dt; solve for dt = step.
    let dt = if growth > 0.0 {
        2.0 * step / (now + (now * now + 4.0 * growth * step).sqrt())
    } else {
        step / now
    };
    let speed = now + growth * dt;
    if speed >= lever {
        fallback
    } else {
        (speed, dt)
    }
}

/// A (link, object) or (link, link) pair tracked by conservative advancement.
#[derive(Debug, Clone, Copy)]
struct Pair {
    a: usize,
    /// The other link, or `None` for the object.
    b: Option<usize>,
    /// Time, distance lower bound and speed bound of the last update.
    s: f64,
    d: f64,
    speed: f64,
    /// The pair cannot come within the target gap before this time.
    due: f64,
    active: bool,
    /// The last separating direction found (object to link), a pruning axis for the next search.
    hint: Option<Vector3<f64>>,
    /// The last closest triangle (parry index): the next search starts from its distance.
    tri: Option<u32>,
    /// The shape and vertex GJK simplex of the last closest triangle: the next search's
    /// GJK on it starts there.
    simplex: Option<(usize, gjk::Simplex)>,
    /// `due` comes from the link's turn about its lone hinge (see `hinge`), which holds
    /// while that hinge keeps turning, whatever else stops.
    swept: bool,
    /// Whether that turn is still to be found (once per pair, and not once the link is near).
    sweep: bool,
    /// For a link pair, whether its slab bound ([`CloseState::slab_time`]) is still
    /// worth its cost: it is dropped once it gives no longer step than the distance.
    slab: bool,
    /// For a link pair not evaluated yet: its distance and witness shapes in the open
    /// hand (time 0), found when the pairs were set up; its first evaluation, at time 0
    /// with the same poses, takes them instead of querying again.
    opening: Option<(f64, usize, usize)>,
}

impl Pair {
    /// Its due time while active, else infinity (never due).
    fn due_if_active(&self) -> f64 {
        if self.active { self.due } else { f64::INFINITY }
    }

    /// The pair of link `a` and link `b` (the object when `None`), due at once.
    fn new(a: usize, b: Option<usize>) -> Self {
        Self {
            a,
            b,
            s: 0.0,
            d: 0.0,
            speed: 0.0,
            due: 0.0,
            active: true,
            hint: None,
            tri: None,
            simplex: None,
            swept: false,
            sweep: true,
            slab: true,
            opening: None,
        }
    }
}

/// The result of one pair distance query in the closing phase.
struct PairDistance {
    /// The distance lower bound (see [`CloseState::distance`]).
    d: f64,
    /// The witness shapes of the two links.
    shape_a: usize,
    shape_b: usize,
    /// For an object pair, the closest points (object, link) when known.
    closest: Option<parry::Closest>,
    /// For an object pair, the closest triangle (parry index) when known.
    tri: Option<u32>,
    /// For an object pair, the shape and vertex GJK simplex of that triangle, when known.
    simplex: Option<(usize, gjk::Simplex)>,
}

/// The closing phase: all closing DoFs advance at unit rate in a common time `s`.
struct CloseState<'a> {
    sim: &'a GraspSim,
    object: &'a ObjectShape,
    palm: Isometry3<f64>,
    /// Joint values of the open hand.
    base: Vec<f64>,
    /// DoF values at the start, closing direction (+1, -1, 0) and how far each can close.
    open: Vec<f64>,
    dir: Vec<f64>,
    span: Vec<f64>,
    /// The time at which each DoF's value froze.
    stop: Vec<Option<f64>>,
    /// Joints held at a value by a contact or the DoF's end.
    frozen: Vec<Option<f64>>,
    /// Per link, [`Self::lever_speed`] as of the last joint frozen: rates change only
    /// when one is (a DoF stops only once its joints are all held).
    speeds: Vec<f64>,
    /// Per link, its latest configuration speed bound from [`Self::link_motion`] as
    /// (time, `now`, `growth`): it holds from that time on, whatever stops (a stop only
    /// lowers the rates it sums), so far link pairs take it without its pass over the
    /// corners.
    motions: Vec<Cell<Option<(f64, f64, f64)>>>,
    pairs: Vec<Pair>,
    /// Per pair, its due time while active, else infinity: the event loop's scan for the
    /// next pair reads these instead of striding over the pairs.
    dues: Vec<f64>,
    /// The link poses of the latest placements, see [`Self::poses_of`].
    kin: Placed,
    /// Per link, how it can move from the start of closing on (see [`Self::planar_axis`]).
    planes: Vec<Option<Option<Vector3<f64>>>>,
    /// Per link `l` and plane link `m` (`l * links + m`), the extents along `m`'s plane
    /// normal that hold for the whole closing phase (see [`Self::slab_extent`]).
    slabs: Vec<Option<Slab>>,
}

/// A link's extent along a plane normal `w` that its motion keeps.
#[derive(Debug, Clone, Copy)]
enum Slab {
    /// A static link's interval of `x . w`.
    Fixed(f64, f64),
    /// A link turning about axes parallel to `w`: its interval of `x . w` is that of its
    /// origin plus this, since its points keep their coordinates along `w` in its frame.
    Own(f64, f64),
}

/// Link poses as [`CloseState::poses_of`] last placed them, with what each placement
/// depended on, so a link whose joint value and parent pose are unchanged (a held
/// posture DoF, a stopped finger) is not placed again.
#[derive(Debug, Clone)]
struct Placed {
    /// Per link, its pose relative to the palm.
    rel: Vec<Isometry3<f64>>,
    /// Per link, its pose in the object frame.
    world: Vec<Isometry3<f64>>,
    /// Per link, the placement its pose comes from (0: never placed, as the palm).
    stamp: Vec<u64>,
    /// Per joint, the joint value (bits) and parent stamp of its child's last placement.
    from: Vec<Option<(u64, u64)>>,
    /// Per joint, the last value it was evaluated at and its transform there.
    tf: Vec<Option<(f64, Isometry3<f64>)>>,
    /// The last stamp handed out.
    clock: u64,
}

impl<'a> CloseState<'a> {
    fn new(
        sim: &'a GraspSim,
        object: &'a ObjectShape,
        palm: Isometry3<f64>,
        joints: &[f64],
        dofs: &[f64],
    ) -> Self {
        let hand = &sim.hand;
        let mut dir = Vec::with_capacity(dofs.len());
        let mut span = Vec::with_capacity(dofs.len());
        for (d, &q) in hand.dofs().iter().zip(dofs) {
            let (sign, room) = match d.closing {
                ClosingDir::Increase => (1.0, d.upper - q),
                ClosingDir::Decrease => (-1.0, q - d.lower),
                ClosingDir::None => (0.0, 0.0),
            };
            dir.push(sign);
            span.push(room.max(0.0));
        }
        let stop = dir
            .iter()
            .zip(&span)
            .map(|(&d, &r)| (d == 0.0 || r == 0.0).then_some(0.0))
            .collect();
        let mut state = Self {
            sim,
            object,
            palm,
            base: joints.to_vec(),
            open: dofs.to_vec(),
            dir,
            span,
            stop,
            frozen: vec![None; joints.len()],
            speeds: Vec::new(),
            motions: vec![Cell::new(None); hand.links().len()],
            pairs: Vec::new(),
            dues: Vec::new(),
            planes: Vec::new(),
            slabs: Vec::new(),
            kin: Placed {
                rel: vec![Isometry3::identity(); hand.links().len()],
                world: vec![palm; hand.links().len()],
                stamp: vec![0; hand.links().len()],
                from: vec![None; joints.len()],
                tf: vec![None; joints.len()],
                clock: 0,
            },
        };
        state.speeds = (0..hand.links().len())
            .map(|l| state.lever_speed(l))
            .collect();
        state
    }

    /// DoF `d`'s value at time `s`.
    fn dof_value(&self, d: usize, s: f64) -> f64 {
        let span = self.span.get(d).copied().unwrap_or(0.0);
        let until = self.stop.get(d).copied().flatten().unwrap_or(span);
        self.open.get(d).copied().unwrap_or(0.0)
            + self.dir.get(d).copied().unwrap_or(0.0) * s.min(until).min(span)
    }

    /// Joint `j`'s value at time `s`.
    fn joint_value(&self, j: usize, s: f64) -> f64 {
        if let Some(v) = self.frozen.get(j).copied().flatten() {
            return v;
        }
        let base = self.base.get(j).copied().unwrap_or(0.0);
        let Some(joint) = self.sim.hand.joints().get(j) else {
            return base;
        };
        match joint.coupling {
            Some(c) if self.dir.get(c.dof).is_some_and(|&d| d != 0.0) => {
                joint.clamp(c.ratio * self.dof_value(c.dof, s) + c.offset)
            }
            _ => base,
        }
    }

    /// Joint `j`'s rate d(value)/ds now (0 once it or its DoF has stopped).
    fn joint_rate(&self, j: usize) -> f64 {
        if self.frozen.get(j).copied().flatten().is_some() {
            return 0.0;
        }
        let Some(joint) = self.sim.hand.joints().get(j) else {
            return 0.0;
        };
        match (joint.kind, joint.coupling) {
            (JointKind::Fixed, _) | (_, None) => 0.0,
            (_, Some(c)) => {
                if self.stop.get(c.dof).copied().flatten().is_some() {
                    0.0
                } else {
                    c.ratio * self.dir.get(c.dof).copied().unwrap_or(0.0)
                }
            }
        }
    }

    /// A bound on the speed of any point of link `l` per unit time.
    fn link_speed(&self, l: usize) -> f64 {
        let speed = self.speeds.get(l).copied().unwrap_or(0.0);
        debug_assert_eq!(speed.to_bits(), self.lever_speed(l).to_bits(), "link {l}");
        speed
    }

    /// [`Self::link_speed`] from the joint rates: their sum of rate times lever arm.
    fn lever_speed(&self, l: usize) -> f64 {
        self.sim.levers.get(l).map_or(0.0, |levers| {
            levers
                .iter()
                .map(|&(j, arm)| self.joint_rate(j).abs() * arm)
                .sum()
        })
    }

    /// A bound on the speed of every point of link `l` (links at `poses`, taken at time
    /// `s`) that holds from `s` until the next stop: `now + growth * (t - s)`.
    ///
    /// `now` is the largest over the link's shape vertices (a bounding sphere for round
    /// shapes) of `sum_j |rate_j| dist(p, axis_j)` over its moving revolute joints, plus
    /// the rates of its prismatic ones: the distance to an axis is convex in the point, so
    /// the vertex maximum bounds the whole shape, and a sum of per-joint magnitudes holds
    /// whichever joints stop. Only the joints after `j` on the path change the distance to
    /// `j`'s axis, each by at most its rate times its lever arm, which gives `growth`.
    /// The lever arms of [`Self::link_speed`] hold in every configuration; this bound is
    /// the one of the configuration at hand (a Barrett distal link bent at its coupling
    /// moves at about 70% of its lever-arm bound).
    fn link_motion(&self, l: usize, poses: &[Isometry3<f64>]) -> (f64, f64) {
        let hand = &self.sim.hand;
        let Some(levers) = self.sim.levers.get(l) else {
            return (0.0, 0.0);
        };
        let own = self.sim.own.get(l).and_then(Option::as_ref);
        let pose = poses.get(l).copied().unwrap_or_else(Isometry3::identity);
        let to_link = pose.inverse();
        // (rate, axis, a point on it) of the other moving revolute joints, in the link
        // frame; the own joint's rate apart (its distances are precomputed).
        let mut hinges = [(0.0, Vector3::zeros(), Point3::origin()); MAX_HINGES];
        let mut count = 0;
        let mut own_rate = 0.0;
        let mut sliding = 0.0;
        let mut growth = 0.0;
        let mut after = 0.0; // sum over the later joints of |rate| * lever arm
        for &(j, arm) in levers.iter().rev() {
            let rate = self.joint_rate(j).abs();
            if rate == 0.0 {
                continue;
            }
            let Some(joint) = hand.joints().get(j) else {
                continue;
            };
            match joint.kind {
                JointKind::Revolute if own.is_some_and(|o| o.joint == j) => {
                    own_rate = rate;
                    growth += rate * after;
                }
                JointKind::Revolute => {
                    let Some(slot) = hinges.get_mut(count) else {
                        // More hinges than kept: the lever-arm bound stands.
                        return (f64::INFINITY, 0.0);
                    };
                    let parent = poses
                        .get(joint.parent)
                        .copied()
                        .unwrap_or_else(Isometry3::identity);
                    let frame = to_link * parent * joint.origin;
                    let axis = frame.rotation * joint.axis.into_inner();
                    *slot = (rate, axis, Point3::from(frame.translation.vector));
                    count += 1;
                    growth += rate * after;
                }
                JointKind::Prismatic => sliding += rate,
                JointKind::Fixed => {}
            }
            after += rate * arm;
        }
        let hinges = hinges.get(..count).unwrap_or(&[]);
        let mut now = 0.0f64;
        if hinges.is_empty() {
            now = own.map_or(0.0, |o| own_rate * o.max);
        } else {
            let speed_at = |p: &Point3<f64>, pad: f64| {
                hinges
                    .iter()
                    .map(|(rate, axis, origin)| rate * (axis.cross(&(p - origin)).norm() + pad))
                    .sum::<f64>()
            };
            let dists = own.map_or(&[][..], |o| o.dist.as_slice());
            let own_dist = |k: usize| dists.get(k).copied().unwrap_or(0.0);
            let shapes = self.sim.shapes.get(l).map_or(&[][..], |s| s.as_slice());
            // The bounding points in order (see `LinkShape::bounding_points`), k their index.
            let mut k = 0;
            for s in shapes {
                if s.corners.is_empty() {
                    now = now.max(speed_at(&s.centre, s.radius) + own_rate * own_dist(k));
                    k += 1;
                    continue;
                }
                for c in &s.corners {
                    let v = speed_at(c, 0.0) + own_rate * own_dist(k);
                    now = if v > now { v } else { now };
                    k += 1;
                }
            }
        }
        // Round-off in the distances must not make the bound fall short.
        ((now + sliding) * (1.0 + 1e-9), growth * (1.0 + 1e-9))
    }

    /// The speed bound and the time to travel `step` for pair `p` evaluated at `poses`
    /// (time `s`): the configuration's bound of [`Self::link_motion`] where it is the
    /// tighter, else the lever-arm bound `lever`.
    fn pair_step(
        &self,
        p: &Pair,
        poses: &[Isometry3<f64>],
        s: f64,
        lever: f64,
        step: f64,
    ) -> (f64, f64) {
        let (mut now, mut growth) = (0.0, 0.0);
        for l in std::iter::once(p.a).chain(p.b) {
            let (n, g) = self.link_motion(l, poses);
            if let Some(slot) = self.motions.get(l) {
                slot.set(Some((s, n, g)));
            }
            now += n;
            growth += g;
        }
        step_within(now, growth, lever, step)
    }

    /// [`Self::pair_step`] for a far link pair at time `s` from its links' latest
    /// configuration bounds (grown to `s`), or the lever-arm bound where a moving link
    /// has none yet.
    fn far_step(&self, p: &Pair, s: f64, lever: f64, step: f64) -> (f64, f64) {
        let (mut now, mut growth) = (0.0, 0.0);
        for l in std::iter::once(p.a).chain(p.b) {
            if self.link_speed(l) == 0.0 {
                continue;
            }
            match self.motions.get(l).and_then(Cell::get) {
                Some((at, n, g)) => {
                    // Events run in time order, so the bound was taken at or before `s`.
                    debug_assert!(s >= at, "link {l}: bound of {at} used at {s}");
                    now += n + g * (s - at).max(0.0);
                    growth += g;
                }
                None => return (lever, step / lever),
            }
        }
        step_within(now, growth, lever, step)
    }

    fn pair_speed(&self, p: &Pair) -> f64 {
        self.link_speed(p.a) + p.b.map_or(0.0, |b| self.link_speed(b))
    }

    /// How much longer any DoF can still move after time `s`.
    fn horizon(&self, s: f64) -> f64 {
        self.stop
            .iter()
            .zip(&self.span)
            .filter(|(st, _)| st.is_none())
            .map(|(_, &span)| (span - s).max(0.0))
            .fold(0.0, f64::max)
    }

    /// Every link's pose in the object frame at time `s`: the hand's forward kinematics
    /// (same operations, same order, so the same bits as [`Hand::forward_joints`]) with
    /// each joint's transform kept while its value is unchanged (held posture DoFs and
    /// stopped joints cost nothing).
    fn poses(&mut self, s: f64) -> Vec<Isometry3<f64>> {
        self.poses_of(s, None);
        self.kin.world.clone()
    }

    /// [`Self::poses`] into `self.kin.world`, of the links of `pair` and their ancestors
    /// only (every link when `None`); the other entries keep earlier times' poses, and
    /// nothing reads them: a pair's queries and speed bounds only look at its links and
    /// their ancestors. The poses computed are the same bits, and a link is placed again
    /// only when its joint value or its parent's pose changed.
    fn poses_of(&mut self, s: f64, pair: Option<&Pair>) {
        let sim = self.sim;
        match pair {
            None => {
                for j in 0..sim.hand.joints().len() {
                    self.place(j, s);
                }
            }
            Some(p) => {
                let chain = |l: usize| sim.chains.get(l).map_or(&[][..], |c| c.as_slice());
                // Along a path from the palm each joint's parent is placed before it.
                let first = chain(p.a);
                for &j in first {
                    self.place(j, s);
                }
                if let Some(b) = p.b {
                    for &j in chain(b) {
                        if !first.contains(&j) {
                            self.place(j, s);
                        }
                    }
                }
            }
        }
    }

    /// Places joint `j`'s child link at time `s` from its parent's pose, unless neither
    /// the joint's value nor the parent's pose changed since the child's last placement.
    fn place(&mut self, j: usize, s: f64) {
        let Some(joint) = self.sim.hand.joints().get(j) else {
            return;
        };
        let value = match joint.kind {
            JointKind::Fixed => 0.0,
            _ => joint.clamp(self.joint_value(j, s)),
        };
        let kin = &mut self.kin;
        let parent_stamp = kin.stamp.get(joint.parent).copied().unwrap_or(0);
        let key = Some((value.to_bits(), parent_stamp));
        if kin.from.get(j).copied().flatten() == key {
            return;
        }
        let tf = match kin.tf.get(j).copied().flatten() {
            Some((v, t)) if v.to_bits() == value.to_bits() => t,
            _ => {
                let t = self.sim.hand.joint_transform(j, value);
                if let Some(slot) = kin.tf.get_mut(j) {
                    *slot = Some((value, t));
                }
                t
            }
        };
        let parent = kin
            .rel
            .get(joint.parent)
            .copied()
            .unwrap_or_else(Isometry3::identity);
        kin.clock += 1;
        if let Some(child) = kin.rel.get_mut(joint.child) {
            *child = parent * tf;
            if let Some(pose) = kin.world.get_mut(joint.child) {
                *pose = self.palm * *child;
            }
        }
        if let Some(stamp) = kin.stamp.get_mut(joint.child) {
            *stamp = kin.clock;
        }
        if let Some(from) = kin.from.get_mut(j) {
            *from = key;
        }
    }

    /// The velocity (per unit time) of the point `p` carried by link `l`.
    fn velocity(&self, l: usize, poses: &[Isometry3<f64>], p: &Point3<f64>) -> Vector3<f64> {
        let hand = &self.sim.hand;
        let mut v = Vector3::zeros();
        for j in hand.joint_path(l) {
            let rate = self.joint_rate(j);
            let Some(joint) = hand.joints().get(j) else {
                continue;
            };
            if rate == 0.0 {
                continue;
            }
            let parent = poses
                .get(joint.parent)
                .copied()
                .unwrap_or_else(Isometry3::identity);
            let frame = parent * joint.origin;
            let axis = frame.rotation * joint.axis.into_inner();
            match joint.kind {
                JointKind::Revolute => {
                    v += axis.cross(&(p - Point3::from(frame.translation.vector))) * rate;
                }
                JointKind::Prismatic => v += axis * rate,
                JointKind::Fixed => {}
            }
        }
        v
    }

    /// The smallest distance between the pair's shapes (a lower bound, within the target
    /// gap up to the contact threshold for object pairs (see [`Self::exactness`]), exact
    /// for link pairs up to [`FAR_LINK_GAP`] (their bounding boxes' gap beyond), or `cap`
    /// if it is at least that), the witness shape indices, and for an object pair the
    /// closest points (object, link) and triangle when known.
    fn distance(
        &self,
        p: &Pair,
        poses: &[Isometry3<f64>],
        cap: f64,
    ) -> Result<PairDistance, GraspError> {
        let shapes = &self.sim.shapes;
        let empty: &[LinkShape] = &[];
        let sa = shapes.get(p.a).map_or(empty, |s| s.as_slice());
        let pa = poses.get(p.a).copied().unwrap_or_else(Isometry3::identity);
        let mut best = (cap, 0, 0, None, None);
        let mut simplex = None;
        for (i, a) in sa.iter().enumerate() {
            match p.b {
                None => {
                    // The last simplex belongs to the shape that gave the last triangle.
                    let start = p.simplex.filter(|&(k, _)| k == i).map(|(_, s)| s);
                    let found = parry::distance_to_object(
                        &pa,
                        a,
                        self.object,
                        best.0,
                        p.hint.as_ref(),
                        p.tri.map(|t| (t, start)),
                        self.exactness(),
                    )?;
                    if found.d < best.0 || i == 0 {
                        best = (
                            found.d.min(best.0),
                            i,
                            0,
                            found.closest,
                            found.tri.or(best.4),
                        );
                        if found.tri.is_some() {
                            simplex = found.simplex.map(|s| (i, s));
                        }
                    }
                }
                Some(b) => {
                    let sb = shapes.get(b).map_or(empty, |s| s.as_slice());
                    let pb = poses.get(b).copied().unwrap_or_else(Isometry3::identity);
                    for (k, bs) in sb.iter().enumerate() {
                        // Far apart, the boxes' gap is bound enough and ten times cheaper.
                        let gap = parry::box_gap(&pa, a, &pb, bs);
                        let d = if gap > FAR_LINK_GAP {
                            gap
                        } else {
                            parry::distance_between(&pa, a, &pb, bs)?
                        };
                        if d < best.0 {
                            best = (d, i, k, None, None);
                        }
                    }
                }
            }
        }
        let (d, shape_a, shape_b, closest, tri) = best;
        Ok(PairDistance {
            d,
            shape_a,
            shape_b,
            closest,
            tri,
            simplex,
        })
    }

    /// How exact object distances must be: within the target gap up to the contact
    /// threshold (twice the stop gap, so a pair stopped as a contact is within the
    /// threshold), a fixed fraction of the excess over the target gap beyond.
    fn exactness(&self) -> parry::Exactness {
        let tau = self.sim.config.contact_threshold;
        parry::Exactness {
            contact_below: tau,
            target: 0.25 * tau,
        }
    }

    /// Whether the near pair is clearly moving apart (then it is not a contact that stops motion).
    fn separating(
        &self,
        p: &Pair,
        poses: &[Isometry3<f64>],
        shape_a: usize,
        shape_b: usize,
        closest: Option<parry::Closest>,
    ) -> Result<bool, GraspError> {
        if let Some((p_obj, p_link)) = closest
            && let Some(n) = (p_obj - p_link).try_normalize(1e-12)
        {
            let v = self.velocity(p.a, poses, &p_link);
            return Ok(v.dot(&n) < -0.1 * v.norm());
        }
        let prediction = self.sim.config.contact_threshold;
        let shapes = &self.sim.shapes;
        let Some(sa) = shapes.get(p.a).and_then(|s| s.get(shape_a)) else {
            return Ok(false);
        };
        let pa = poses.get(p.a).copied().unwrap_or_else(Isometry3::identity);
        let witness = match p.b {
            None => parry::witness_object(&pa, sa, self.object, prediction)?,
            Some(b) => {
                let Some(sb) = shapes.get(b).and_then(|s| s.get(shape_b)) else {
                    return Ok(false);
                };
                let pb = poses.get(b).copied().unwrap_or_else(Isometry3::identity);
                parry::witness_between(&pa, sa, &pb, sb, prediction)?
            }
        };
        let Some((p1, p2, n, _)) = witness else {
            return Ok(false);
        };
        let mut v = self.velocity(p.a, poses, &p1);
        if let Some(b) = p.b {
            v -= self.velocity(b, poses, &p2);
        }
        // "Clearly": the relative motion leaves the contact plane by more than ~6 degrees,
        // so the gap grows and the pair cannot graze along for ever.
        Ok(v.dot(&n) < -0.1 * v.norm())
    }

    /// Sets up the pairs: every moving link against the object, and every enabled link
    /// pair with a moving member that is not already within the threshold.
    fn init_pairs(&mut self) -> Result<(), GraspError> {
        let tau = self.sim.config.contact_threshold;
        let poses = self.poses(0.0);
        let links = self.sim.hand.links().len();
        self.planes = (0..links).map(|l| self.planar_axis(l, &poses)).collect();
        self.slabs = (0..links * links)
            .map(|k| {
                let (l, m) = (k / links, k % links);
                let w = self.planes.get(m).copied().flatten().flatten()?;
                match self.planes.get(l).copied().flatten()? {
                    None => {
                        let (lo, hi) = self.extent_along(l, &poses, &w);
                        Some(Slab::Fixed(lo, hi))
                    }
                    Some(_) if l == m => {
                        let pose = poses.get(l)?;
                        let offset = pose.translation.vector.dot(&w);
                        let (lo, hi) = self.extent_along(l, &poses, &w);
                        Some(Slab::Own(lo - offset, hi - offset))
                    }
                    Some(_) => None,
                }
            })
            .collect();
        let mut pairs = Vec::new();
        let blank = Pair::new;
        for (l, shapes) in self.sim.shapes.iter().enumerate() {
            if !shapes.is_empty() && self.link_speed(l) > 0.0 {
                pairs.push(blank(l, None));
            }
        }
        for &(a, b) in &self.sim.self_pairs {
            let pair = blank(a, Some(b));
            if self.pair_speed(&pair) == 0.0 {
                continue;
            }
            // GraspIt! disables pairs already touching when the hand is placed.
            let open = self.distance(&pair, &poses, f64::INFINITY)?;
            if open.d <= tau {
                continue;
            }
            if self.kept_apart(a, b, &poses, tau) {
                continue;
            }
            pairs.push(Pair {
                opening: Some((open.d, open.shape_a, open.shape_b)),
                ..pair
            });
        }
        self.dues = pairs.iter().map(Pair::due_if_active).collect();
        self.pairs = pairs;
        Ok(())
    }

    /// How link `l` can move from here on: `None` in general, `Some(None)` not at all,
    /// `Some(Some(w))` only by turning about axes parallel to the unit `w` (object
    /// frame), which keeps every point's coordinate along `w` (a Barrett finger closes in
    /// its plane: its two flexion axes are parallel and the spread is held).
    fn planar_axis(&self, l: usize, poses: &[Isometry3<f64>]) -> Option<Option<Vector3<f64>>> {
        let hand = &self.sim.hand;
        let mut axis: Option<Vector3<f64>> = None;
        for &j in self.sim.chains.get(l)? {
            if self.joint_rate(j) == 0.0 {
                continue;
            }
            let joint = hand.joints().get(j)?;
            if joint.kind != JointKind::Revolute {
                return None;
            }
            let parent = poses.get(joint.parent)?;
            let w = (parent * joint.origin).rotation * joint.axis.into_inner();
            match axis {
                None => axis = Some(w),
                // Parallel axes (either sense) turn each other's axis into itself.
                Some(u) if u.cross(&w).norm() <= 1e-12 => {}
                Some(_) => return None,
            }
        }
        Some(axis)
    }

    /// The interval of `x . w` over link `l`'s shapes at `poses` (bounding points and pads).
    fn extent_along(&self, l: usize, poses: &[Isometry3<f64>], w: &Vector3<f64>) -> (f64, f64) {
        let pose = poses.get(l).copied().unwrap_or_else(Isometry3::identity);
        let shapes = self.sim.shapes.get(l).map_or(&[][..], |s| s.as_slice());
        // Projected in the link frame: one rotation of `w` instead of one per point.
        let local = pose.rotation.inverse_transform_vector(w);
        let offset = pose.translation.vector.dot(w);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in shapes {
            if s.corners.is_empty() {
                // A round shape: its bounding sphere (see `LinkShape::bounding_points`).
                let h = s.centre.coords.dot(&local) + offset;
                lo = lo.min(h - s.radius);
                hi = hi.max(h + s.radius);
                continue;
            }
            // The corners' range, offset once: adding the offset is monotone, so this is
            // the range of the offset projections exactly. Plain selects: no NaN here.
            let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
            for c in &s.corners {
                let h = c.coords.dot(&local);
                a = if h < a { h } else { a };
                b = if h > b { h } else { b };
            }
            lo = lo.min(a + offset);
            hi = hi.max(b + offset);
        }
        (lo, hi)
    }

    /// Link `l`'s extent along `w`, the plane normal of link `m`: from the closing
    /// phase's start where `l`'s motion keeps it (a static link's, or `l`'s own plane's
    /// up to its origin's coordinate; these took two thirds of the extent passes of the
    /// link pairs' slab bounds), else [`Self::extent_along`].
    fn slab_extent(
        &self,
        l: usize,
        m: usize,
        poses: &[Isometry3<f64>],
        w: &Vector3<f64>,
    ) -> (f64, f64) {
        let links = self.sim.hand.links().len();
        match self.slabs.get(l * links + m).copied().flatten() {
            Some(Slab::Fixed(lo, hi)) => (lo, hi),
            Some(Slab::Own(lo, hi)) => {
                let offset = poses
                    .get(l)
                    .map_or(0.0, |pose| pose.translation.vector.dot(w));
                (lo + offset, hi + offset)
            }
            None => self.extent_along(l, poses, w),
        }
    }

    /// Whether links `a` and `b` stay farther apart than `tau` for the whole closing
    /// phase, whatever stops: each is static or turns only about axes parallel to one
    /// `w`, so both keep their extents along `w`, and those are more than `tau` apart.
    fn kept_apart(&self, a: usize, b: usize, poses: &[Isometry3<f64>], tau: f64) -> bool {
        let plane = |l: usize| self.planes.get(l).copied().flatten();
        let (Some(wa), Some(wb)) = (plane(a), plane(b)) else {
            return false;
        };
        let w = match (wa, wb) {
            (Some(u), None) | (None, Some(u)) => u,
            (Some(u), Some(v)) if u.cross(&v).norm() <= 1e-12 => u,
            _ => return false,
        };
        let Some(w) = w.try_normalize(1e-12) else {
            return false;
        };
        let (a_lo, a_hi) = self.extent_along(a, poses, &w);
        let (b_lo, b_hi) = self.extent_along(b, poses, &w);
        // Round-off in the extents must not make the gap look wider than it is.
        (b_lo - a_hi).max(a_lo - b_hi) > tau + 1e-9
    }

    /// How long link pair `(a, b)` (at `poses`) surely stays farther apart than `target`
    /// by its extents along the plane normal `w` of a link that turns in a plane: that
    /// link keeps its extent along `w`, and the other's changes at most at its speed
    /// times the sine between its own plane normal and `w` (its points move in its plane),
    /// or its full speed if it does not move in a plane. 0 where no such gap exceeds
    /// `stop_gap` (a pair that near is decided by its distance).
    fn slab_time(
        &self,
        a: usize,
        b: usize,
        poses: &[Isometry3<f64>],
        stop_gap: f64,
        target: f64,
    ) -> f64 {
        let plane = |l: usize| self.planes.get(l).copied().flatten();
        let (pa, pb) = (plane(a), plane(b));
        let rate = |how: Option<Option<Vector3<f64>>>, l: usize, w: &Vector3<f64>| match how {
            None => self.link_speed(l),
            Some(None) => 0.0,
            Some(Some(u)) => self.link_speed(l) * u.cross(w).norm(),
        };
        let mut longest = 0.0f64;
        for (m, w) in [(a, pa.flatten()), (b, pb.flatten())] {
            let Some(w) = w else {
                continue;
            };
            let (a_lo, a_hi) = self.slab_extent(a, m, poses, &w);
            let (b_lo, b_hi) = self.slab_extent(b, m, poses, &w);
            let gap = (b_lo - a_hi).max(a_lo - b_hi);
            if gap <= stop_gap {
                continue;
            }
            // Round-off in the sines and extents must not make the time too long.
            let r = (rate(pa, a, &w) + rate(pb, b, &w)) * (1.0 + 1e-9);
            let t = if r > 0.0 {
                (gap - target) / r
            } else {
                f64::INFINITY
            };
            longest = longest.max(t);
        }
        longest
    }

    /// After a stop at time `s`, tightens every pair's bound to the new (lower) speeds.
    fn refresh(&mut self, s: f64) {
        let target = 0.25 * self.sim.config.contact_threshold;
        for k in 0..self.pairs.len() {
            let Some(p) = self.pairs.get(k).copied() else {
                continue;
            };
            if !p.active {
                continue;
            }
            let speed = self.pair_speed(&p);
            let lower = p.d - p.speed * (s - p.s);
            let updated = if speed == 0.0 {
                Pair { active: false, ..p }
            } else if p.swept {
                // Its hinge still turns at the same rate: the turn found still holds.
                p
            } else {
                Pair {
                    s,
                    d: lower,
                    speed,
                    due: s + (lower - target).max(0.0) / speed,
                    ..p
                }
            };
            self.set_pair(k, updated);
        }
    }

    /// Freezes joint `j` at its value at time `s`.
    fn freeze(&mut self, j: usize, s: f64) {
        let v = self.joint_value(j, s);
        if let Some(slot) = self.frozen.get_mut(j)
            && slot.is_none()
        {
            *slot = Some(v);
            for l in 0..self.speeds.len() {
                let speed = self.lever_speed(l);
                if let Some(slot) = self.speeds.get_mut(l) {
                    *slot = speed;
                }
            }
        }
    }

    /// Applies the stop rules for a contact on link `l` at time `s` (sheet 1.5).
    fn stop_link(&mut self, l: usize, s: f64) {
        let hand = &self.sim.hand;
        for j in hand.joint_path(l) {
            if self.joint_rate(j) == 0.0 {
                continue;
            }
            let Some(c) = hand.joints().get(j).and_then(|jt| jt.coupling) else {
                continue;
            };
            let Some(dof) = hand.dofs().get(c.dof) else {
                continue;
            };
            if dof.breakaway {
                self.freeze(j, s);
            } else {
                for &jj in &dof.joints {
                    self.freeze(jj, s);
                }
            }
        }
        self.settle(s);
    }

    /// A DoF whose joints have all stopped stops too.
    fn settle(&mut self, s: f64) {
        let hand = &self.sim.hand;
        for (d, dof) in hand.dofs().iter().enumerate() {
            let running = self.stop.get(d).is_some_and(|st| st.is_none());
            let all_frozen = dof
                .joints
                .iter()
                .all(|&j| self.frozen.get(j).is_some_and(|f| f.is_some()));
            if running
                && all_frozen
                && let Some(slot) = self.stop.get_mut(d)
            {
                *slot = Some(s.min(self.span.get(d).copied().unwrap_or(0.0)));
            }
        }
    }

    /// Replaces pair `k`, keeping its entry of `dues` in step.
    fn set_pair(&mut self, k: usize, p: Pair) {
        if let (Some(slot), Some(due)) = (self.pairs.get_mut(k), self.dues.get_mut(k)) {
            *slot = p;
            *due = p.due_if_active();
        }
    }

    /// The active pair due first (the first of equals) and its due time.
    fn next_pair(&self) -> Option<(f64, usize)> {
        let (mut best, mut at) = (f64::INFINITY, usize::MAX);
        for (k, &due) in self.dues.iter().enumerate() {
            // Selects, not branches: which pair is due first changes from step to step.
            let earlier = due < best;
            best = if earlier { due } else { best };
            at = if earlier { k } else { at };
        }
        if at != usize::MAX {
            return Some((best, at));
        }
        // No finite due time: the first active pair (due at infinity), if any.
        self.pairs
            .iter()
            .enumerate()
            .find(|(_, p)| p.active)
            .map(|(k, p)| (p.due, k))
    }

    /// Runs conservative advancement until nothing moves.
    fn run(&mut self) -> Result<(), GraspError> {
        self.init_pairs()?;
        let tau = self.sim.config.contact_threshold;
        let (stop_gap, target) = (0.5 * tau, 0.25 * tau);
        let mut evaluations = 0usize;
        loop {
            // The next DoF to reach its end, and the next pair due.
            let mut end: Option<(f64, usize)> = None;
            for (d, st) in self.stop.iter().enumerate() {
                let span = self.span.get(d).copied().unwrap_or(0.0);
                if st.is_none() && end.is_none_or(|(e, _)| span < e) {
                    end = Some((span, d));
                }
            }
            let next = self.next_pair();
            let take_end = match (end, next) {
                (None, None) => return Ok(()),
                (Some((e, _)), Some((t, _))) => e <= t,
                (Some(_), None) => true,
                (None, Some(_)) => false,
            };
            if let (true, Some((s, d))) = (take_end, end) {
                let joints = self
                    .sim
                    .hand
                    .dofs()
                    .get(d)
                    .map(|dof| dof.joints.clone())
                    .unwrap_or_default();
                for j in joints {
                    self.freeze(j, s);
                }
                if let Some(slot) = self.stop.get_mut(d) {
                    *slot = Some(s);
                }
                self.refresh(s);
                continue;
            }
            let Some((s, k)) = next else {
                return Ok(());
            };
            evaluations += 1;
            if evaluations > self.sim.config.max_evaluations {
                // Everything stands where it is: no pair is closer than its bound allows.
                for j in 0..self.frozen.len() {
                    self.freeze(j, s);
                }
                for slot in &mut self.stop {
                    if slot.is_none() {
                        *slot = Some(s);
                    }
                }
                return Ok(());
            }
            let Some(mut p) = self.pairs.get(k).copied() else {
                return Ok(());
            };
            self.poses_of(s, Some(&p));
            if p.b.is_none() && p.sweep {
                let least = SWEEP_MIN_STEP / self.pair_speed(&p);
                if let Some((dt, tri)) = self.sweep_time(p.a, s, least) {
                    if dt >= least {
                        // Once: the link is near its first contact then, or nearly so,
                        // and a second turn would cost more than the steps it saves.
                        self.set_pair(
                            k,
                            Pair {
                                s,
                                due: s + dt,
                                swept: true,
                                sweep: false,
                                tri: tri.or(p.tri),
                                ..p
                            },
                        );
                        continue;
                    }
                    // Near now: distance steps from here on.
                    p.sweep = false;
                }
            }
            p.swept = false;
            let poses = &self.kin.world;
            let speed = self.pair_speed(&p);
            // Farther than the pair can travel before every DoF ends needs no exact value.
            let cap = speed * self.horizon(s) + 2.0 * tau;
            let PairDistance {
                d,
                shape_a: ia,
                shape_b: ib,
                closest,
                tri,
                simplex,
            } = match p.opening.take() {
                // What the query gives at time 0: the least over the shape pairs if under
                // the cap, else the cap (the same poses, so the same bits).
                Some((d, shape_a, shape_b)) if s == 0.0 && d < cap => PairDistance {
                    d,
                    shape_a,
                    shape_b,
                    closest: None,
                    tri: None,
                    simplex: None,
                },
                Some(_) if s == 0.0 => PairDistance {
                    d: cap,
                    shape_a: 0,
                    shape_b: 0,
                    closest: None,
                    tri: None,
                    simplex: None,
                },
                _ => self.distance(&p, poses, cap)?,
            };
            let hint = closest
                .and_then(|(o, l)| (l - o).try_normalize(1e-12))
                .or(p.hint);
            let step = if d > stop_gap {
                Some(d - target)
            } else if self.separating(&p, poses, ia, ib, closest)? {
                Some((d - target).max(0.5 * target))
            } else {
                None
            };
            match step {
                Some(step) if speed > 0.0 => {
                    let (speed, mut dt) = if p.b.is_some() && d > FAR_LINK_GAP {
                        // Link pairs are cheap to query and mostly far apart: the
                        // configuration's bound would cost more than its longer step
                        // saves, but its links' latest ones cost nothing.
                        self.far_step(&p, s, speed, step)
                    } else {
                        self.pair_step(&p, poses, s, speed, step)
                    };
                    let mut slab = p.slab;
                    if let (Some(b), true) = (p.b, slab) {
                        // Either bound keeps the pair apart until its own time.
                        let t = self.slab_time(p.a, b, poses, stop_gap, target);
                        slab = t > dt;
                        dt = dt.max(t);
                    }
                    self.set_pair(
                        k,
                        Pair {
                            s,
                            d,
                            speed,
                            due: s + dt,
                            hint,
                            tri: tri.or(p.tri),
                            simplex: if tri.is_some() { simplex } else { p.simplex },
                            slab,
                            ..p
                        },
                    );
                }
                Some(_) => self.set_pair(k, Pair { active: false, ..p }),
                None => {
                    self.set_pair(k, Pair { active: false, ..p });
                    self.stop_link(p.a, s);
                    if let Some(b) = p.b {
                        self.stop_link(b, s);
                    }
                    self.refresh(s);
                }
            }
        }
    }

    /// For link `l` turning about its own hinge alone at time `s` (links placed), the time
    /// before it can come within the target gap of the object (see `hinge`), within
    /// `least` of it, and the triangle that bounds it; `None` when more or other joints
    /// move it.
    fn sweep_time(&self, l: usize, s: f64, least: f64) -> Option<(f64, Option<u32>)> {
        let own = self.sim.own.get(l)?.as_ref()?;
        let profile = self.sim.profiles.get(l)?.as_ref()?;
        let chain = self.sim.chains.get(l)?;
        let mut moving = chain.iter().filter(|&&j| self.joint_rate(j) != 0.0);
        let (Some(&j), None) = (moving.next(), moving.next()) else {
            return None;
        };
        if j != own.joint {
            return None;
        }
        let rate = self.joint_rate(j);
        let pose = self.kin.world.get(l)?;
        let m = pose.rotation.to_rotation_matrix();
        let r = m.matrix();
        let rows = [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ];
        let t = pose.translation.vector;
        let limit = rate.abs() * self.horizon(s);
        let (angle, tri) = self.object.least_turn(
            profile,
            rows,
            [t.x, t.y, t.z],
            rate > 0.0,
            least * rate.abs(),
            limit,
        );
        Some((angle / rate.abs(), tri))
    }

    /// The final joint and DoF values.
    fn finish(&self) -> (Vec<f64>, Vec<f64>) {
        let joints = (0..self.base.len())
            .map(|j| self.joint_value(j, f64::INFINITY))
            .collect();
        let dofs = (0..self.open.len())
            .map(|d| self.dof_value(d, f64::INFINITY))
            .collect();
        (joints, dofs)
    }

    /// Per link, the last separating direction (object to link) its object pair found.
    fn hints(&self) -> Vec<Option<Vector3<f64>>> {
        let mut hints = vec![None; self.sim.hand.links().len()];
        for p in &self.pairs {
            if p.b.is_none()
                && let Some(slot) = hints.get_mut(p.a)
            {
                *slot = p.hint;
            }
        }
        hints
    }
}

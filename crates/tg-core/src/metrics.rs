//! Grasp quality metrics (thesis 4.3.1, 5.3.3): epsilon here, the LP metrics in
//! [`crate::lp`], and the metric vector the task functions read.
//!
//! **epsilon** is the L1 Ferrari-Canny metric as GraspIt! computes it (thesis 5.3.3:
//! "the built-in Epsilon metric in GraspIt!"; fact sheet section 6): the convex hull of
//! the union of the 8 pyramid edge wrenches of every contact (unit normal force each,
//! torques about the centre of mass divided by the object's max radius, the origin not
//! added), and epsilon = the smallest distance from the origin to a facet hyperplane,
//! i.e. the radius of the largest origin-centred ball inside the hull. When the origin
//! is not strictly inside (not force closure), when there are no contacts or when the
//! hull cannot be built, epsilon is **-1**, as GraspIt!'s `QualEpsilon` returns.
//!
//! Force closure is decided first by a small LP, so that most random grasps, which
//! are not force closure, never build a hull (thesis 5.3.4). The hull is qhull's
//! re-entrant library, one instance per call: no global lock.

use nalgebra::{DMatrix, Matrix6, Point3, SMatrix};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};

use crate::lp::{LpMethod, LpSettings, LpStatus};
use crate::simplex;
use crate::wrench::{ContactPoint, EdgeWrenches, Wrench, WrenchError, edge_wrenches};

/// Margins of the closure LP (weights normalised to sum 1, times the number of
/// wrenches) within this of 0 are left to the hull to decide.
const CLOSURE_MARGIN_TOL: f64 = 1e-6;

/// Wrench sets whose smallest / largest singular value is below this span less than 6-D.
const RANK_TOL: f64 = 1e-9;

/// Facets whose joggled distance from the origin is within this of the smallest are
/// measured again without the joggle (wrench units; the joggle moves them ~1e-11).
const JOGGLE_BAND: f64 = 1e-6;

/// A hull simplex whose normal is shorter than this fraction of the product of its edge
/// lengths (the Hadamard bound) is flat: it has no hyperplane of its own.
const FLAT_SIMPLEX_TOL: f64 = 1e-9;

/// Force closure as the closure LP decides it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Closure {
    /// The origin is clearly inside the hull of the wrenches.
    Yes,
    /// The origin is clearly not inside (or the wrenches span less than 6-D).
    No,
    /// Too close to call, or the LP did not finish: build the hull.
    Unsure,
}

/// The result of the force-closure LP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosureTest {
    /// The decision.
    pub closure: Closure,
    /// `m t*`: the largest `t` with `sum_k lambda_k w_k = 0`, `sum lambda = 1`, every
    /// `lambda_k >= t`, times the number m of wrenches (1 = equal weights; < 0 = outside).
    pub margin: f64,
    /// Smallest over largest singular value of the 6 x m wrench matrix.
    pub rank_ratio: f64,
    /// How the LP ended.
    pub lp_status: LpStatus,
}

/// Decides whether the origin is strictly inside the convex hull of `wrenches`.
///
/// The origin is interior iff the wrenches span R^6 and a combination with every
/// weight strictly positive sums to zero; the LP `max t` s.t. `W lambda = 0`,
/// `1^T lambda = 1`, `lambda_k >= t` measures the second, a singular value ratio the first.
pub fn force_closure_test(wrenches: &[Wrench], settings: &LpSettings) -> ClosureTest {
    let m = wrenches.len();
    let no = |lp_status| ClosureTest {
        closure: Closure::No,
        margin: f64::NEG_INFINITY,
        rank_ratio: 0.0,
        lp_status,
    };
    if m < 7 || !wrenches.iter().all(|w| w.iter().all(|x| x.is_finite())) {
        return no(LpStatus::Infeasible);
    }
    let rank_ratio = spread_ratio(wrenches, &Wrench::zeros());
    if rank_ratio < RANK_TOL {
        return ClosureTest {
            rank_ratio,
            ..no(LpStatus::Solved)
        };
    }

    let decide = |margin: f64, lp_status| {
        let closure = if !margin.is_finite() {
            Closure::Unsure
        } else if margin < -CLOSURE_MARGIN_TOL {
            Closure::No
        } else if margin > CLOSURE_MARGIN_TOL {
            Closure::Yes
        } else {
            Closure::Unsure
        };
        ClosureTest {
            closure,
            margin,
            rank_ratio,
            lp_status,
        }
    };
    if settings.method == LpMethod::Auto {
        // The same LP in standard form for the simplex (crate::simplex): lambda = mu + t 1
        // with mu >= 0 and t = t+ - t-, so the rows are W mu + t (W 1) = 0 and
        // 1^T mu + m t = 1; minimise t- - t+. Whatever it cannot certify goes to clarabel.
        let sum: Wrench = wrenches.iter().sum();
        let mut dense = Vec::with_capacity(7 * (m + 2));
        for w in wrenches {
            dense.extend(w.iter());
            dense.push(1.0);
        }
        dense.extend(sum.iter());
        dense.push(m as f64);
        dense.extend(sum.iter().map(|x| -x));
        dense.push(-(m as f64));
        let mut cost = vec![0.0; m + 2];
        cost[m] = -1.0;
        cost[m + 1] = 1.0;
        let rhs = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        match simplex::solve(&dense, 7, &rhs, &cost) {
            simplex::Answer::Optimal { x, .. } => {
                return decide((x[m] - x[m + 1]) * m as f64, LpStatus::Solved);
            }
            // The origin is not even in the affine hull of the wrenches.
            simplex::Answer::Infeasible { .. } => {
                return ClosureTest {
                    rank_ratio,
                    ..no(LpStatus::Infeasible)
                };
            }
            simplex::Answer::Uncertified { .. } => {}
        }
    }

    // Variables: lambda_1..m, t. Rows: 6 equilibrium + 1 normalisation, then m rows
    // t - lambda_k <= 0.
    let n = m + 1;
    let mut ri = Vec::with_capacity(8 * m);
    let mut cj = Vec::with_capacity(8 * m);
    let mut v = Vec::with_capacity(8 * m);
    for (k, w) in wrenches.iter().enumerate() {
        for (r, &x) in w.iter().enumerate() {
            if x != 0.0 {
                ri.push(r);
                cj.push(k);
                v.push(x);
            }
        }
        ri.extend([6, 7 + k, 7 + k]);
        cj.extend([k, k, m]);
        v.extend([1.0, -1.0, 1.0]);
    }
    let a = CscMatrix::new_from_triplets(7 + m, n, ri, cj, v);
    let p = CscMatrix::<f64>::zeros((n, n));
    let mut q = vec![0.0; n];
    if let Some(qt) = q.get_mut(m) {
        *qt = -1.0;
    }
    let mut b = vec![0.0; 7 + m];
    if let Some(b6) = b.get_mut(6) {
        *b6 = 1.0;
    }
    let cones = [ZeroConeT(7), NonnegativeConeT(m)];
    let unsure = |lp_status| ClosureTest {
        closure: Closure::Unsure,
        margin: f64::NAN,
        rank_ratio,
        lp_status,
    };
    let Ok(mut solver) = DefaultSolver::new(&p, &q, &a, &b, &cones, settings.clarabel()) else {
        return unsure(LpStatus::SolverFailed);
    };
    solver.solve();
    let lp_status = match solver.solution.status {
        SolverStatus::Solved => LpStatus::Solved,
        SolverStatus::AlmostSolved => LpStatus::AlmostSolved,
        SolverStatus::MaxIterations => return unsure(LpStatus::MaxIterations),
        SolverStatus::MaxTime => return unsure(LpStatus::MaxTime),
        SolverStatus::InsufficientProgress => return unsure(LpStatus::InsufficientProgress),
        SolverStatus::NumericalError => return unsure(LpStatus::NumericalError),
        // Infeasible: the origin is not even in the affine hull of the wrenches.
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return ClosureTest {
                rank_ratio,
                ..no(LpStatus::Infeasible)
            };
        }
        // t <= 1/m bounds the LP; anything else is a solver failure.
        _ => return unsure(LpStatus::SolverFailed),
    };
    let margin = solver.solution.x.get(m).copied().unwrap_or(f64::NAN) * m as f64;
    decide(margin, lp_status)
}

/// Why a wrench hull could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HullError {
    /// A 6-D hull needs at least 7 points.
    #[error("a 6-D hull needs at least 7 wrenches, got {0}")]
    TooFewPoints(usize),
    /// A wrench is NaN or infinite.
    #[error("a wrench is not finite")]
    NonFinite,
    /// The wrenches lie in an affine subspace of less than 6 dimensions: no 6-D hull.
    #[error("the wrenches span less than 6-D (affinely)")]
    Flat,
    /// qhull failed.
    #[error("qhull: {0}")]
    Qhull(String),
}

/// The convex hull of a wrench set, as epsilon needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchHull {
    /// Smallest signed distance from the origin to a facet hyperplane, positive when the
    /// origin is inside every facet (qhull's `-offset`, unit outward normals).
    pub min_distance: f64,
    /// 6-D volume of the hull (in the units of the wrenches).
    pub volume: f64,
    /// Number of (triangulated) facets.
    pub facets: usize,
}

/// The 6-D convex hull of `wrenches` by qhull (option `QJ`, as GraspIt!), facet distances
/// from the origin and volume.
///
/// `QJ` joggles the input by about 1e-11 of its largest coordinate (qhull raises it
/// tenfold after a precision error) instead of merging coplanar facets: every contact's
/// edge wrenches lie in one 2-flat, so exact merging (scipy's default) spends most of its
/// time there, and now and then gives up on a real force-closure grasp with a precision
/// error (one of the 49 of the scipy real-grasp check). qhull only chooses the facets:
/// the volume and the facet distances near the minimum are computed from the original
/// wrenches, so the numbers carry no joggle and equal exact qhull's to round-off. A
/// joggled simplex through a ridge of the true hull leans between the ridge's two
/// facets, so its distance is never below the nearer one's: the joggle cannot make
/// epsilon smaller. qhull's joggle draws from its own seeded generator, per qhull
/// instance: deterministic and re-entrant. A set that spans less than 6-D affinely is
/// refused first ([`HullError::Flat`]), as exact qhull refuses it, rather than measured
/// as a joggled sliver.
pub fn wrench_hull(wrenches: &[Wrench]) -> Result<WrenchHull, HullError> {
    if wrenches.len() < 7 {
        return Err(HullError::TooFewPoints(wrenches.len()));
    }
    if !wrenches.iter().all(|w| w.iter().all(|x| x.is_finite())) {
        return Err(HullError::NonFinite);
    }
    let centroid: Wrench = wrenches.iter().sum::<Wrench>() / wrenches.len() as f64;
    let ratio = spread_ratio(wrenches, &centroid);
    if ratio.is_nan() || ratio < RANK_TOL {
        return Err(HullError::Flat);
    }
    let coords: Vec<f64> = wrenches.iter().flat_map(|w| w.iter().copied()).collect();
    let qh = qhull::Qh::builder()
        .compute(true)
        .capture_stderr(true)
        .qhull_args(["QJ"])
        .map_err(|e| HullError::Qhull(e.to_string()))?
        .build_managed(6, coords)
        .map_err(|e| HullError::Qhull(e.kind_text()))?;

    // qhull found the facets of the joggled points; the volume and the distance that
    // decides epsilon are computed again from the original wrenches, so the joggle
    // decides only which points form a facet, not a number. The volume is a sum of
    // simplex volumes from an interior point (the centroid of the input), so it does not
    // need the origin to be inside.
    let corners_of = |facet: &qhull::Facet| -> Result<[Wrench; 6], HullError> {
        let vertices = facet
            .vertices()
            .ok_or_else(|| HullError::Qhull("facet without vertices".into()))?;
        let mut corners = [Wrench::zeros(); 6];
        let mut count = 0;
        for vertex in vertices.iter() {
            let id = vertex
                .point_id(&qh)
                .map_err(|e| HullError::Qhull(e.kind_text()))?;
            let point = usize::try_from(id).ok().and_then(|i| wrenches.get(i));
            let Some(point) = point else {
                return Err(HullError::Qhull(format!("vertex with point id {id}")));
            };
            if let Some(slot) = corners.get_mut(count) {
                *slot = *point;
            }
            count += 1;
        }
        if count != 6 {
            return Err(HullError::Qhull(format!(
                "non-simplicial facet with {count} vertices"
            )));
        }
        Ok(corners)
    };
    let mut joggled_min = f64::INFINITY;
    let mut volume = 0.0;
    let mut facets = 0;
    for facet in qh.facets() {
        facets += 1;
        joggled_min = joggled_min.min(-facet.offset());
        let corners = corners_of(&facet)?;
        let simplex = Matrix6::<f64>::from_fn(|r, c| corners[c][r] - centroid[r]);
        volume += det6(simplex).abs() / 720.0;
    }
    // The joggle moves a facet's distance by about 1e-11: only facets within the band
    // of the joggled minimum can be the minimum, and their exact distances are
    // computed. Should a facet have moved by more than a quarter of the band (qhull
    // raised the joggle), every facet is computed again.
    let mut min_distance = f64::INFINITY;
    for everything in [false, true] {
        let mut moved = 0.0f64;
        for facet in qh.facets() {
            let joggled = -facet.offset();
            if !everything && joggled > joggled_min + JOGGLE_BAND {
                continue;
            }
            // A simplex flat within its facet (joggled apart, e.g. four corners on one
            // contact's friction-cone 2-flat) has no hyperplane of its own; the facet's
            // other simplices carry it.
            let exact = facet_distance(&corners_of(&facet)?, &centroid).unwrap_or(joggled);
            moved = moved.max((exact - joggled).abs());
            min_distance = min_distance.min(exact);
        }
        if moved <= 0.25 * JOGGLE_BAND {
            break;
        }
    }
    if facets == 0 || !min_distance.is_finite() {
        return Err(HullError::Qhull("empty hull".into()));
    }
    Ok(WrenchHull {
        min_distance,
        volume,
        facets,
    })
}

/// Smallest over largest singular value of the `m x 6` matrix of `wrenches - about`
/// (0 when all are equal): below [`RANK_TOL`] they span less than 6-D about `about`.
fn spread_ratio(wrenches: &[Wrench], about: &Wrench) -> f64 {
    // Singular values of the matrix itself, not of its Gram matrix, whose eigenvalues
    // would square the round-off of an exactly 5-D set up to ~1e-8.
    let sv = DMatrix::from_fn(wrenches.len(), 6, |r, c| {
        wrenches.get(r).map_or(0.0, |w| w[c] - about[c])
    })
    .singular_values();
    let (lo, hi) = sv.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| {
        (lo.min(e), hi.max(e))
    });
    if hi > 0.0 { lo / hi } else { 0.0 }
}

/// Signed distance from the origin to the hyperplane through the six `corners`, positive
/// when the origin is on the same side as `inside`; `None` when the corners span less
/// than a 5-flat (relative to their spread).
fn facet_distance(corners: &[Wrench; 6], inside: &Wrench) -> Option<f64> {
    // The normal is the vector of signed 5 x 5 minors of the edge matrix (the
    // generalised cross product of the five edges from corner 0).
    let edges = SMatrix::<f64, 5, 6>::from_fn(|r, c| corners[r + 1][c] - corners[0][c]);
    let mut normal = Wrench::zeros();
    for (c, n) in normal.iter_mut().enumerate() {
        let minor = SMatrix::<f64, 5, 5>::from_fn(|r, k| edges[(r, if k < c { k } else { k + 1 })]);
        let sign = if c % 2 == 0 { 1.0 } else { -1.0 };
        *n = sign * minor.determinant();
    }
    let scale: f64 = edges.row_iter().map(|r| r.norm()).product();
    let length = normal.norm();
    if !length.is_finite() || length <= FLAT_SIMPLEX_TOL * scale {
        return None;
    }
    let mut unit = normal / length;
    // Outward: the interior point lies on the negative side.
    if unit.dot(&(inside - corners[0])) > 0.0 {
        unit = -unit;
    }
    Some(unit.dot(&corners[0]))
}

/// Determinant of a 6 x 6 matrix by Gaussian elimination with partial pivoting.
fn det6(mut m: Matrix6<f64>) -> f64 {
    let mut det = 1.0;
    for c in 0..6 {
        let (pivot, big) = (c..6).fold((c, 0.0f64), |(p, b), r| {
            let x = m[(r, c)].abs();
            if x > b { (r, x) } else { (p, b) }
        });
        if big == 0.0 {
            return 0.0;
        }
        if pivot != c {
            m.swap_rows(pivot, c);
            det = -det;
        }
        let d = m[(c, c)];
        det *= d;
        for r in c + 1..6 {
            let f = m[(r, c)] / d;
            if f != 0.0 {
                for k in c + 1..6 {
                    m[(r, k)] -= f * m[(c, k)];
                }
            }
        }
    }
    det
}

trait KindText {
    fn kind_text(&self) -> String;
}

impl KindText for qhull::QhError<'_> {
    fn kind_text(&self) -> String {
        match &self.error_message {
            Some(m) => m.lines().next().unwrap_or("").trim().to_string(),
            None => format!("error {}", self.kind.error_code()),
        }
    }
}

/// How epsilon was settled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpsilonStatus {
    /// Force closure: epsilon > 0 is the hull's inscribed ball radius.
    ForceClosure,
    /// Not force closure: epsilon = -1.
    NotForceClosure,
    /// No contacts: epsilon = -1, volume 0.
    NoContacts,
    /// The closure LP left it open and qhull could not build the hull: epsilon = -1, volume 0.
    HullFailed,
}

/// When the hull (and so the volume) is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HullMode {
    /// Only when the closure LP does not rule force closure out (the fast default).
    #[default]
    UnlessNotClosure,
    /// Always, so that every grasp gets its hull volume.
    Always,
}

/// The epsilon metric of one grasp.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Epsilon {
    /// L1 epsilon (dimensionless: unit total normal force, torques / max radius); -1 when
    /// not force closure.
    pub value: f64,
    /// 6-D volume of the L1 grasp wrench space; `None` where the hull was skipped.
    pub volume: Option<f64>,
    /// The max radius torques were divided by (m); record it with the value.
    pub torque_normaliser_m: f64,
    /// How the value was settled.
    pub status: EpsilonStatus,
}

/// epsilon of contacts on an object with centre of mass `com` and max radius
/// `max_radius_m` (largest distance from the centre of mass to a vertex).
pub fn epsilon(
    contacts: &[ContactPoint],
    com: &Point3<f64>,
    max_radius_m: f64,
    mode: HullMode,
    settings: &LpSettings,
) -> Result<Epsilon, WrenchError> {
    let w = edge_wrenches(contacts, com, max_radius_m)?;
    Ok(epsilon_of_wrenches(&w, mode, settings))
}

/// epsilon of ready-made edge wrenches (see [`epsilon`]).
pub fn epsilon_of_wrenches(w: &EdgeWrenches, mode: HullMode, settings: &LpSettings) -> Epsilon {
    let not_closure = |status, volume| Epsilon {
        value: -1.0,
        volume,
        torque_normaliser_m: w.torque_normaliser_m,
        status,
    };
    if w.wrenches.is_empty() {
        return not_closure(EpsilonStatus::NoContacts, Some(0.0));
    }
    let test = force_closure_test(&w.wrenches, settings);
    if test.closure == Closure::No {
        let volume = match mode {
            HullMode::UnlessNotClosure => None,
            HullMode::Always => Some(wrench_hull(&w.wrenches).map_or(0.0, |h| h.volume)),
        };
        return not_closure(EpsilonStatus::NotForceClosure, volume);
    }
    match wrench_hull(&w.wrenches) {
        Err(_) => not_closure(EpsilonStatus::HullFailed, Some(0.0)),
        Ok(h) if h.min_distance > 0.0 => Epsilon {
            value: h.min_distance,
            volume: Some(h.volume),
            torque_normaliser_m: w.torque_normaliser_m,
            status: EpsilonStatus::ForceClosure,
        },
        Ok(h) => not_closure(EpsilonStatus::NotForceClosure, Some(h.volume)),
    }
}

/// The metric vector phi of one (grasp, use location) (thesis 4.3.1), as the task
/// functions read it. Infeasible LP metrics hold their infinities (U_tau: 0).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricVector {
    /// epsilon (dimensionless; -1 when not force closure).
    pub eps: f64,
    /// Rotational inertia about the wrist axis, I (kg m^2).
    pub inertia: f64,
    /// Hand effort on impact, E_i (N).
    pub e_i: f64,
    /// Hand effort on hold for gravity +x, -x, +y, -y, +z, -z (dimensionless).
    pub e_h: [f64; 6],
    /// Momentum discharge efficiency delta, in [0, 1].
    pub delta: f64,
    /// Force transmitted to the use point, U_tau (N).
    pub u_tau: f64,
    /// Use local geometry, U_g.
    pub u_g: f64,
}

impl MetricVector {
    /// The names [`MetricVector::get`] knows, as task expressions write them.
    pub const NAMES: [&'static str; 13] = [
        "eps", "I", "E_i", "E_h_sum", "E_h0", "E_h1", "E_h2", "E_h3", "E_h4", "E_h5", "delta",
        "U_tau", "U_g",
    ];

    /// Sum of the six E_h components (+inf when any is infeasible).
    pub fn e_h_sum(&self) -> f64 {
        self.e_h.iter().sum()
    }

    /// A metric by its name (see [`MetricVector::NAMES`]); `None` for an unknown name.
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "eps" => self.eps,
            "I" => self.inertia,
            "E_i" => self.e_i,
            "E_h_sum" | "E_h" => self.e_h_sum(),
            "E_h0" => self.e_h[0],
            "E_h1" => self.e_h[1],
            "E_h2" => self.e_h[2],
            "E_h3" => self.e_h[3],
            "E_h4" => self.e_h[4],
            "E_h5" => self.e_h[5],
            "delta" => self.delta,
            "U_tau" => self.u_tau,
            "U_g" => self.u_g,
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wrench::Wrench;
    use nalgebra::{Rotation3, Vector3};
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn contact(p: [f64; 3], n: [f64; 3], mu: f64) -> ContactPoint {
        ContactPoint {
            point: Point3::from(p),
            normal_in: Vector3::from(n),
            mu,
        }
    }

    fn unit(k: usize, s: f64) -> Wrench {
        let mut w = Wrench::zeros();
        w[k] = s;
        w
    }

    fn eps(contacts: &[ContactPoint], com: Point3<f64>, r: f64) -> Epsilon {
        epsilon(contacts, &com, r, HullMode::Always, &LpSettings::default()).unwrap()
    }

    /// Six fingers on the faces of a cube of half-side a, each off-centre so that the
    /// friction torques do not all vanish.
    fn cube_grasp(a: f64, mu: f64) -> Vec<ContactPoint> {
        let o = 0.3 * a;
        vec![
            contact([a, o, 0.0], [-1.0, 0.0, 0.0], mu),
            contact([-a, -o, 0.0], [1.0, 0.0, 0.0], mu),
            contact([0.0, a, o], [0.0, -1.0, 0.0], mu),
            contact([0.0, -a, -o], [0.0, 1.0, 0.0], mu),
            contact([o, 0.0, a], [0.0, 0.0, -1.0], mu),
            contact([-o, 0.0, -a], [0.0, 0.0, 1.0], mu),
        ]
    }

    #[test]
    fn hull_of_the_cross_polytope_and_the_cube() {
        // The L1 unit ball of R^6: facets x . s = 1 for s in {-1,1}^6, at distance
        // 1/sqrt(6); volume 2^6 / 6!.
        let cross: Vec<Wrench> = (0..6).flat_map(|k| [unit(k, 1.0), unit(k, -1.0)]).collect();
        // Computed from the original points, not qhull's joggled copies (QJ).
        let h = wrench_hull(&cross).unwrap();
        assert!((h.min_distance - 1.0 / 6f64.sqrt()).abs() < 1e-12);
        assert!((h.volume - 64.0 / 720.0).abs() < 1e-12);
        assert_eq!(h.facets, 64);
        // The cube [-1, 1]^6: distance 1, volume 2^6 (12 faces, 720 simplices each).
        let cube: Vec<Wrench> = (0..64u32)
            .map(|bits| Wrench::from_fn(|k, _| if bits >> k & 1 == 1 { 1.0 } else { -1.0 }))
            .collect();
        let h = wrench_hull(&cube).unwrap();
        assert!((h.min_distance - 1.0).abs() < 1e-12);
        assert!((h.volume - 64.0).abs() < 1e-9);
        // Shifted by 2 along x the origin is outside: distance -(2 - 1).
        let shifted: Vec<Wrench> = cube.iter().map(|w| w + unit(0, 2.0)).collect();
        let h = wrench_hull(&shifted).unwrap();
        assert!((h.min_distance + 1.0).abs() < 1e-12);
        assert!((h.volume - 64.0).abs() < 1e-9);
        // Shifted by exactly 1 the origin lies on a facet: distance 0 to round-off, not
        // the ~1e-11 of qhull's joggled points.
        let touching: Vec<Wrench> = cube.iter().map(|w| w + unit(0, 1.0)).collect();
        let h = wrench_hull(&touching).unwrap();
        assert!(h.min_distance.abs() < 1e-15, "{}", h.min_distance);
        // Flat and too-small sets are errors, not panics.
        let flat: Vec<Wrench> = cube
            .iter()
            .map(|w| Wrench::from_fn(|k, _| if k == 5 { 0.0 } else { w[k] }))
            .collect();
        assert_eq!(wrench_hull(&flat), Err(HullError::Flat));
        assert_eq!(wrench_hull(&cross[..6]), Err(HullError::TooFewPoints(6)));
        let mut nan = cross.clone();
        nan[3][2] = f64::NAN;
        assert_eq!(wrench_hull(&nan), Err(HullError::NonFinite));
    }

    #[test]
    fn closure_lp_agrees_with_the_hull_on_clear_cases() {
        let s = LpSettings::default();
        let cross: Vec<Wrench> = (0..6).flat_map(|k| [unit(k, 1.0), unit(k, -1.0)]).collect();
        let t = force_closure_test(&cross, &s);
        assert_eq!(t.closure, Closure::Yes);
        // Equal weights are optimal for a centrally symmetric set.
        assert!((t.margin - 1.0).abs() < 1e-6, "{}", t.margin);
        let shifted: Vec<Wrench> = cross.iter().map(|w| w + unit(2, 1.5)).collect();
        assert_eq!(force_closure_test(&shifted, &s).closure, Closure::No);
        let flat: Vec<Wrench> = cross
            .iter()
            .map(|w| Wrench::from_fn(|k, _| if k == 4 { 0.0 } else { w[k] }))
            .collect();
        let t = force_closure_test(&flat, &s);
        assert_eq!(t.closure, Closure::No);
        assert!(t.rank_ratio < 1e-9);
    }

    #[test]
    fn epsilon_of_a_six_finger_cube_grasp() {
        let a = 0.04;
        let e = eps(&cube_grasp(a, 0.5), Point3::origin(), a * 3f64.sqrt());
        assert_eq!(e.status, EpsilonStatus::ForceClosure);
        assert!(e.value > 0.0 && e.value < 1.0, "{}", e.value);
        assert!(e.volume.unwrap() > 0.0);
        assert_eq!(e.torque_normaliser_m, a * 3f64.sqrt());
        // The ball of radius epsilon lies inside the hull of the unit-normal-force edges,
        // so it cannot exceed the largest edge wrench length.
        let w = edge_wrenches(&cube_grasp(a, 0.5), &Point3::origin(), a * 3f64.sqrt()).unwrap();
        let longest = w.wrenches.iter().map(|x| x.norm()).fold(0.0, f64::max);
        assert!(e.value < longest);
        // More friction, more robustness; no friction with 6 contacts, no closure.
        let more = eps(&cube_grasp(a, 1.0), Point3::origin(), a * 3f64.sqrt());
        assert!(more.value > e.value);
        let none = eps(&cube_grasp(a, 0.0), Point3::origin(), a * 3f64.sqrt());
        assert_eq!(none.value, -1.0);
        assert_eq!(none.status, EpsilonStatus::NotForceClosure);
    }

    #[test]
    fn epsilon_is_minus_one_without_closure() {
        let s = LpSettings::default();
        let com = Point3::origin();
        // No contacts, one contact, duplicated contacts.
        let e = epsilon(&[], &com, 0.1, HullMode::UnlessNotClosure, &s).unwrap();
        assert_eq!(
            (e.value, e.status, e.volume),
            (-1.0, EpsilonStatus::NoContacts, Some(0.0))
        );
        let one = contact([0.0, 0.0, -0.05], [0.0, 0.0, 1.0], 0.5);
        let e = epsilon(&[one], &com, 0.1, HullMode::UnlessNotClosure, &s).unwrap();
        assert_eq!((e.value, e.volume), (-1.0, None));
        let e = epsilon(&[one, one, one], &com, 0.1, HullMode::Always, &s).unwrap();
        assert_eq!(e.value, -1.0);
        // Two antipodal fingers on a sphere about the centre of mass cannot resist a
        // torque about their common axis: the wrenches span 5-D.
        let two = [
            contact([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0], 1.0),
            contact([-0.05, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0),
        ];
        let e = epsilon(&two, &com, 0.05, HullMode::Always, &s).unwrap();
        assert_eq!(
            (e.value, e.status, e.volume),
            (-1.0, EpsilonStatus::NotForceClosure, Some(0.0))
        );
        // All fingers on one side with parallel normals: every edge wrench has the same
        // unit normal force, so the hull is flat (volume 0) and nothing pulls down.
        let at = |k: usize, n: [f64; 3], mu: f64| {
            contact(
                [0.01 * k as f64 - 0.02, 0.003 * (k * k) as f64, -0.05],
                n,
                mu,
            )
        };
        let parallel: Vec<_> = (0..5).map(|k| at(k, [0.0, 0.1, 1.0], 0.5)).collect();
        let e = epsilon(&parallel, &com, 0.06, HullMode::Always, &s).unwrap();
        assert_eq!((e.value, e.volume), (-1.0, Some(0.0)));
        // Tilted normals, still all pushing up: a 6-D hull that misses the origin.
        let tilted: Vec<_> = (0..5)
            .map(|k| {
                let t = k as f64 * 1.3;
                at(k, [0.2 * t.cos(), 0.2 * t.sin(), 1.0], 0.3)
            })
            .collect();
        let w = edge_wrenches(&tilted, &com, 0.06).unwrap();
        assert_eq!(force_closure_test(&w.wrenches, &s).closure, Closure::No);
        let e = epsilon(&tilted, &com, 0.06, HullMode::Always, &s).unwrap();
        assert_eq!((e.value, e.status), (-1.0, EpsilonStatus::NotForceClosure));
        assert!(e.volume.unwrap() > 0.0);
        let h = wrench_hull(&w.wrenches).unwrap();
        assert!(h.min_distance < 0.0);
        // NaN is an error.
        let bad = contact([0.0, f64::NAN, 0.0], [0.0, 0.0, 1.0], 0.5);
        assert!(epsilon(&[one, bad], &com, 0.1, HullMode::Always, &s).is_err());
    }

    #[test]
    fn epsilon_is_symmetric_and_scale_free() {
        // A rigid motion of the whole grasp (contacts and centre of mass) and a change of
        // length unit (contacts, centre and max radius scaled together) keep epsilon.
        let a = 0.04;
        let base = cube_grasp(a, 0.4);
        let r = a * 1.9;
        let e0 = eps(&base, Point3::origin(), r);
        let rot = Rotation3::from_euler_angles(0.3, -1.1, 2.0);
        let shift = Vector3::new(0.2, -0.1, 0.05);
        let moved: Vec<_> = base
            .iter()
            .map(|c| ContactPoint {
                point: rot * c.point + shift,
                normal_in: rot * c.normal_in,
                mu: c.mu,
            })
            .collect();
        let e1 = eps(&moved, Point3::from(shift), r);
        // The pyramid turns with its contact only up to its own basis choice, so compare
        // against the rotation-invariant bounds of the cone's incircle / circumcircle.
        assert!(
            (e1.value - e0.value).abs() < 0.1 * e0.value,
            "{} {}",
            e0.value,
            e1.value
        );
        let scaled: Vec<_> = base
            .iter()
            .map(|c| ContactPoint {
                point: Point3::from(c.point.coords * 1000.0),
                ..*c
            })
            .collect();
        let e2 = eps(&scaled, Point3::origin(), r * 1000.0);
        assert!((e2.value - e0.value).abs() < 1e-9 * e0.value);
        assert!((e2.volume.unwrap() - e0.volume.unwrap()).abs() < 1e-9 * e0.volume.unwrap());
        // A symmetric three-finger grasp rotated by 120 degrees about its axis is the
        // same grasp (the contacts only permute; the pyramid bases are recomputed, so
        // allow for their orientation).
        let tri = |phase: f64| -> Vec<ContactPoint> {
            (0..3)
                .flat_map(|k| {
                    let t = phase + k as f64 * 2.0 * PI / 3.0;
                    let (c, s) = (t.cos(), t.sin());
                    [
                        contact([0.04 * c, 0.04 * s, 0.01], [-c, -s, 0.0], 0.6),
                        contact([0.04 * c, 0.04 * s, -0.01], [-c, -s, 0.0], 0.6),
                    ]
                })
                .collect()
        };
        let t0 = eps(&tri(0.0), Point3::origin(), 0.05);
        let t1 = eps(&tri(2.0 * PI / 3.0), Point3::origin(), 0.05);
        assert_eq!(t0.status, EpsilonStatus::ForceClosure);
        assert!((t0.value - t1.value).abs() < 0.1 * t0.value);
    }

    #[test]
    fn metric_vector_names() {
        let m = MetricVector {
            eps: 0.2,
            inertia: 1e-3,
            e_i: 40.0,
            e_h: [1.0, 2.0, 3.0, 4.0, 5.0, f64::INFINITY],
            delta: 0.9,
            u_tau: 12.0,
            u_g: 0.5,
        };
        for name in MetricVector::NAMES {
            assert!(m.get(name).is_some(), "{name}");
        }
        assert_eq!(m.get("E_h_sum"), Some(f64::INFINITY));
        assert_eq!(m.get("E_h3"), Some(4.0));
        assert_eq!(m.get("nope"), None);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn epsilon_never_panics_and_agrees_with_the_closure_test(
            raw in prop::collection::vec(
                (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -0.5f64..0.5, prop_oneof![Just(0.0), 0.0f64..1.0]),
                0..9,
            ),
            dup in 0usize..3,
        ) {
            let mut contacts: Vec<ContactPoint> = raw
                .iter()
                .map(|&(x, y, z, j, mu)| {
                    let d = Vector3::new(x, y, z + 1e-3).normalize();
                    let n = -d + Vector3::new(j, -j, 0.5 * j);
                    contact([0.05 * d.x, 0.05 * d.y, 0.05 * d.z], [n.x, n.y, n.z], mu)
                })
                .collect();
            if let Some(c) = contacts.first().copied() {
                contacts.extend(std::iter::repeat_n(c, dup));
            }
            let s = LpSettings::default();
            let com = Point3::new(0.002, 0.0, -0.001);
            let fast = epsilon(&contacts, &com, 0.06, HullMode::UnlessNotClosure, &s).unwrap();
            let full = epsilon(&contacts, &com, 0.06, HullMode::Always, &s).unwrap();
            prop_assert_eq!(fast.value, full.value);
            prop_assert!(fast.value == -1.0 || fast.value > 0.0);
            prop_assert!(full.volume.is_some_and(|v| v >= 0.0));
            if fast.status == EpsilonStatus::ForceClosure {
                let w = edge_wrenches(&contacts, &com, 0.06).unwrap();
                prop_assert_ne!(force_closure_test(&w.wrenches, &s).closure, Closure::No);
            }
            // The simplex and clarabel find the same margin, and never opposite answers.
            if let Ok(w) = edge_wrenches(&contacts, &com, 0.06) {
                let by = |method| force_closure_test(&w.wrenches, &LpSettings { method, ..s });
                let (a, c) = (by(LpMethod::Auto), by(LpMethod::Clarabel));
                prop_assert!(!matches!(
                    (a.closure, c.closure),
                    (Closure::Yes, Closure::No) | (Closure::No, Closure::Yes)
                ), "{:?} vs {:?}", a, c);
                if a.margin.is_finite() && c.lp_status.is_solved() {
                    prop_assert!((a.margin - c.margin).abs() <= 1e-6 * (1.0 + a.margin.abs()), "{:?} vs {:?}", a, c);
                }
            }
        }
    }
}

/// The independent check against scipy (qhull + HiGHS), run when `TGRASP_PYTHON` names
/// a Python with numpy and scipy; the script is `tests/scipy_check.py`.
#[cfg(test)]
pub(crate) mod scipy_check {
    use super::*;
    use crate::lp::{LpMethod, LpOutcome, LpSolver, Physics, UseLocation, e_h, e_i, u_tau};
    use crate::wrench::{ContactFrame, FrictionModel};
    use nalgebra::Vector3;
    use serde_json::{Value, json};

    /// splitmix64: a small deterministic generator for the random cases.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
        fn direction(&mut self) -> Vector3<f64> {
            loop {
                let v = Vector3::new(
                    self.range(-1.0, 1.0),
                    self.range(-1.0, 1.0),
                    self.range(-1.0, 1.0),
                );
                let n = v.norm();
                if n > 0.1 && n <= 1.0 {
                    return v / n;
                }
            }
        }
    }

    struct Case {
        contacts: Vec<ContactPoint>,
        com: Point3<f64>,
        r_max: f64,
        use_location: UseLocation,
        approach: Vector3<f64>,
        inertia: f64,
        mass: f64,
    }

    /// Contacts on a random ellipsoid with slightly perturbed inward normals.
    fn random_case(rng: &mut Rng) -> Case {
        let scale = rng.range(0.5, 2.0);
        let axes = Vector3::new(0.04, 0.06, 0.09) * scale;
        let surface = |rng: &mut Rng| {
            let d = rng.direction();
            let k = (d.component_div(&axes)).norm();
            let p = d / k;
            let n_out = p.component_div(&axes.component_mul(&axes)).normalize();
            (p, n_out)
        };
        let count = 3 + (rng.next() * 10.0) as usize;
        let contacts = (0..count)
            .map(|_| {
                let (p, n_out) = surface(rng);
                let n = -n_out + rng.direction() * rng.range(0.0, 0.2);
                let mu = if rng.next() < 0.05 {
                    0.0
                } else {
                    rng.range(0.1, 1.0)
                };
                ContactPoint {
                    point: Point3::from(p),
                    normal_in: n,
                    mu,
                }
            })
            .collect();
        let mut contacts: Vec<ContactPoint> = contacts;
        let variant = rng.next();
        if variant < 0.08 {
            // Coincident contacts.
            if let Some(c) = contacts.first().copied() {
                contacts.push(c);
                contacts.push(c);
            }
        } else if variant < 0.13 {
            // All normals parallel.
            let n = rng.direction();
            for c in &mut contacts {
                c.normal_in = n;
            }
        } else if variant < 0.18 {
            // No friction anywhere.
            for c in &mut contacts {
                c.mu = 0.0;
            }
        } else if variant < 0.23 {
            // All contacts on one half of the object.
            let side = rng.direction();
            for c in &mut contacts {
                if c.point.coords.dot(&side) < 0.0 {
                    c.point = Point3::from(-c.point.coords);
                    c.normal_in = -c.normal_in;
                }
            }
        }
        let com = Point3::from(rng.direction().component_mul(&axes) * rng.range(0.0, 0.2));
        let r_max = axes.max() + com.coords.norm();
        let (p, n_out) = surface(rng);
        Case {
            contacts,
            com,
            r_max,
            use_location: UseLocation {
                point: Point3::from(p),
                normal_out: n_out,
            },
            approach: rng.direction(),
            inertia: rng.range(1e-4, 1e-2),
            mass: rng.range(0.05, 1.0),
        }
    }

    pub(crate) fn v3(v: &Vector3<f64>) -> Value {
        json!([v.x, v.y, v.z])
    }

    pub(crate) fn number(v: &Value) -> f64 {
        match v {
            Value::String(s) if s == "inf" => f64::INFINITY,
            Value::String(s) if s == "-inf" => f64::NEG_INFINITY,
            other => other.as_f64().unwrap_or(f64::NAN),
        }
    }

    pub(crate) fn same(a: f64, b: f64, floor: f64) -> bool {
        if a.is_infinite() || b.is_infinite() {
            return a == b;
        }
        (a - b).abs() <= 1e-6 * a.abs().max(b.abs()).max(floor)
    }

    /// Epsilon values agree to 1e-6 relative, or both put the origin on the hull's
    /// boundary: a value within 1e-12 of zero has its sign decided by round-off (exact
    /// qhull's as much as ours), so it agrees with -1, "not strictly inside".
    pub(crate) fn same_epsilon(ours: f64, theirs: f64) -> bool {
        let boundary = |e: f64| e == -1.0 || e.abs() <= 1e-12;
        same(ours, theirs, 1e-9) || (boundary(ours) && boundary(theirs))
    }

    /// Our nine LP outcomes of one case (E_h x 6, E_i, U_tau), each with its name and
    /// scipy's result for it (`r` is one entry of the script's `results`).
    pub(crate) fn paired_lps<'a>(
        eh: &'a [LpOutcome; 6],
        ei: &'a LpOutcome,
        ut: &'a LpOutcome,
        r: &'a Value,
    ) -> impl Iterator<Item = (&'static str, &'a LpOutcome, &'a Value)> {
        let theirs = r["e_h"].as_array().map_or(&[][..], |a| a.as_slice());
        eh.iter()
            .zip(theirs)
            .map(|(o, t)| ("E_h", o, t))
            .chain([("E_i", ei, &r["e_i"]), ("U_tau", ut, &r["u_tau"])])
    }

    /// Counts a solved or an infeasible outcome.
    pub(crate) fn tally(status: LpStatus, solved: &mut usize, infeasible: &mut usize) {
        match status {
            LpStatus::Solved | LpStatus::AlmostSolved => *solved += 1,
            LpStatus::Infeasible => *infeasible += 1,
            _ => {}
        }
    }

    pub(crate) fn same_lp(ours: &LpOutcome, theirs: &Value) -> Result<(), String> {
        let value = number(&theirs[0]);
        let status = theirs[1].as_str().unwrap_or("?");
        let status_ok = match status {
            "optimal" => ours.status.is_solved(),
            "infeasible" => ours.status == LpStatus::Infeasible,
            "unbounded" => ours.status == LpStatus::Unbounded,
            _ => false,
        };
        if status_ok && same(ours.value, value, 1e-3) {
            Ok(())
        } else {
            Err(format!(
                "ours {} {:?}, scipy {value} {status}",
                ours.value, ours.status
            ))
        }
    }

    #[test]
    fn scipy_agrees_on_random_contact_sets() {
        let Some(python) = std::env::var_os("TGRASP_PYTHON") else {
            println!(
                "skipped: set TGRASP_PYTHON to a Python with numpy and scipy to run the scipy check"
            );
            return;
        };
        let count: usize = std::env::var("TGRASP_SCIPY_CASES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1000);
        let physics = Physics::default();
        let settings = LpSettings::default();
        let mut rng = Rng(0x7467_7261_7370_0004);
        let mut cases = Vec::new();
        let mut ours = Vec::new();
        let started = std::time::Instant::now();
        for _ in 0..count {
            let c = random_case(&mut rng);
            let w = edge_wrenches(&c.contacts, &c.com, c.r_max).unwrap();
            let frames: Vec<ContactFrame> = c
                .contacts
                .iter()
                .enumerate()
                .map(|(i, k)| ContactFrame::new(k, i).unwrap())
                .collect();
            cases.push(json!({
                "contacts": frames.iter().map(|f| json!({
                    "p": [f.point.x, f.point.y, f.point.z],
                    "n": v3(&f.normal), "u": v3(&f.u), "v": v3(&f.v), "mu": f.mu,
                })).collect::<Vec<_>>(),
                "com": [c.com.x, c.com.y, c.com.z],
                "edges": w.wrenches.iter().map(|x| x.iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
                "use_point": [c.use_location.point.x, c.use_location.point.y, c.use_location.point.z],
                "use_normal": v3(&c.use_location.normal_out),
                "approach": v3(&c.approach),
                "inertia": c.inertia,
                "mass": c.mass,
            }));
            let eps = epsilon_of_wrenches(&w, HullMode::Always, &settings);
            let model = FrictionModel::Pyramid8;
            // Both solvers, each against HiGHS: the simplex decides nearly all, clarabel
            // is what decides the rest.
            let lps = [LpMethod::Auto, LpMethod::Clarabel].map(|method| {
                let settings = LpSettings { method, ..settings };
                let eh = e_h(&c.contacts, c.com, model, &settings).unwrap();
                let ei = e_i(
                    &c.contacts,
                    c.com,
                    &c.use_location,
                    &c.approach,
                    c.inertia,
                    &physics,
                    &settings,
                )
                .unwrap();
                let ut = u_tau(
                    &c.contacts,
                    c.com,
                    &c.use_location,
                    c.mass,
                    &physics,
                    &settings,
                )
                .unwrap();
                (eh, ei, ut)
            });
            ours.push((eps, lps));
        }
        let ours_s = started.elapsed().as_secs_f64();
        let input = json!({
            "physics": {"g": physics.gravity_m_s2, "f_max": physics.f_max_n, "alpha": physics.alpha_impact_rad_s2},
            "cases": cases,
        });
        let path = std::env::temp_dir().join(format!(
            "tgrasp-scipy-check-{}-{:?}.json",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::write(&path, serde_json::to_vec(&input).unwrap()).unwrap();
        let started = std::time::Instant::now();
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scipy_check.py");
        let run = std::process::Command::new(python)
            .arg(script)
            .arg(&path)
            .output()
            .unwrap();
        let scipy_s = started.elapsed().as_secs_f64();
        let _ = std::fs::remove_file(&path);
        assert!(
            run.status.success(),
            "scipy_check.py failed: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let out: Value = serde_json::from_slice(&run.stdout).unwrap();
        let results = out["results"].as_array().unwrap();
        assert_eq!(results.len(), count);

        let mut failures = Vec::new();
        let (mut closure, mut lp_solved, mut lp_infeasible) = (0, 0, 0);
        let (mut auto_lps, mut by_simplex) = (0, 0);
        for (k, (r, (eps, lps))) in results.iter().zip(&ours).enumerate() {
            let their_eps = number(&r["eps"]);
            let their_vol = number(&r["volume"]);
            if eps.value > 0.0 {
                closure += 1;
            }
            if !same_epsilon(eps.value, their_eps) {
                failures.push(format!(
                    "case {k}: epsilon ours {} scipy {their_eps}",
                    eps.value
                ));
            }
            let vol = eps.volume.unwrap_or(f64::NAN);
            if !same(vol, their_vol, 1e-12) {
                failures.push(format!("case {k}: volume ours {vol} scipy {their_vol}"));
            }
            for (method, (eh, ei, ut)) in ["auto", "clarabel"].iter().zip(lps) {
                assert_eq!(r["e_h"].as_array().map(Vec::len), Some(6));
                for (name, o, t) in paired_lps(eh, ei, ut, r) {
                    tally(o.status, &mut lp_solved, &mut lp_infeasible);
                    if *method == "auto" {
                        auto_lps += 1;
                        by_simplex += usize::from(o.solver == LpSolver::Simplex);
                    } else {
                        assert_eq!(o.solver, LpSolver::Clarabel);
                    }
                    if let Err(e) = same_lp(o, t) {
                        failures.push(format!("case {k}: {name} ({method}): {e}"));
                    }
                }
            }
        }
        println!(
            "scipy check: {count} cases, {closure} force closure, {lp_solved} LPs solved, {lp_infeasible} infeasible (both solvers), {by_simplex} of {auto_lps} by the simplex, {} mismatches (tg-core {ours_s:.1} s, scipy {scipy_s:.1} s)",
            failures.len()
        );
        assert!(
            failures.is_empty(),
            "{} mismatches:\n{}",
            failures.len(),
            failures.join("\n")
        );
        // The check must have exercised both sides of every decision.
        assert!(closure > count / 20 && closure < count - count / 20);
        assert!(lp_solved > 0 && lp_infeasible > 0);
        assert!(by_simplex > auto_lps * 9 / 10, "{by_simplex} of {auto_lps}");
    }
}

/// Relative size below which a lever arm or a torque counts as zero in [`momentum_discharge`].
const DISCHARGE_ZERO_TOL: f64 = 1e-12;

/// Rotational inertia I (kg m^2) of the object about the wrist axis (thesis 4.3.1, 5.3.3.1).
///
/// The wrist axis is the line through `axis_point` (the palm origin) along `axis_dir`
/// (the approach direction z_g; any non-zero length). By the parallel-axis theorem,
/// `I = d^T I_com d + m |r_perp|^2` with `d` the unit axis, `I_com` the inertia tensor
/// about the centre of mass `com` (object frame), `m` the mass and `r_perp` the part of
/// `com - axis_point` perpendicular to the axis. The thesis assumed unit density; we
/// take the configured density, through `inertia_com` and `mass_kg` as
/// [`crate::mass::MassProperties`] gives them (its `inertia_kg_m2`, `mass_kg`,
/// `center_of_mass`). The hand's own inertia is not included (thesis 4.3.1).
///
/// NaN where an input is not finite, the mass is negative or `axis_dir` has zero length.
pub fn rotational_inertia(
    inertia_com: &nalgebra::Matrix3<f64>,
    mass_kg: f64,
    com: &Point3<f64>,
    axis_point: &Point3<f64>,
    axis_dir: &nalgebra::Vector3<f64>,
) -> f64 {
    let finite = inertia_com.iter().all(|x| x.is_finite())
        && mass_kg.is_finite()
        && com.coords.iter().all(|x| x.is_finite())
        && axis_point.coords.iter().all(|x| x.is_finite())
        && axis_dir.iter().all(|x| x.is_finite());
    let len = axis_dir.norm();
    if !finite || mass_kg < 0.0 || len == 0.0 || !len.is_finite() {
        return f64::NAN;
    }
    let d = axis_dir / len;
    let r = com - axis_point;
    let r_perp = r - d * r.dot(&d);
    // thesis 5.3.3.1: inertia about the wrist axis, shifted from the centre of mass.
    d.dot(&(inertia_com * d)) + mass_kg * r_perp.norm_squared()
}

/// Momentum discharge efficiency delta in [0, 1] (thesis eq. 5.3).
///
/// `delta = max(0, tau~_u / |tau~_u| . tau_I / |tau_I|)`, torques about the centre of
/// mass `com`, the point every torque of the E_i problem is taken about (thesis 5.3.3.2,
/// `W_1 = [-n_u; -(P_u - O_COG) x n_u]`):
/// - `tau~_u = (P_u - com) x (-n_u)` is the torque of a unit force along the inward use
///   normal (`use_normal_out` is the outward normal n_u) at the use point P_u: the push of
///   the struck target on the object, E_i's free reaction `W_1`.
/// - `tau_I` is the inertial torque to be discharged at impact. The wrist turns the
///   object about the approach axis z_g (`approach`) with angular velocity along +z_g
///   (clockwise seen from behind the hand, thesis 4.3.2); the impact must brake that
///   rotation, so the torque it has to deliver is along -z_g: the opposite of E_i's fixed
///   d'Alembert torque `W-bar_1 = [0; I alpha z_g]`, which the grasp must balance. We
///   read eq. 5.3's tau_I as this braking torque (`tau_I / |tau_I| = -z_g`, independent of
///   I > 0 and, being a couple, of the point): then delta = 1 exactly where the reaction
///   alone cancels the inertial torque of E_i, and delta = 0 where the reaction could only
///   add to it (E_i then cannot use it), so delta and E_i agree. Literally reading tau_I
///   as `W-bar_1` would reward the use points where the impact works against the grasp.
///
/// Equivalently `delta = max(0, ((P_u - com) x n_u) . z_g / |(P_u - com) x n_u|)`: 1 when
/// the outward face at P_u leads the rotation (a rod turned about +z_g strikes with the
/// face its motion points into). 0 where the inward force has no torque about the centre
/// of mass (its line passes through it). NaN where an input is not finite or a direction
/// has zero length.
pub fn momentum_discharge(
    com: &Point3<f64>,
    use_point: &Point3<f64>,
    use_normal_out: &nalgebra::Vector3<f64>,
    approach: &nalgebra::Vector3<f64>,
) -> f64 {
    let finite = com.coords.iter().all(|x| x.is_finite())
        && use_point.coords.iter().all(|x| x.is_finite())
        && use_normal_out.iter().all(|x| x.is_finite())
        && approach.iter().all(|x| x.is_finite());
    let (n_len, z_len) = (use_normal_out.norm(), approach.norm());
    if !finite || n_len == 0.0 || z_len == 0.0 || !n_len.is_finite() || !z_len.is_finite() {
        return f64::NAN;
    }
    let r = use_point - com;
    let tau_u = r.cross(&(-use_normal_out / n_len));
    let tau_i = -approach / z_len;
    let t = tau_u.norm();
    if !t.is_finite() {
        return f64::NAN;
    }
    if t <= DISCHARGE_ZERO_TOL * r.norm() {
        return 0.0;
    }
    // thesis eq. 5.3
    (tau_u.dot(&tau_i) / t).clamp(0.0, 1.0)
}

#[cfg(test)]
mod geometric_tests {
    use super::*;
    use crate::lp::{LpSettings, LpStatus, Physics, UseLocation, e_i};
    use nalgebra::{Matrix3, Rotation3, Vector3};
    use proptest::prelude::*;
    use std::f64::consts::FRAC_1_SQRT_2;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-9)
    }

    /// A thin uniform rod of mass m and length l along x, centred at its centre of mass.
    fn rod(m: f64, l: f64) -> Matrix3<f64> {
        let side = m * l * l / 12.0;
        Matrix3::from_diagonal(&Vector3::new(0.0, side, side))
    }

    #[test]
    fn inertia_of_a_rod_about_its_centre_its_end_and_an_offset_axis() {
        let (m, l) = (0.3, 0.25);
        let t = rod(m, l);
        let c = Point3::origin();
        let z = Vector3::z();
        // About its centre, perpendicular: m l^2 / 12.
        let centre = rotational_inertia(&t, m, &c, &c, &z);
        assert!(close(centre, m * l * l / 12.0), "{centre}");
        // About one end: m l^2 / 3.
        let end = rotational_inertia(&t, m, &c, &Point3::new(-l / 2.0, 0.0, 0.0), &z);
        assert!(close(end, m * l * l / 3.0), "{end}");
        // About its own axis: 0 for a thin rod, wherever along the axis the point is.
        let own = rotational_inertia(&t, m, &c, &Point3::new(0.7, 0.0, 0.0), &Vector3::x());
        assert!(own.abs() < 1e-15, "{own}");
        // An axis at 30 degrees to the rod through its centre: sin^2 m l^2 / 12.
        let a = 30f64.to_radians();
        let tilted = rotational_inertia(&t, m, &c, &c, &Vector3::new(a.cos(), a.sin(), 0.0));
        assert!(
            close(tilted, a.sin().powi(2) * m * l * l / 12.0),
            "{tilted}"
        );
        // Parallel axis offset by d along y, also moved along the axis and given unnormalised.
        let d = 0.08;
        let off = rotational_inertia(&t, m, &c, &Point3::new(0.0, d, 5.0), &(3.0 * z));
        assert!(close(off, m * l * l / 12.0 + m * d * d), "{off}");
    }

    #[test]
    fn inertia_rejects_bad_input_with_nan() {
        let t = rod(1.0, 1.0);
        let o = Point3::origin();
        assert!(rotational_inertia(&t, 1.0, &o, &o, &Vector3::zeros()).is_nan());
        assert!(rotational_inertia(&t, -1.0, &o, &o, &Vector3::z()).is_nan());
        assert!(rotational_inertia(&t, f64::NAN, &o, &o, &Vector3::z()).is_nan());
        assert!(
            rotational_inertia(
                &t,
                1.0,
                &o,
                &Point3::new(f64::INFINITY, 0.0, 0.0),
                &Vector3::z()
            )
            .is_nan()
        );
        let mut bad = t;
        bad[(0, 1)] = f64::NAN;
        assert!(rotational_inertia(&bad, 1.0, &o, &o, &Vector3::z()).is_nan());
    }

    #[test]
    fn inertia_of_the_built_in_mass_properties_matches_a_box() {
        // A box from the mass module's exact integrals: a x b x c, density rho; about the
        // z axis through a corner edge: m (a^2 + b^2) / 12 + m ((a/2)^2 + (b/2)^2).
        let (a, b, c, rho) = (0.1, 0.04, 0.02, 800.0);
        let v = |x: f64, y: f64, z: f64| Point3::new(x * a, y * b, z * c);
        let mesh = crate::TriMesh {
            vertices: vec![
                v(0.0, 0.0, 0.0),
                v(1.0, 0.0, 0.0),
                v(1.0, 1.0, 0.0),
                v(0.0, 1.0, 0.0),
                v(0.0, 0.0, 1.0),
                v(1.0, 0.0, 1.0),
                v(1.0, 1.0, 1.0),
                v(0.0, 1.0, 1.0),
            ],
            triangles: vec![
                [0, 2, 1],
                [0, 3, 2],
                [4, 5, 6],
                [4, 6, 7],
                [0, 1, 5],
                [0, 5, 4],
                [1, 2, 6],
                [1, 6, 5],
                [2, 3, 7],
                [2, 7, 6],
                [3, 0, 4],
                [3, 4, 7],
            ],
        };
        let mp = crate::mass::exact("box", &mesh, rho, Vec::new()).unwrap();
        let m = rho * a * b * c;
        let expect = m * (a * a + b * b) / 12.0 + m * (a * a + b * b) / 4.0;
        let got = rotational_inertia(
            &mp.inertia_kg_m2,
            mp.mass_kg,
            &mp.center_of_mass,
            &Point3::origin(),
            &Vector3::z(),
        );
        assert!((got - expect).abs() < 1e-9 * expect, "{got} {expect}");
    }

    #[test]
    fn delta_of_a_rod_struck_at_its_tip() {
        // The rod lies along +x from its centre of mass; the wrist turns it about +z, so its
        // tip (L, 0, 0) moves along +y: the face looking +y strikes, the face looking -y
        // trails, the tip's end face (normal +x) pushes through the centre of mass.
        let (c, z) = (Point3::origin(), Vector3::z());
        let tip = Point3::new(0.2, 0.0, 0.0);
        assert_eq!(momentum_discharge(&c, &tip, &Vector3::y(), &z), 1.0);
        assert_eq!(momentum_discharge(&c, &tip, &-Vector3::y(), &z), 0.0);
        assert_eq!(momentum_discharge(&c, &tip, &Vector3::x(), &z), 0.0);
        // Turning the other way swaps the faces.
        assert_eq!(momentum_discharge(&c, &tip, &-Vector3::y(), &-z), 1.0);
        // A normal tilted 45 degrees toward the approach axis: half its force has no
        // torque about z: (0.2 x (0, 1, 1)/sqrt2) = 0.2 (0, -1, 1)/sqrt2, cos = 1/sqrt2.
        let tilted = momentum_discharge(&c, &tip, &Vector3::new(0.0, 1.0, 1.0), &z);
        assert!(close(tilted, FRAC_1_SQRT_2), "{tilted}");
        // Only the direction of the normal and of the axis count.
        assert_eq!(
            momentum_discharge(&c, &tip, &(7.0 * Vector3::y()), &(0.1 * z)),
            1.0
        );
        // Bad input.
        assert!(momentum_discharge(&c, &tip, &Vector3::zeros(), &z).is_nan());
        assert!(momentum_discharge(&c, &tip, &Vector3::y(), &Vector3::zeros()).is_nan());
        assert!(
            momentum_discharge(&c, &Point3::new(f64::NAN, 0.0, 0.0), &Vector3::y(), &z).is_nan()
        );
        // The use point at the centre of mass has no lever.
        assert_eq!(momentum_discharge(&c, &c, &Vector3::y(), &z), 0.0);
    }

    #[test]
    fn delta_one_is_where_e_i_takes_the_impact_on_the_use_point() {
        // Two fingers squeeze at x = +-a; the use point is at height h with outward normal
        // -x. Turning about -y the reaction alone cancels the inertial torque (delta = 1,
        // E_i = tau / h by the lever); about +y it would add to it (delta = 0, the fingers'
        // friction takes it all: E_i = tau / (a mu)).
        let (a, h, mu, inertia) = (0.03, 0.2, 0.5, 2e-3);
        let contacts: Vec<ContactPoint> = [(a, -1.0), (-a, 1.0)]
            .iter()
            .map(|&(x, n)| ContactPoint {
                point: Point3::new(x, 0.0, 0.0),
                normal_in: Vector3::new(n, 0.0, 0.0),
                mu,
            })
            .collect();
        let use_location = UseLocation {
            point: Point3::new(0.0, 0.0, h),
            normal_out: -Vector3::x(),
        };
        let (p, s) = (Physics::default(), LpSettings::default());
        let tau = inertia * p.alpha_impact_rad_s2;
        let c = Point3::origin();
        for (axis, delta, effort) in [
            (-Vector3::y(), 1.0, tau / h),
            (Vector3::y(), 0.0, tau / (a * mu)),
        ] {
            let d = momentum_discharge(&c, &use_location.point, &use_location.normal_out, &axis);
            assert_eq!(d, delta);
            let out = e_i(&contacts, c, &use_location, &axis, inertia, &p, &s).unwrap();
            assert_eq!(out.status, LpStatus::Solved);
            assert!(
                (out.value - effort).abs() < 1e-6 * effort,
                "{} {effort}",
                out.value
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn geometric_metrics_are_frame_invariant_and_bounded(
            ax in -PI_F..PI_F, ay in -PI_F..PI_F, az in -PI_F..PI_F,
            p in prop::array::uniform3(-0.2f64..0.2),
            q in prop::array::uniform3(-0.2f64..0.2),
            n in prop::array::uniform3(-1.0f64..1.0),
            z in prop::array::uniform3(-1.0f64..1.0),
            diag in prop::array::uniform3(1e-5f64..1e-3),
            m in 0.01f64..2.0,
            slide in -1.0f64..1.0,
        ) {
            let (n, z) = (Vector3::from(n), Vector3::from(z));
            prop_assume!(n.norm() > 1e-3 && z.norm() > 1e-3);
            let (com, use_point, palm) = (Point3::from(p), Point3::from(q), Point3::new(0.01, -0.02, 0.03));
            let rot = Rotation3::from_euler_angles(ax, ay, az);
            let t = Matrix3::from_diagonal(&Vector3::from(diag));
            let inertia = rotational_inertia(&t, m, &com, &palm, &z);
            prop_assert!(inertia >= diag.iter().copied().fold(f64::INFINITY, f64::min) - 1e-15);
            // Rotating everything together changes nothing; nor does sliding the axis point
            // along the axis.
            let moved = rotational_inertia(
                &(rot.matrix() * t * rot.matrix().transpose()),
                m,
                &(rot * com),
                &(rot * (palm + z * slide)),
                &(rot * z),
            );
            prop_assert!((moved - inertia).abs() <= 1e-9 * inertia);
            let d = momentum_discharge(&com, &use_point, &n, &z);
            prop_assert!((0.0..=1.0).contains(&d));
            let d_rot = momentum_discharge(&(rot * com), &(rot * use_point), &(rot * n), &(rot * z));
            prop_assert!((d - d_rot).abs() <= 1e-9);
            // A use point on the far side of the centre of mass with the opposite normal
            // has the same torque: the same delta.
            let mirrored = momentum_discharge(&com, &(com - (use_point - com)), &-n, &z);
            prop_assert!((d - mirrored).abs() <= 1e-9);
        }
    }

    const PI_F: f64 = std::f64::consts::PI;
}

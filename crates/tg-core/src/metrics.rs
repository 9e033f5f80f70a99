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

use nalgebra::{Matrix6, Point3};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};

use crate::lp::{LpSettings, LpStatus};
use crate::wrench::{ContactPoint, EdgeWrenches, Wrench, WrenchError, edge_wrenches};

/// Margins of the closure LP (weights normalised to sum 1, times the number of
/// wrenches) within this of 0 are left to the hull to decide.
const CLOSURE_MARGIN_TOL: f64 = 1e-6;

/// Wrench sets whose smallest / largest singular value is below this span less than 6-D.
const RANK_TOL: f64 = 1e-9;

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
    let gram: Matrix6<f64> = wrenches.iter().map(|w| w * w.transpose()).sum();
    let eig = gram.symmetric_eigenvalues();
    let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| {
        (lo.min(e), hi.max(e))
    });
    let rank_ratio = if hi > 0.0 {
        (lo.max(0.0) / hi).sqrt()
    } else {
        0.0
    };
    if rank_ratio < RANK_TOL {
        return ClosureTest {
            rank_ratio,
            ..no(LpStatus::Solved)
        };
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
        // The LP is always feasible and bounded; anything else is a solver failure.
        _ => return unsure(LpStatus::SolverFailed),
    };
    let margin = solver.solution.x.get(m).copied().unwrap_or(f64::NAN) * m as f64;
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
    /// qhull failed (for example: the wrenches span less than 6-D).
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

/// The 6-D convex hull of `wrenches` by qhull (options `Qt`: triangulated output, exact
/// merges by default in 6-D; no joggle), facet distances from the origin and volume.
pub fn wrench_hull(wrenches: &[Wrench]) -> Result<WrenchHull, HullError> {
    if wrenches.len() < 7 {
        return Err(HullError::TooFewPoints(wrenches.len()));
    }
    if !wrenches.iter().all(|w| w.iter().all(|x| x.is_finite())) {
        return Err(HullError::NonFinite);
    }
    let coords: Vec<f64> = wrenches.iter().flat_map(|w| w.iter().copied()).collect();
    let qh = qhull::Qh::builder()
        .compute(true)
        .capture_stderr(true)
        .qhull_args(["Qt"])
        .map_err(|e| HullError::Qhull(e.to_string()))?
        .build_managed(6, coords)
        .map_err(|e| HullError::Qhull(e.kind_text()))?;

    // The volume is a sum of simplex volumes from an interior point (the centroid of
    // the input), so it does not need the origin to be inside.
    let centroid: Wrench = wrenches.iter().sum::<Wrench>() / wrenches.len() as f64;
    let mut min_distance = f64::INFINITY;
    let mut volume = 0.0;
    let mut facets = 0;
    for facet in qh.facets() {
        facets += 1;
        min_distance = min_distance.min(-facet.offset());
        let Some(vertices) = facet.vertices() else {
            return Err(HullError::Qhull("facet without vertices".into()));
        };
        let mut simplex = Matrix6::<f64>::zeros();
        let mut count = 0;
        for vertex in vertices.iter() {
            let Some(point) = vertex.point() else {
                return Err(HullError::Qhull("vertex without coordinates".into()));
            };
            if count < 6 && point.len() == 6 {
                for (r, x) in point.iter().enumerate() {
                    simplex[(r, count)] = x - centroid[r];
                }
            }
            count += 1;
        }
        if count != 6 {
            return Err(HullError::Qhull(format!(
                "non-simplicial facet with {count} vertices"
            )));
        }
        volume += simplex.determinant().abs() / 720.0;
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

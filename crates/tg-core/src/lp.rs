//! The one general grasp LP (thesis 5.3.3.2), and its three instances E_h (eq. 5.5),
//! E_i (eq. 5.4) and U_tau (eq. 5.6), on a certified dense simplex backed by clarabel.
//!
//! The thesis' program, for contacts `C_1 .. C_nc`, fixed external wrenches
//! `W-bar_1 .. W-bar_k` and variable external wrenches `W_1 .. W_v`:
//!
//! ```text
//! sum_j t_ij <= mu n_i,  t_ij >= 0,  0 <= n_i <= tau_N,  w_l >= 0,
//! sum_i M_i [t_i1 .. t_i8 n_i]^T + sum_j W-bar_j + sum_l W_l w_l = 0,
//! ```
//!
//! with a linear objective. For the 8-edge pyramid we use the equivalent edge-weight
//! form: contact `i` gets 8 weights `lambda_ij >= 0` on the edge forces
//! `n_i^ + mu d_j` (d_j the unit tangent at j 45 degrees), so `n_i = sum_j lambda_ij` and
//! the tangential force is `mu n_i` times a point of the octagon spanned by the `d_j`.
//! The thesis' `(t_i, n_i)` with `sum_j t_ij <= mu n_i` spans the same octagon (the
//! octagon contains its centre), so both forms have the same feasible forces and the
//! same optimum, with one variable and one row fewer per contact here (the scipy
//! check in `tests/scipy_check.py` solves the thesis' form literally).
//! For the exact cone ([`FrictionModel::Cone`]) contact `i` gets `(f_n, f_u, f_v)` with
//! `|(f_u, f_v)| <= mu f_n` as a second-order cone.
//!
//! **clarabel solves the LP dual of that program**, which has the same optimum and
//! gives the contact forces as its multipliers. Write the primal as
//!
//! ```text
//! (P)  min q^T x   s.t.  M x = r,  N x <= tau 1,  x in C
//! ```
//!
//! with x the contact variables and the w_l, M their (torque-scaled) wrenches,
//! r = -sum W-bar, N x the normal force of every capped contact and C the product of
//! the half-lines (edge weights, w_l) and the friction cones. Its Lagrange dual is
//!
//! ```text
//! (D)  max r^T y - tau 1^T u   s.t.  q - M^T y + N^T u in C*,  u >= 0
//! ```
//!
//! with C* = C for the half-lines and, for a cone contact,
//! C* = {(a, b, c): |(b, c)| <= a / mu}. Both are linear (or second-order cone)
//! programs over closed convex cones; for our three instances (D) is always feasible
//! (E_h, E_i: q >= 0, so y = 0, u = 0; U_tau: y = -s W_1 with s |W_1|^2 >= 1 and u
//! large), so by strong duality either both are solvable with equal optima, or (D)
//! is unbounded and (P) infeasible. clarabel returns with (D)'s solution its dual
//! multipliers z >= 0 of the rows of (D), which satisfy exactly the constraints of (P)
//! (`M x = r`, `N x + slack = tau`, x in C): they are the optimal x of (P)
//! (for a cone contact `x = D z`, D = diag(1/mu, 1, 1), see the assembly). The
//! value is read off x as before and the equilibrium is checked in our units.
//! Why: (D) has 6 (+ one per capped contact) variables and one row per edge weight,
//! where (P) has a variable *and* a row per edge weight plus 6 equality rows, so
//! clarabel's KKT system is about half the size (measured: the LPs 1.9x to 2.1x
//! faster, see `benches/metrics.rs`). A general objective can make (D) infeasible;
//! then (P) is unbounded or infeasible, which one the same matrices decide with a
//! zero objective in (P) ([`AssembledLp::solve`]).
//!
//! **Two solvers, one problem.** With the default [`LpMethod::Auto`], a problem
//! whose every contact is a pyramid (or frictionless) goes first to a dense two-phase
//! simplex (the crate's `simplex` module) on (P) itself (the transposed rows of (D) are its
//! columns, the `u_i >= 0` rows the slacks of the caps). It returns a value only with a
//! certificate recomputed from the original data: primal feasibility and nonnegative
//! reduced costs (optimality, by weak duality) or a Farkas vector (infeasibility), to
//! 1e-9. Everything it cannot certify, and every exact-cone problem, goes to clarabel
//! on (D), and [`LpOutcome::solver`] says which decided. Why: these LPs are so small
//! (6 rows, ~40 columns) that clarabel's ~10 interior-point iterations cost ~17 us each
//! in sparse-machinery overhead, where a tableau pivot costs well under a microsecond;
//! measured on the bench's real grasps the simplex is 20x to 30x faster and decides all
//! of them, and the scipy check compares both solvers to HiGHS case by case.
//! [`LpMethod::Clarabel`] sends everything to clarabel.
//!
//! Units: forces N, torques N m about the centre of mass, object frame. The torque
//! rows of the equilibrium are divided internally by a length (the largest contact
//! distance from the centre of mass) for conditioning; that does not change the
//! solution.
//!
//! A problem never panics or hangs: the simplex has a pivot limit (then clarabel
//! takes over), clarabel runs with an iteration and a time limit, and every solver
//! status maps to an [`LpStatus`] and a value (thesis 5.3.5 reports solver freezes on
//! degenerate inputs).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    SupportedConeT,
};
use nalgebra::{Point3, Vector3};

use crate::simplex;
use crate::wrench::{
    ContactFrame, ContactPoint, FrictionModel, PYRAMID_EDGES, Wrench, WrenchError, contact_frames,
    force_wrench, torque_wrench, wrench_at,
};

/// Friction coefficients below this are treated as frictionless (normal force only).
const MU_FRICTIONLESS: f64 = 1e-12;

/// Relative tolerance of our own check of the equilibrium after a solve.
const EQUILIBRIUM_TOL: f64 = 1e-6;

/// Solver limits and tolerances for every grasp LP.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LpSettings {
    /// Interior-point iteration limit (clarabel `max_iter`). The simplex has its own
    /// pivot limit (50 per row and column), past which clarabel takes the problem.
    pub max_iter: u32,
    /// Wall-clock limit per solve, seconds (clarabel `time_limit`): a last guard only,
    /// far above any normal solve, because a limit that can bite on a loaded machine
    /// would make the records depend on the machine; `max_iter` is the real bound.
    pub time_limit_s: f64,
    /// Feasibility and duality-gap tolerance (clarabel `tol_feas`, `tol_gap_abs`, `tol_gap_rel`).
    pub tol: f64,
    /// Which solver takes the problem first.
    #[serde(default)]
    pub method: LpMethod,
}

/// Which solver solves the grasp LPs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LpMethod {
    /// The certified dense simplex where every contact is a pyramid (or frictionless),
    /// clarabel for the exact cone and for every answer the simplex cannot certify.
    #[default]
    Auto,
    /// clarabel for every problem.
    Clarabel,
}

impl Default for LpSettings {
    fn default() -> Self {
        Self {
            max_iter: 100,
            time_limit_s: 5.0,
            // 1e-8 left values near 1e-3 (a U_tau of a two-contact grasp) 3e-6 relative
            // from HiGHS' vertex; 1e-9 keeps them within 1e-6 for about 10% more time.
            tol: 1e-9,
            method: LpMethod::Auto,
        }
    }
}

impl LpSettings {
    /// The clarabel settings: quiet, limited, and allowing data updates (no presolve).
    pub(crate) fn clarabel(&self) -> DefaultSettings<f64> {
        let time_limit = if self.time_limit_s.is_finite() && self.time_limit_s > 0.0 {
            self.time_limit_s
        } else {
            LpSettings::default().time_limit_s
        };
        let tol = if self.tol.is_finite() && self.tol > 0.0 {
            self.tol
        } else {
            LpSettings::default().tol
        };
        DefaultSettings::<f64> {
            verbose: false,
            max_iter: self.max_iter,
            time_limit,
            // Data updates (the six E_h problems share the matrix) need the original rows.
            presolve_enable: false,
            input_sparse_dropzeros: false,
            tol_feas: tol,
            tol_gap_abs: tol,
            tol_gap_rel: tol,
            // Iterative refinement of every KKT solve cost 40% of the time of these
            // tiny, well-scaled problems and changed no value beyond 1e-8 relative
            // (measured on the bench's grasps and the scipy check's random contact sets).
            iterative_refinement_enable: false,
            max_threads: 1,
            ..DefaultSettings::<f64>::default()
        }
    }
}

/// Physical parameters of the LP metrics (issue 4: recorded with the data).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Physics {
    /// Gravitational acceleration (m/s^2) for U_tau's weight.
    pub gravity_m_s2: f64,
    /// Per-contact normal force cap tau_N of U_tau (N; about a Barrett fingertip).
    pub f_max_n: f64,
    /// Angular deceleration at impact (rad/s^2): E_i's torque is I * alpha_impact.
    pub alpha_impact_rad_s2: f64,
    /// Friction cone model of every LP metric.
    pub friction_model: FrictionModel,
}

impl Default for Physics {
    fn default() -> Self {
        Self {
            gravity_m_s2: 9.81,
            f_max_n: 15.0,
            alpha_impact_rad_s2: 1000.0,
            friction_model: FrictionModel::Pyramid8,
        }
    }
}

/// Whether the objective is minimised or maximised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sense {
    /// Minimise the objective.
    Minimize,
    /// Maximise the objective.
    Maximize,
}

/// A linear objective over the LP's physical quantities.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    /// Minimise or maximise.
    pub sense: Sense,
    /// Coefficient of every contact's normal force `n_i` (the thesis' `sum n_i` is 1).
    pub normal_force: f64,
    /// Coefficient of each variable wrench's weight `w_l`, in the order they were added.
    pub variable: Vec<f64>,
}

impl Objective {
    /// `minimize sum_i n_i` (thesis eqs. 5.4, 5.5).
    pub fn min_normal_sum() -> Self {
        Self {
            sense: Sense::Minimize,
            normal_force: 1.0,
            variable: Vec::new(),
        }
    }

    /// `maximize w_l` for variable wrench `l` of `count` (thesis eq. 5.6 with l = 0).
    pub fn max_variable(l: usize, count: usize) -> Self {
        let mut variable = vec![0.0; count];
        if let Some(c) = variable.get_mut(l) {
            *c = 1.0;
        }
        Self {
            sense: Sense::Maximize,
            normal_force: 0.0,
            variable,
        }
    }
}

/// How a grasp LP ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LpStatus {
    /// Solved to full accuracy.
    Solved,
    /// Solved to clarabel's reduced accuracy.
    AlmostSolved,
    /// No feasible contact forces (clarabel `PrimalInfeasible` or `AlmostPrimalInfeasible`).
    Infeasible,
    /// The objective is unbounded (clarabel `DualInfeasible` or `AlmostDualInfeasible`).
    Unbounded,
    /// Iteration limit reached: value unknown.
    MaxIterations,
    /// Time limit reached: value unknown.
    MaxTime,
    /// clarabel made no progress: value unknown (not taken as infeasible).
    InsufficientProgress,
    /// clarabel's numerical error, or a "solved" answer that fails our equilibrium check.
    NumericalError,
    /// The solver could not be set up or ended for another reason: value unknown.
    SolverFailed,
}

impl LpStatus {
    /// True when the value is a solution (`Solved` or `AlmostSolved`).
    pub fn is_solved(&self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }

    /// True when the value is known: solved, infeasible or unbounded.
    pub fn is_decided(&self) -> bool {
        matches!(
            self,
            Self::Solved | Self::AlmostSolved | Self::Infeasible | Self::Unbounded
        )
    }
}

/// The result of one grasp LP.
#[derive(Debug, Clone, PartialEq)]
pub struct LpOutcome {
    /// Optimal objective; +inf (minimise) / -inf (maximise) when infeasible, the opposite
    /// infinity when unbounded, NaN when the status says the value is unknown.
    pub value: f64,
    /// How the solve ended.
    pub status: LpStatus,
    /// Iterations used: simplex pivots plus clarabel's interior-point iterations.
    pub iterations: u32,
    /// The solver that decided the value.
    pub solver: LpSolver,
    /// The optimal force of each contact on the object (N, object frame); empty unless solved.
    pub contact_forces: Vec<Vector3<f64>>,
    /// The optimal weight `w_l` of each variable wrench; empty unless solved.
    pub variable: Vec<f64>,
}

/// Which solver decided an LP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LpSolver {
    /// None was needed (no contact variables) or none could be run.
    None,
    /// The certified dense simplex.
    Simplex,
    /// clarabel's interior point.
    Clarabel,
}

impl LpOutcome {
    fn undecided(status: LpStatus, iterations: u32) -> Self {
        Self {
            value: f64::NAN,
            status,
            iterations,
            solver: LpSolver::None,
            contact_forces: Vec::new(),
            variable: Vec::new(),
        }
    }

    fn infeasible(sense: Sense, iterations: u32) -> Self {
        let value = match sense {
            Sense::Minimize => f64::INFINITY,
            Sense::Maximize => f64::NEG_INFINITY,
        };
        Self {
            value,
            ..Self::undecided(LpStatus::Infeasible, iterations)
        }
    }

    fn unbounded(sense: Sense, iterations: u32) -> Self {
        let value = match sense {
            Sense::Minimize => f64::NEG_INFINITY,
            Sense::Maximize => f64::INFINITY,
        };
        Self {
            value,
            ..Self::undecided(LpStatus::Unbounded, iterations)
        }
    }
}

/// A grasp LP that cannot be built from its inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LpError {
    /// A contact or the centre of mass is invalid.
    #[error(transparent)]
    Wrench(#[from] WrenchError),
    /// An external wrench, use location, axis or parameter is NaN or infinite.
    #[error("{0} is not finite")]
    NonFinite(&'static str),
    /// The normal force cap is not a number >= 0.
    #[error("normal force cap {0} N is not a number >= 0")]
    BadCap(f64),
    /// The objective names a different number of variable wrenches than were added.
    #[error("objective has {got} variable-wrench coefficients, the problem has {expected}")]
    ObjectiveLength {
        /// Variable wrenches in the problem.
        expected: usize,
        /// Coefficients in the objective.
        got: usize,
    },
    /// A direction (gravity, approach axis, use normal) has zero length.
    #[error("{0} has zero length")]
    ZeroDirection(&'static str),
}

/// The variables of one contact.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ContactVars {
    /// One normal force (mu = 0).
    Frictionless,
    /// 8 edge weights.
    Pyramid,
    /// `(f_n, f_u, f_v)` in a second-order cone.
    Cone,
}

impl ContactVars {
    fn count(self) -> usize {
        match self {
            Self::Frictionless => 1,
            Self::Pyramid => PYRAMID_EDGES,
            Self::Cone => 3,
        }
    }
}

/// The general grasp LP of thesis 5.3.3.2, before assembly.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspLp {
    frames: Vec<ContactFrame>,
    com: Point3<f64>,
    model: FrictionModel,
    fixed: Wrench,
    variable: Vec<Wrench>,
    normal_cap: Option<f64>,
    objective: Objective,
}

fn finite_wrench(w: &Wrench, what: &'static str) -> Result<(), LpError> {
    if w.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(LpError::NonFinite(what))
    }
}

impl GraspLp {
    /// A problem with these contacts (torques about `com`), no external wrenches, no
    /// normal cap, and the objective `minimize sum n_i`.
    pub fn new(
        contacts: &[ContactPoint],
        com: Point3<f64>,
        model: FrictionModel,
    ) -> Result<Self, LpError> {
        if !com.coords.iter().all(|c| c.is_finite()) {
            return Err(WrenchError::BadCentre.into());
        }
        Ok(Self {
            frames: contact_frames(contacts)?,
            com,
            model,
            fixed: Wrench::zeros(),
            variable: Vec::new(),
            normal_cap: None,
            objective: Objective::min_normal_sum(),
        })
    }

    /// Adds a fixed external wrench `W-bar_j` (N; N m about the centre of mass).
    pub fn fixed_wrench(mut self, w: Wrench) -> Result<Self, LpError> {
        finite_wrench(&w, "fixed wrench")?;
        self.fixed += w;
        Ok(self)
    }

    /// Adds a variable external wrench `W_l`, used with a weight `w_l >= 0`.
    pub fn variable_wrench(mut self, w: Wrench) -> Result<Self, LpError> {
        finite_wrench(&w, "variable wrench")?;
        self.variable.push(w);
        Ok(self)
    }

    /// Caps every contact's normal force: `n_i <= tau_n` (N).
    pub fn normal_cap(mut self, tau_n: f64) -> Result<Self, LpError> {
        if tau_n.is_nan() || tau_n < 0.0 {
            return Err(LpError::BadCap(tau_n));
        }
        self.normal_cap = tau_n.is_finite().then_some(tau_n);
        Ok(self)
    }

    /// Sets the objective; its variable coefficients must match the variable wrenches.
    pub fn objective(mut self, objective: Objective) -> Result<Self, LpError> {
        if !objective.normal_force.is_finite() || !objective.variable.iter().all(|c| c.is_finite())
        {
            return Err(LpError::NonFinite("objective"));
        }
        self.objective = objective;
        Ok(self)
    }

    /// Number of contacts.
    pub fn contact_count(&self) -> usize {
        self.frames.len()
    }

    /// Builds the matrices and the solver once; solve it (again) with [`AssembledLp::solve`].
    pub fn assemble(&self, settings: &LpSettings) -> Result<AssembledLp, LpError> {
        if self.objective.variable.len() != self.variable.len() {
            return Err(LpError::ObjectiveLength {
                expected: self.variable.len(),
                got: self.objective.variable.len(),
            });
        }
        Ok(AssembledLp::new(self, settings))
    }

    /// Assembles and solves.
    pub fn solve(&self, settings: &LpSettings) -> Result<LpOutcome, LpError> {
        Ok(self.assemble(settings)?.solve())
    }
}

/// An assembled grasp LP: the matrices and the clarabel solver, ready to solve for
/// any fixed wrench (only the fixed wrench changes between thesis E_h's six gravity
/// directions, so the factorisation structure is reused).
///
/// clarabel is given the LP dual of the thesis' program (built in `AssembledLp::new`); the
/// contact forces are its dual variables.
pub struct AssembledLp {
    frames: Vec<ContactFrame>,
    com: Point3<f64>,
    vars: Vec<ContactVars>,
    variable: Vec<Wrench>,
    sense: Sense,
    normal_coeff: f64,
    variable_coeffs: Vec<f64>,
    length_scale: f64,
    fixed: Wrench,
    /// Primal variables (contact variables, then the variable-wrench weights).
    n: usize,
    /// The dual's objective: `[W-bar (torque scaled); tau_N per capped contact]`.
    q_dual: Vec<f64>,
    /// The dual's right-hand side: the primal objective, row by row.
    b_dual: Vec<f64>,
    /// Row of the dual's constraint whose multiplier is primal variable k, and the
    /// factor that turns the multiplier into the variable.
    x_of_z: Vec<(usize, f64)>,
    /// Where every row of the dual is a half-space (no cone contact) and the settings
    /// allow it: the transposed dual matrix, column-major (`n_dual` rows, a column per
    /// dual row), which is the primal (P) in standard form for [`simplex::solve`]: the
    /// rows of the capped contacts' `u_i >= 0` are the slacks of their caps.
    dense: Option<Vec<f64>>,
    /// The dual's matrix and cones, for clarabel.
    a_dual: CscMatrix<f64>,
    cones: Vec<SupportedConeT<f64>>,
    settings: LpSettings,
    /// clarabel, built on first need (most problems never need it).
    solver: Clarabel,
}

/// The clarabel solver of an [`AssembledLp`], built on first use.
enum Clarabel {
    /// Not needed yet.
    Unbuilt,
    /// Built, with the current data.
    Ready(Box<DefaultSolver<f64>>),
    /// Could not be set up (or updated).
    Failed,
}

impl std::fmt::Debug for AssembledLp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AssembledLp")
            .field("contacts", &self.frames.len())
            .field("variables", &self.n)
            .field("dual_rows", &self.b_dual.len())
            .field("fixed", &self.fixed)
            .finish_non_exhaustive()
    }
}

impl AssembledLp {
    fn new(lp: &GraspLp, settings: &LpSettings) -> Self {
        let vars: Vec<ContactVars> = lp
            .frames
            .iter()
            .map(|f| {
                if f.mu < MU_FRICTIONLESS {
                    ContactVars::Frictionless
                } else {
                    match lp.model {
                        FrictionModel::Pyramid8 => ContactVars::Pyramid,
                        FrictionModel::Cone => ContactVars::Cone,
                    }
                }
            })
            .collect();
        let length_scale = lp
            .frames
            .iter()
            .map(|f| (f.point - lp.com).norm())
            .fold(0.0, f64::max)
            .max(1e-9);
        let sign = match lp.objective.sense {
            Sense::Minimize => 1.0,
            Sense::Maximize => -1.0,
        };
        let capped = lp.normal_cap.is_some();
        let n_caps = if capped { lp.frames.len() } else { 0 };

        // Dual variables: y (6, the equilibrium rows), then u_i >= 0 (one per capped
        // contact). Rows, all of the form a^T (y, u) <= b (nonnegative slack) except the
        // cones: one per primal variable with a sign (edge weights, frictionless normal
        // forces, w_l), u_i >= 0, then one SOC(3) per cone contact.
        let mut rows_i = Vec::new();
        let mut cols_j = Vec::new();
        let mut vals = Vec::new();
        let mut b = Vec::new();
        let mut x_of_z = Vec::new();
        let push_wrench = |rows_i: &mut Vec<usize>,
                           cols_j: &mut Vec<usize>,
                           vals: &mut Vec<f64>,
                           r: usize,
                           w: &Wrench,
                           scale: f64| {
            for (c, &x) in w.iter().enumerate() {
                if x != 0.0 {
                    rows_i.push(r);
                    cols_j.push(c);
                    vals.push(x * scale);
                }
            }
        };
        let normal_q = sign * lp.objective.normal_force;
        let mut row = 0;
        for (i, (f, v)) in lp.frames.iter().zip(&vars).enumerate() {
            let at = |force: Vector3<f64>| wrench_at(&f.point, &force, &lp.com, length_scale);
            let mut nonneg = |column: Wrench, cap: bool| {
                push_wrench(&mut rows_i, &mut cols_j, &mut vals, row, &column, 1.0);
                if cap && capped {
                    rows_i.push(row);
                    cols_j.push(6 + i);
                    vals.push(-1.0);
                }
                b.push(normal_q);
                x_of_z.push((row, 1.0));
                row += 1;
            };
            match v {
                ContactVars::Frictionless => nonneg(at(f.normal), true),
                ContactVars::Pyramid => {
                    for j in 0..PYRAMID_EDGES {
                        nonneg(at(f.edge_force(j)), true);
                    }
                }
                // Placeholders: the cone rows go after every nonnegative row.
                ContactVars::Cone => x_of_z.extend([(usize::MAX, 0.0); 3]),
            }
        }
        let scaled_variable: Vec<Wrench> = lp
            .variable
            .iter()
            .map(|w| scale_torque(w, length_scale))
            .collect();
        for (w, coeff) in scaled_variable.iter().zip(&lp.objective.variable) {
            push_wrench(&mut rows_i, &mut cols_j, &mut vals, row, w, 1.0);
            b.push(sign * coeff);
            x_of_z.push((row, 1.0));
            row += 1;
        }
        // u_i >= 0.
        for i in 0..n_caps {
            rows_i.push(row);
            cols_j.push(6 + i);
            vals.push(-1.0);
            b.push(0.0);
            row += 1;
        }
        let mut cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(row)];
        // Cone contacts: (q_i - M_i^T y + N_i^T u) in the dual cone of
        // {(f_n, f_u, f_v): |(f_u, f_v)| <= mu f_n}, i.e. D (.) in SOC(3), D = diag(1/mu, 1, 1).
        let mut col = 0;
        for (i, (f, v)) in lp.frames.iter().zip(&vars).enumerate() {
            if *v == ContactVars::Cone {
                let at = |force: Vector3<f64>| wrench_at(&f.point, &force, &lp.com, length_scale);
                let d0 = 1.0 / f.mu;
                push_wrench(&mut rows_i, &mut cols_j, &mut vals, row, &at(f.normal), d0);
                if capped {
                    rows_i.push(row);
                    cols_j.push(6 + i);
                    vals.push(-d0);
                }
                push_wrench(&mut rows_i, &mut cols_j, &mut vals, row + 1, &at(f.u), 1.0);
                push_wrench(&mut rows_i, &mut cols_j, &mut vals, row + 2, &at(f.v), 1.0);
                b.extend([d0 * normal_q, 0.0, 0.0]);
                if let Some(slots) = x_of_z.get_mut(col..col + 3) {
                    slots.copy_from_slice(&[(row, d0), (row + 1, 1.0), (row + 2, 1.0)]);
                }
                row += 3;
                cones.push(SecondOrderConeT(3));
            }
            col += v.count();
        }
        let n = x_of_z.len();
        let m = row;
        let n_dual = 6 + n_caps;

        let fixed = lp.fixed;
        let mut q_dual = vec![lp.normal_cap.unwrap_or(0.0); n_dual];
        for (qk, w) in q_dual
            .iter_mut()
            .zip(scale_torque(&fixed, length_scale).iter())
        {
            *qk = *w;
        }

        let a_dual = csc_of_row_ordered(m, n_dual, &rows_i, &cols_j, &vals);
        let half_spaces = vars.iter().all(|v| *v != ContactVars::Cone);
        let dense = (settings.method == LpMethod::Auto && half_spaces && n > 0).then(|| {
            let mut d = vec![0.0; m * n_dual];
            for ((&r, &c), &v) in rows_i.iter().zip(&cols_j).zip(&vals) {
                if let Some(slot) = d.get_mut(r * n_dual + c) {
                    *slot = v;
                }
            }
            d
        });

        Self {
            frames: lp.frames.clone(),
            com: lp.com,
            vars,
            variable: lp.variable.clone(),
            sense: lp.objective.sense,
            normal_coeff: lp.objective.normal_force,
            variable_coeffs: lp.objective.variable.clone(),
            length_scale,
            fixed,
            n,
            q_dual,
            b_dual: b,
            x_of_z,
            dense,
            a_dual,
            cones,
            settings: *settings,
            solver: Clarabel::Unbuilt,
        }
    }

    /// clarabel with the current data, built on first need; `None` if it cannot be.
    fn clarabel(&mut self) -> Option<&mut DefaultSolver<f64>> {
        if matches!(self.solver, Clarabel::Unbuilt) {
            let n_dual = self.q_dual.len();
            let p = CscMatrix::<f64>::zeros((n_dual, n_dual));
            self.solver = match DefaultSolver::new(
                &p,
                &self.q_dual,
                &self.a_dual,
                &self.b_dual,
                &self.cones,
                self.settings.clarabel(),
            ) {
                Ok(solver) => Clarabel::Ready(Box::new(solver)),
                Err(_) => Clarabel::Failed,
            };
        }
        match &mut self.solver {
            Clarabel::Ready(solver) => Some(solver),
            _ => None,
        }
    }

    /// Replaces the sum of the fixed external wrenches (N; N m about the centre of mass).
    pub fn set_fixed_wrench(&mut self, w: Wrench) -> Result<(), LpError> {
        finite_wrench(&w, "fixed wrench")?;
        self.fixed = w;
        let scaled = scale_torque(&w, self.length_scale);
        for (qk, x) in self.q_dual.iter_mut().zip(scaled.iter()) {
            *qk = *x;
        }
        if let Clarabel::Ready(solver) = &mut self.solver
            && solver.update_q(&self.q_dual).is_err()
        {
            // Cannot happen with presolve off; a solver we cannot update is not reused.
            self.solver = Clarabel::Failed;
        }
        Ok(())
    }

    /// Solves for the current fixed wrench. Never panics; bounded by the settings' limits.
    pub fn solve(&mut self) -> LpOutcome {
        if self.n == 0 {
            // Nothing can act on the object: feasible only when nothing needs balancing.
            return if self.fixed.norm() == 0.0 {
                LpOutcome {
                    value: 0.0,
                    status: LpStatus::Solved,
                    iterations: 0,
                    solver: LpSolver::None,
                    contact_forces: Vec::new(),
                    variable: Vec::new(),
                }
            } else {
                LpOutcome::infeasible(self.sense, 0)
            };
        }
        let mut pivots = 0;
        if let Some(dense) = &self.dense {
            let rhs: Vec<f64> = self.q_dual.iter().map(|q| -q).collect();
            match simplex::solve(dense, rhs.len(), &rhs, &self.b_dual) {
                simplex::Answer::Optimal { x: z, pivots: p } => {
                    let x = self.x_of_z(&z);
                    let out = self.outcome_from(&x, LpStatus::Solved, p);
                    if out.status == LpStatus::Solved {
                        return LpOutcome {
                            solver: LpSolver::Simplex,
                            ..out
                        };
                    }
                    pivots = p;
                }
                simplex::Answer::Infeasible { pivots: p } => {
                    return LpOutcome {
                        solver: LpSolver::Simplex,
                        ..LpOutcome::infeasible(self.sense, p)
                    };
                }
                simplex::Answer::Uncertified { pivots: p } => pivots = p,
            }
        }
        let out = self.solve_by_clarabel(pivots);
        LpOutcome {
            solver: if out.status == LpStatus::SolverFailed {
                LpSolver::None
            } else {
                LpSolver::Clarabel
            },
            ..out
        }
    }

    /// clarabel's answer, after `pivots` simplex pivots that decided nothing.
    fn solve_by_clarabel(&mut self, pivots: u32) -> LpOutcome {
        let Some(solver) = self.clarabel() else {
            return LpOutcome::undecided(LpStatus::SolverFailed, pivots);
        };
        solver.solve();
        let status = solver.solution.status;
        let iterations = pivots + solver.solution.iterations;
        match status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            // The dual is unbounded: the grasp LP is infeasible.
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                return LpOutcome::infeasible(self.sense, iterations);
            }
            // The dual is infeasible: the grasp LP is unbounded or infeasible.
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return self.unbounded_or_infeasible(iterations);
            }
            SolverStatus::MaxIterations => {
                return LpOutcome::undecided(LpStatus::MaxIterations, iterations);
            }
            SolverStatus::MaxTime => return LpOutcome::undecided(LpStatus::MaxTime, iterations),
            SolverStatus::InsufficientProgress => {
                return LpOutcome::undecided(LpStatus::InsufficientProgress, iterations);
            }
            SolverStatus::NumericalError => {
                return LpOutcome::undecided(LpStatus::NumericalError, iterations);
            }
            SolverStatus::Unsolved | SolverStatus::CallbackTerminated => {
                return LpOutcome::undecided(LpStatus::SolverFailed, iterations);
            }
        }
        let z = solver.solution.z.clone();
        let x = self.x_of_z(&z);
        let solved = if status == SolverStatus::Solved {
            LpStatus::Solved
        } else {
            LpStatus::AlmostSolved
        };
        self.outcome_from(&x, solved, iterations)
    }

    /// The primal variables from the dual's multipliers `z`.
    fn x_of_z(&self, z: &[f64]) -> Vec<f64> {
        self.x_of_z
            .iter()
            .map(|&(r, s)| z.get(r).copied().unwrap_or(f64::NAN) * s)
            .collect()
    }

    /// The dual was infeasible, so the grasp LP is unbounded if it is feasible at all.
    /// Its feasibility is the boundedness of the same dual with a zero primal
    /// objective (always feasible: y = 0, u = 0), solved on the same matrices.
    fn unbounded_or_infeasible(&mut self, iterations: u32) -> LpOutcome {
        let b_dual = self.b_dual.clone();
        let Some(solver) = self.clarabel() else {
            return LpOutcome::undecided(LpStatus::SolverFailed, iterations);
        };
        let zeros = vec![0.0; b_dual.len()];
        if solver.update_b(&zeros).is_err() {
            return LpOutcome::undecided(LpStatus::SolverFailed, iterations);
        }
        solver.solve();
        let status = solver.solution.status;
        let iterations = iterations + solver.solution.iterations;
        let restored = solver.update_b(&b_dual).is_ok();
        if !restored {
            self.solver = Clarabel::Failed;
        }
        match status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                LpOutcome::unbounded(self.sense, iterations)
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                LpOutcome::infeasible(self.sense, iterations)
            }
            SolverStatus::MaxIterations => {
                LpOutcome::undecided(LpStatus::MaxIterations, iterations)
            }
            SolverStatus::MaxTime => LpOutcome::undecided(LpStatus::MaxTime, iterations),
            SolverStatus::InsufficientProgress => {
                LpOutcome::undecided(LpStatus::InsufficientProgress, iterations)
            }
            SolverStatus::NumericalError => {
                LpOutcome::undecided(LpStatus::NumericalError, iterations)
            }
            _ => LpOutcome::undecided(LpStatus::SolverFailed, iterations),
        }
    }

    /// Reads forces and the objective off `x` and checks the equilibrium in our units.
    fn outcome_from(&self, x: &[f64], status: LpStatus, iterations: u32) -> LpOutcome {
        let mut forces = Vec::with_capacity(self.frames.len());
        let mut normal_sum = 0.0;
        let mut col = 0;
        for (f, v) in self.frames.iter().zip(&self.vars) {
            let xs = x.get(col..col + v.count()).unwrap_or(&[]);
            let get = |k: usize| xs.get(k).copied().unwrap_or(0.0);
            let (force, normal) = match v {
                ContactVars::Frictionless => (f.normal * get(0), get(0)),
                ContactVars::Pyramid => {
                    let force = (0..PYRAMID_EDGES)
                        .map(|j| f.edge_force(j) * get(j))
                        .sum::<Vector3<f64>>();
                    (force, xs.iter().sum())
                }
                ContactVars::Cone => (f.normal * get(0) + f.u * get(1) + f.v * get(2), get(0)),
            };
            normal_sum += normal;
            forces.push(force);
            col += v.count();
        }
        let w: Vec<f64> = x.get(col..).unwrap_or(&[]).to_vec();
        let value = self.normal_coeff * normal_sum
            + self
                .variable_coeffs
                .iter()
                .zip(&w)
                .map(|(c, wl)| c * wl)
                .sum::<f64>();

        // Own check of the equilibrium (conventions: "always check feasibility of x").
        let mut residual = scale_torque(&self.fixed, self.length_scale);
        let mut size = residual.norm();
        for (f, force) in self.frames.iter().zip(&forces) {
            let r = wrench_at(&f.point, force, &self.com, self.length_scale);
            size = size.max(r.norm());
            residual += r;
        }
        for (wr, wl) in self.variable.iter().zip(&w) {
            let r = scale_torque(wr, self.length_scale) * *wl;
            size = size.max(r.norm());
            residual += r;
        }
        if !value.is_finite() || residual.norm() > EQUILIBRIUM_TOL * size.max(1.0) {
            return LpOutcome::undecided(LpStatus::NumericalError, iterations);
        }
        LpOutcome {
            value,
            status,
            iterations,
            solver: LpSolver::None,
            contact_forces: forces,
            variable: w,
        }
    }
}

/// The CSC matrix of triplets given in non-decreasing row order, each (row, column)
/// once: a counting sort by column keeps every column's rows sorted, without the
/// general sort of `CscMatrix::new_from_triplets` (a tenth of the set-up time here).
fn csc_of_row_ordered(
    m: usize,
    n: usize,
    rows: &[usize],
    cols: &[usize],
    vals: &[f64],
) -> CscMatrix<f64> {
    let mut colptr = vec![0usize; n + 1];
    for &c in cols {
        if let Some(p) = colptr.get_mut(c + 1) {
            *p += 1;
        }
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    let mut next = colptr.clone();
    let mut rowval = vec![0usize; vals.len()];
    let mut nzval = vec![0.0; vals.len()];
    for ((&r, &c), &v) in rows.iter().zip(cols).zip(vals) {
        if let Some(slot) = next.get_mut(c) {
            if let (Some(rv), Some(nv)) = (rowval.get_mut(*slot), nzval.get_mut(*slot)) {
                *rv = r;
                *nv = v;
            }
            *slot += 1;
        }
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

fn scale_torque(w: &Wrench, length: f64) -> Wrench {
    let mut out = *w;
    for k in 3..6 {
        if let Some(t) = out.get_mut(k) {
            *t /= length;
        }
    }
    out
}

/// A use location: a surface point and its outward unit normal, object frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UseLocation {
    /// The use point P_u (m).
    pub point: Point3<f64>,
    /// Outward surface normal at P_u (normalised on use); the thesis' `n_Pu`.
    pub normal_out: Vector3<f64>,
}

impl UseLocation {
    fn unit_normal(&self) -> Result<Vector3<f64>, LpError> {
        if !self.point.coords.iter().all(|c| c.is_finite())
            || !self.normal_out.iter().all(|c| c.is_finite())
        {
            return Err(LpError::NonFinite("use location"));
        }
        let len = self.normal_out.norm();
        if !len.is_finite() || len <= 1e-12 {
            return Err(LpError::ZeroDirection("use normal"));
        }
        Ok(self.normal_out / len)
    }

    /// The thesis' `W_1` of E_i and U_tau: a unit force `-n_u` at P_u, about `com`.
    fn reaction_wrench(&self, com: &Point3<f64>) -> Result<Wrench, LpError> {
        let n = self.unit_normal()?;
        Ok(wrench_at(&self.point, &(-n), com, 1.0))
    }
}

/// The six gravity directions of E_h, in order: +x, -x, +y, -y, +z, -z (object frame).
pub const GRAVITY_DIRECTIONS: [[f64; 3]; 6] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
];

/// E_h (thesis eq. 5.5): for each gravity direction g of [`GRAVITY_DIRECTIONS`], the
/// least sum of normal forces that balances a unit force g through the centre of mass
/// (`W-bar_1 = [g; 0]`, v = 0, tau_N = inf). Dimensionless (normal force per unit weight);
/// +inf where infeasible. The six problems share one assembled matrix.
pub fn e_h(
    contacts: &[ContactPoint],
    com: Point3<f64>,
    model: FrictionModel,
    settings: &LpSettings,
) -> Result<[LpOutcome; 6], LpError> {
    let mut lp = GraspLp::new(contacts, com, model)?.assemble(settings)?;
    let mut out: [LpOutcome; 6] =
        std::array::from_fn(|_| LpOutcome::undecided(LpStatus::SolverFailed, 0));
    for (slot, g) in out.iter_mut().zip(GRAVITY_DIRECTIONS) {
        lp.set_fixed_wrench(force_wrench(&Vector3::from(g)))?;
        *slot = lp.solve();
    }
    Ok(out)
}

/// E_i (thesis eq. 5.4): the least sum of normal forces that balances the inertial
/// torque `I alpha_impact z_g` (`W-bar_1 = [0; I alpha z_g]`; a couple, so the same about
/// every point) with a free reaction `w_1 >= 0` along `-n_u` at the use point
/// (`W_1 = [-n_u; -(P_u - com) x n_u]`), tau_N = inf. In N; +inf where infeasible.
///
/// `inertia_kg_m2` is I, the object's moment of inertia about the wrist axis (the
/// approach axis through the palm origin, thesis 5.3.3.1); `approach` is z_g.
pub fn e_i(
    contacts: &[ContactPoint],
    com: Point3<f64>,
    use_location: &UseLocation,
    approach: &Vector3<f64>,
    inertia_kg_m2: f64,
    physics: &Physics,
    settings: &LpSettings,
) -> Result<LpOutcome, LpError> {
    if !approach.iter().all(|c| c.is_finite()) {
        return Err(LpError::NonFinite("approach axis"));
    }
    let len = approach.norm();
    if !len.is_finite() || len <= 1e-12 {
        return Err(LpError::ZeroDirection("approach axis"));
    }
    let torque = approach / len * (inertia_kg_m2 * physics.alpha_impact_rad_s2);
    if !torque.iter().all(|c| c.is_finite()) {
        return Err(LpError::NonFinite("inertial torque"));
    }
    GraspLp::new(contacts, com, physics.friction_model)?
        .fixed_wrench(torque_wrench(&torque))?
        .variable_wrench(use_location.reaction_wrench(&com)?)?
        .objective(Objective {
            sense: Sense::Minimize,
            normal_force: 1.0,
            variable: vec![0.0],
        })?
        .solve(settings)
}

/// U_tau (thesis eq. 5.6): the largest force `w_1` the grasp can press on the use
/// point along its normal (a reaction `-n_u w_1` at P_u) while holding the object's
/// weight `M g n_u` (gravity along the outward use normal), every normal force capped at
/// `tau_N = f_max`. In N. Where even the weight cannot be held the LP is infeasible: the
/// value is then 0 (issue 4) and the status says `Infeasible`.
pub fn u_tau(
    contacts: &[ContactPoint],
    com: Point3<f64>,
    use_location: &UseLocation,
    mass_kg: f64,
    physics: &Physics,
    settings: &LpSettings,
) -> Result<LpOutcome, LpError> {
    let n = use_location.unit_normal()?;
    let weight = n * (mass_kg * physics.gravity_m_s2);
    if !weight.iter().all(|c| c.is_finite()) {
        return Err(LpError::NonFinite("weight"));
    }
    let mut out = GraspLp::new(contacts, com, physics.friction_model)?
        .fixed_wrench(force_wrench(&weight))?
        .variable_wrench(use_location.reaction_wrench(&com)?)?
        .normal_cap(physics.f_max_n)?
        .objective(Objective::max_variable(0, 1))?
        .solve(settings)?;
    if out.status == LpStatus::Infeasible {
        out.value = 0.0;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn contact(p: [f64; 3], n: [f64; 3], mu: f64) -> ContactPoint {
        ContactPoint {
            point: Point3::from(p),
            normal_in: Vector3::from(n),
            mu,
        }
    }

    /// Two contacts squeezing a box along x at x = +-a.
    fn squeeze(a: f64, mu: f64) -> Vec<ContactPoint> {
        vec![
            contact([a, 0.0, 0.0], [-1.0, 0.0, 0.0], mu),
            contact([-a, 0.0, 0.0], [1.0, 0.0, 0.0], mu),
        ]
    }

    /// Three contacts at 0, 120, 240 degrees on a circle of radius r in the xy-plane.
    fn tripod(r: f64, mu: f64) -> Vec<ContactPoint> {
        (0..3)
            .map(|k| {
                let t = k as f64 * 2.0 * PI / 3.0;
                contact(
                    [r * t.cos(), r * t.sin(), 0.0],
                    [-t.cos(), -t.sin(), 0.0],
                    mu,
                )
            })
            .collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-6 * b.abs().max(1.0)
    }

    fn values(out: &[LpOutcome; 6]) -> Vec<f64> {
        out.iter().map(|o| o.value).collect()
    }

    #[test]
    fn e_h_of_a_two_finger_squeeze_matches_statics() {
        // Gravity along the squeeze: one finger pushes with the whole unit weight.
        // Gravity across it: each finger holds 1/2 by friction, n_i = 1 / (2 mu); the
        // +-y and +-z directions are edges of both pyramids, so the pyramid loses nothing.
        for model in [FrictionModel::Pyramid8, FrictionModel::Cone] {
            for mu in [0.2, 0.5, 1.0] {
                let out = e_h(
                    &squeeze(0.03, mu),
                    Point3::origin(),
                    model,
                    &LpSettings::default(),
                )
                .unwrap();
                let want = [1.0, 1.0, 1.0 / mu, 1.0 / mu, 1.0 / mu, 1.0 / mu];
                // A squeeze is degenerate (the torque rows about the squeeze axis are
                // empty): the simplex still certifies it.
                let solver = match model {
                    FrictionModel::Pyramid8 => LpSolver::Simplex,
                    FrictionModel::Cone => LpSolver::Clarabel,
                };
                for (o, w) in out.iter().zip(want) {
                    assert_eq!(o.status, LpStatus::Solved, "{model:?} mu {mu}");
                    assert_eq!(o.solver, solver, "{model:?} mu {mu}");
                    assert!(close(o.value, w), "{model:?} mu {mu}: {} vs {w}", o.value);
                }
            }
        }
    }

    #[test]
    fn pyramid_is_inscribed_between_its_edges() {
        // Gravity at 22.5 degrees from y in the y-z plane points at the middle of an
        // octagon side, where the pyramid holds only cos(22.5 deg) of the cone's force.
        let mu = 0.4;
        let t = PI / 8.0;
        let g = Vector3::new(0.0, t.cos(), t.sin());
        let solve = |model| {
            GraspLp::new(&squeeze(0.05, mu), Point3::origin(), model)
                .unwrap()
                .fixed_wrench(force_wrench(&g))
                .unwrap()
                .solve(&LpSettings::default())
                .unwrap()
        };
        let pyramid = solve(FrictionModel::Pyramid8);
        let cone = solve(FrictionModel::Cone);
        assert!(close(cone.value, 1.0 / mu), "{}", cone.value);
        assert!(
            close(pyramid.value, 1.0 / (mu * t.cos())),
            "{}",
            pyramid.value
        );
        // The optimal forces balance the load and respect each cone.
        let total: Vector3<f64> = pyramid.contact_forces.iter().sum();
        assert!((total + g).norm() < 1e-7);
        for f in &cone.contact_forces {
            let n = f.x.abs();
            let tang = (f.y * f.y + f.z * f.z).sqrt();
            assert!(tang <= mu * n * (1.0 + 1e-6) + 1e-9);
        }
    }

    #[test]
    fn e_h_of_a_symmetric_three_finger_grasp() {
        // Gravity normal to the plane: sum_i mu n_i >= 1, so E_h = 1 / mu (z is a pyramid
        // edge for normals in the plane). Gravity +x: only the finger at 0 degrees can
        // push -x, one unit. Gravity -x: the fingers at 120 and 240 degrees each push
        // 1/2 + mu sqrt(3)/2 along +x per unit normal force, their friction torques cancel.
        for model in [FrictionModel::Pyramid8, FrictionModel::Cone] {
            let mu = 0.5;
            let out = e_h(
                &tripod(0.04, mu),
                Point3::origin(),
                model,
                &LpSettings::default(),
            )
            .unwrap();
            let v = values(&out);
            assert!(close(v[0], 1.0), "{model:?} {v:?}");
            assert!(
                close(v[1], 1.0 / (0.5 + mu * 3f64.sqrt() / 2.0)),
                "{model:?} {v:?}"
            );
            assert!(close(v[4], 1.0 / mu), "{model:?} {v:?}");
            assert!(close(v[5], 1.0 / mu), "{model:?} {v:?}");
            // +-y are mirror images of each other.
            assert!(close(v[2], v[3]), "{model:?} {v:?}");
        }
    }

    #[test]
    fn e_h_without_closure_is_infinite_not_a_panic() {
        let s = LpSettings::default();
        // No contacts at all.
        let out = e_h(&[], Point3::origin(), FrictionModel::Pyramid8, &s).unwrap();
        assert!(
            out.iter()
                .all(|o| o.value == f64::INFINITY && o.status == LpStatus::Infeasible)
        );
        // One finger under the centre of mass holds gravity -z only (thesis: inf elsewhere).
        let one = [contact([0.0, 0.0, -0.05], [0.0, 0.0, 1.0], 0.3)];
        for model in [FrictionModel::Pyramid8, FrictionModel::Cone] {
            let out = e_h(&one, Point3::origin(), model, &s).unwrap();
            let v = values(&out);
            assert!(
                v[..5].iter().all(|x| *x == f64::INFINITY),
                "{model:?} {v:?}"
            );
            assert!(close(v[5], 1.0), "{model:?} {v:?}");
            assert!(out[..5].iter().all(|o| o.status == LpStatus::Infeasible));
        }
        // All fingers on one side, frictionless: nothing can pull.
        let side: Vec<_> = (0..4)
            .map(|k| contact([0.01 * k as f64, 0.0, -0.05], [0.0, 0.0, 1.0], 0.0))
            .collect();
        let out = e_h(
            &side,
            Point3::new(0.015, 0.0, 0.0),
            FrictionModel::Pyramid8,
            &s,
        )
        .unwrap();
        assert!(out[4].value.is_infinite() && close(out[5].value, 1.0));
        // Coincident duplicate contacts behave as one.
        let dup = [one[0], one[0], one[0]];
        let out = e_h(&dup, Point3::origin(), FrictionModel::Pyramid8, &s).unwrap();
        assert!(close(out[5].value, 1.0) && out[0].value.is_infinite());
    }

    #[test]
    fn bad_inputs_are_errors() {
        let s = LpSettings::default();
        let nan = [contact([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], 0.2)];
        assert!(matches!(
            e_h(&nan, Point3::origin(), FrictionModel::Pyramid8, &s),
            Err(LpError::Wrench(WrenchError::NonFinite { index: 0 }))
        ));
        let ok = squeeze(0.03, 0.5);
        assert!(
            e_h(
                &ok,
                Point3::new(0.0, f64::NAN, 0.0),
                FrictionModel::Cone,
                &s
            )
            .is_err()
        );
        let lp = GraspLp::new(&ok, Point3::origin(), FrictionModel::Cone).unwrap();
        assert!(
            lp.clone()
                .fixed_wrench(Wrench::repeat(f64::INFINITY))
                .is_err()
        );
        assert!(lp.clone().normal_cap(-1.0).is_err());
        assert!(lp.clone().normal_cap(f64::NAN).is_err());
        assert_eq!(
            lp.objective(Objective::max_variable(0, 1))
                .unwrap()
                .solve(&s)
                .unwrap_err(),
            LpError::ObjectiveLength {
                expected: 0,
                got: 1
            }
        );
        let use_bad = UseLocation {
            point: Point3::origin(),
            normal_out: Vector3::zeros(),
        };
        let p = Physics::default();
        assert_eq!(
            u_tau(&ok, Point3::origin(), &use_bad, 0.1, &p, &s).unwrap_err(),
            LpError::ZeroDirection("use normal")
        );
        let use_ok = UseLocation {
            point: Point3::new(0.0, 0.0, 0.1),
            normal_out: Vector3::z(),
        };
        assert_eq!(
            e_i(
                &ok,
                Point3::origin(),
                &use_ok,
                &Vector3::zeros(),
                1e-3,
                &p,
                &s
            )
            .unwrap_err(),
            LpError::ZeroDirection("approach axis")
        );
    }

    #[test]
    fn e_i_uses_the_reaction_at_the_use_point_when_it_helps() {
        // Fingers squeeze at x = +-a; the use point is at height h on the wrist side with
        // outward normal -x, so the struck surface pushes +x there. A torque about -y is
        // then best taken by the reaction (lever h): E_i = tau / h. About +y the reaction
        // would push the wrong way and friction must do it: E_i = tau / (a mu).
        let (a, h, mu, inertia) = (0.03, 0.2, 0.5, 2e-3);
        let p = Physics::default();
        let tau = inertia * p.alpha_impact_rad_s2;
        let use_location = UseLocation {
            point: Point3::new(0.0, 0.0, h),
            normal_out: -Vector3::x(),
        };
        for model in [FrictionModel::Pyramid8, FrictionModel::Cone] {
            let p = Physics {
                friction_model: model,
                ..p
            };
            let s = LpSettings::default();
            let helped = e_i(
                &squeeze(a, mu),
                Point3::origin(),
                &use_location,
                &-Vector3::y(),
                inertia,
                &p,
                &s,
            )
            .unwrap();
            assert_eq!(helped.status, LpStatus::Solved);
            assert!(close(helped.value, tau / h), "{model:?} {}", helped.value);
            assert!(close(helped.variable[0], tau / h));
            let unhelped = e_i(
                &squeeze(a, mu),
                Point3::origin(),
                &use_location,
                &Vector3::y(),
                inertia,
                &p,
                &s,
            )
            .unwrap();
            assert!(
                close(unhelped.value, tau / (a * mu)),
                "{model:?} {}",
                unhelped.value
            );
            // Torque about the squeeze axis cannot be resisted by two point contacts
            // nor by a reaction force through that axis.
            let axis = e_i(
                &squeeze(a, mu),
                Point3::origin(),
                &use_location,
                &Vector3::x(),
                inertia,
                &p,
                &s,
            )
            .unwrap();
            assert_eq!(axis.status, LpStatus::Infeasible);
            assert_eq!(axis.value, f64::INFINITY);
        }
    }

    #[test]
    fn u_tau_of_a_squeeze_pressing_down() {
        // Edge down (outward normal -z), weight M g down: the reaction w at the edge plus
        // the friction of both fingers pushing down at most mu f_max each hold the weight:
        // w_max = M g + 2 mu f_max.
        let (mu, mass) = (0.5, 0.1);
        let use_location = UseLocation {
            point: Point3::new(0.0, 0.0, -0.08),
            normal_out: -Vector3::z(),
        };
        for model in [FrictionModel::Pyramid8, FrictionModel::Cone] {
            let p = Physics {
                friction_model: model,
                ..Physics::default()
            };
            let out = u_tau(
                &squeeze(0.03, mu),
                Point3::origin(),
                &use_location,
                mass,
                &p,
                &LpSettings::default(),
            )
            .unwrap();
            let want = mass * p.gravity_m_s2 + 2.0 * mu * p.f_max_n;
            assert_eq!(out.status, LpStatus::Solved);
            assert!(close(out.value, want), "{model:?} {} vs {want}", out.value);
        }
        // No contacts: the use point under the centre holds the weight alone (w = M g);
        // off-centre it cannot (infeasible: U_tau = 0 by issue 4's convention).
        let p = Physics::default();
        let s = LpSettings::default();
        let out = u_tau(&[], Point3::origin(), &use_location, mass, &p, &s).unwrap();
        assert!(close(out.value, mass * p.gravity_m_s2), "{}", out.value);
        let off = UseLocation {
            point: Point3::new(0.02, 0.0, -0.08),
            ..use_location
        };
        let out = u_tau(&[], Point3::origin(), &off, mass, &p, &s).unwrap();
        assert_eq!((out.value, out.status), (0.0, LpStatus::Infeasible));
    }

    #[test]
    fn limits_give_a_status_not_a_hang() {
        let s = LpSettings {
            max_iter: 1,
            ..LpSettings::default()
        };
        let out = e_h(
            &tripod(0.04, 0.5),
            Point3::origin(),
            FrictionModel::Cone,
            &s,
        )
        .unwrap();
        for o in &out {
            assert_eq!(o.status, LpStatus::MaxIterations);
            assert!(o.value.is_nan());
        }
    }

    #[test]
    fn reused_matrices_give_the_same_answer_as_fresh_ones() {
        let contacts = tripod(0.05, 0.3);
        let com = Point3::new(0.003, -0.002, 0.01);
        let s = LpSettings::default();
        let shared = e_h(&contacts, com, FrictionModel::Pyramid8, &s).unwrap();
        for (o, g) in shared.iter().zip(GRAVITY_DIRECTIONS) {
            let fresh = GraspLp::new(&contacts, com, FrictionModel::Pyramid8)
                .unwrap()
                .fixed_wrench(force_wrench(&Vector3::from(g)))
                .unwrap()
                .solve(&s)
                .unwrap();
            assert_eq!(o.status, fresh.status);
            if o.value.is_finite() {
                assert!(close(o.value, fresh.value));
            } else {
                assert_eq!(o.value, fresh.value);
            }
        }
    }

    fn arb_contacts() -> impl Strategy<Value = Vec<ContactPoint>> {
        let one = (
            -1.0f64..1.0,
            -1.0f64..1.0,
            -1.0f64..1.0,
            0.0f64..1.0,
            prop_oneof![Just(0.0), 0.0f64..1.2],
        )
            .prop_map(|(x, y, z, jitter, mu)| {
                let d = Vector3::new(x, y, z + 1e-3);
                let d = d / d.norm();
                let p = d * 0.05;
                // Normals roughly inward, jittered.
                let n = -d + Vector3::new(jitter * 0.3, -jitter * 0.2, jitter * 0.1);
                contact([p.x, p.y, p.z], [n.x, n.y, n.z], mu)
            });
        prop::collection::vec(one, 0..10)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn cone_never_needs_more_than_the_inscribed_pyramid(contacts in arb_contacts()) {
            let s = LpSettings::default();
            let com = Point3::new(0.001, 0.002, -0.001);
            let pyr = e_h(&contacts, com, FrictionModel::Pyramid8, &s).unwrap();
            let cone = e_h(&contacts, com, FrictionModel::Cone, &s).unwrap();
            // The pyramid contains the cone of friction mu cos(22.5 deg) (its incircle).
            let shrunk: Vec<_> = contacts
                .iter()
                .map(|c| ContactPoint { mu: c.mu * (PI / 8.0).cos(), ..*c })
                .collect();
            let inner = e_h(&shrunk, com, FrictionModel::Cone, &s).unwrap();
            for ((p, c), i) in pyr.iter().zip(&cone).zip(&inner) {
                prop_assert!(p.status.is_decided() || !p.value.is_finite());
                if p.status.is_solved() && c.status.is_solved() {
                    // Pyramid inscribed: every pyramid-feasible force is cone-feasible.
                    prop_assert!(c.value <= p.value * (1.0 + 1e-5) + 1e-7, "{} > {}", c.value, p.value);
                }
                if i.status.is_solved() {
                    prop_assert!(p.status.is_solved());
                    prop_assert!(p.value <= i.value * (1.0 + 1e-5) + 1e-7, "{} > {}", p.value, i.value);
                }
                if p.status.is_solved() {
                    prop_assert!(c.status.is_solved() || !c.status.is_decided());
                }
            }
        }

        #[test]
        fn the_simplex_and_clarabel_agree(contacts in arb_contacts(), dup in 0usize..3) {
            // Duplicated contacts make the optimum degenerate (ties between equal columns).
            let mut contacts = contacts;
            if let Some(first) = contacts.first().copied() {
                for _ in 0..dup {
                    contacts.push(first);
                }
            }
            let com = Point3::new(0.001, 0.002, -0.001);
            let p = Physics::default();
            let use_location = UseLocation { point: Point3::new(0.01, 0.0, -0.05), normal_out: Vector3::new(0.2, 0.0, -1.0) };
            let solve = |method| {
                let s = LpSettings { method, ..LpSettings::default() };
                let mut out = e_h(&contacts, com, FrictionModel::Pyramid8, &s).unwrap().to_vec();
                out.push(e_i(&contacts, com, &use_location, &Vector3::z(), 1e-3, &p, &s).unwrap());
                out.push(u_tau(&contacts, com, &use_location, 0.2, &p, &s).unwrap());
                out
            };
            let auto = solve(LpMethod::Auto);
            let clarabel = solve(LpMethod::Clarabel);
            for (k, (a, c)) in auto.iter().zip(&clarabel).enumerate() {
                prop_assert_ne!(c.solver, LpSolver::Simplex);
                if a.solver == LpSolver::Simplex {
                    prop_assert!(a.status == LpStatus::Solved || a.status == LpStatus::Infeasible);
                }
                if a.status.is_decided() && c.status.is_decided() {
                    prop_assert_eq!(a.status.is_solved(), c.status.is_solved(), "LP {}: {:?} vs {:?}", k, a, c);
                    if a.status.is_solved() {
                        let tol = 1e-6 * (1.0 + a.value.abs());
                        prop_assert!((a.value - c.value).abs() <= tol, "LP {}: {} vs {}", k, a.value, c.value);
                    } else {
                        prop_assert_eq!(a.value, c.value);
                    }
                }
            }
        }

        #[test]
        fn degenerate_inputs_never_panic(contacts in arb_contacts(), dup in 0usize..3, g in 0usize..6) {
            let mut contacts = contacts;
            if let Some(first) = contacts.first().copied() {
                for _ in 0..dup {
                    contacts.push(first);
                }
            }
            let s = LpSettings::default();
            let p = Physics::default();
            let use_location = UseLocation { point: Point3::new(0.0, 0.0, -0.06), normal_out: -Vector3::z() };
            for model in [FrictionModel::Pyramid8, FrictionModel::Cone] {
                let p = Physics { friction_model: model, ..p };
                let out = e_h(&contacts, Point3::origin(), model, &s).unwrap();
                let o = &out[g];
                prop_assert!(o.value.is_nan() != o.status.is_decided());
                if o.status.is_solved() { prop_assert!(o.value >= -1e-9); }
                let ei = e_i(&contacts, Point3::origin(), &use_location, &Vector3::z(), 1e-3, &p, &s).unwrap();
                prop_assert!(ei.value.is_nan() != ei.status.is_decided());
                let ut = u_tau(&contacts, Point3::origin(), &use_location, 0.2, &p, &s).unwrap();
                prop_assert!(ut.value.is_nan() != ut.status.is_decided());
                if ut.status.is_solved() {
                    // The reaction alone can hold the weight through the centre.
                    prop_assert!(ut.value >= 0.2 * p.gravity_m_s2 * (1.0 - 1e-6));
                }
            }
        }
    }
}

//! The per-sample evaluation of the data loop (thesis 5.3.4): one pregrasp simulated to
//! its contacts and scored, then, for viable grasps only, K use locations scored.
//!
//! Order of work, cheapest decisive step first (thesis 5.3.4, "evaluating robustness as
//! early as possible"):
//! 1. the grasp policy gives the contacts ([`crate::grasp`]);
//! 2. epsilon and force closure ([`crate::metrics::epsilon`]; its own closure LP skips
//!    the hull for most random grasps);
//! 3. E_h\[6\] only when the grasp is force closure: the thesis evaluates the LP metrics of
//!    stable grasps, and the viable test (eq. 6.1, eps > 0.15 and sum E_h < 250) needs
//!    E_h only where eps > 0.15 > 0 holds anyway. A grasp whose E_h was skipped records
//!    `None`; its metric vector reads E_h = +inf (pick -inf, not viable);
//! 4. I about the wrist axis (the approach axis through the final palm origin, thesis
//!    5.3.3.1) for every grasp: it is a few flops;
//! 5. use records (E_i, U_tau, delta, U_g and every task in every mode) only for viable
//!    grasps, K of them, drawn from the sample's stream.
//!
//! **Stream layout** of [`Evaluator::evaluate_sample`] (part of the data-format contract,
//! see [`crate::stream`]): `next_f64` values 0..6 are the pregrasp's hypercube point
//! (the configured parameterisation), then use location `k` (0-based) reads values
//! `6 + 2k` and `6 + 2k + 1`: `(s0, s1)` of the uniform surface map or `(u, v)` of the
//! direction map DM. Use values are read only for viable grasps, so the first six values
//! always make the same pregrasp; a DM ray that misses the surface gives no use record
//! but still consumes its two values.
//!
//! Everything is a pure function of the inputs: the same evaluator and stream give
//! bit-identical records.

use nalgebra::{Point3, Vector3};

use crate::curvature::{CurvatureError, VertexTriangles, local_geometry, patch_geometry};
use crate::grasp::{Contact, GraspError, GraspObject, GraspSim, GraspStatus};
use crate::lp::{LpError, LpSettings, LpStatus, Physics, UseLocation, e_h, e_i, u_tau};
use crate::mass::{DEFAULT_DENSITY_KG_M3, MassError, MassProperties, mass_properties};
use crate::mesh::Mesh;
use crate::metrics::momentum_discharge;
use crate::metrics::{Epsilon, EpsilonStatus, HullMode, MetricVector, epsilon, rotational_inertia};
use crate::sample::{
    Parameterisation, Pose, Pregrasp, PregraspMapper, SampleError, SurfacePoint, SurfaceSampler,
    UseMapper,
};
use crate::stream::{Stream, object_id};
use crate::task::{TaskSet, ThresholdMode, viable};
use crate::wrench::{ContactPoint, WrenchError};

/// How use locations are drawn (thesis 5.3.1.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UseMapping {
    /// Uniform on the surface (area-weighted triangle, sqrt barycentric map).
    #[default]
    Uniform,
    /// The direction mapping DM: the farthest surface point along a uniform direction
    /// from the centre of mass.
    Direction,
}

/// Settings of the per-sample evaluation (recorded with the data).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvalConfig {
    /// Object density (kg/m^3) for mass, I and U_tau's weight.
    pub density_kg_m3: f64,
    /// Physical parameters of the LP metrics.
    pub physics: Physics,
    /// Solver limits of every LP.
    pub lp: LpSettings,
    /// When the wrench hull (and so its volume) is built.
    pub hull_mode: HullMode,
    /// The pregrasp parameterisation of [`Evaluator::evaluate_sample`].
    pub param: Parameterisation,
    /// How use locations are drawn.
    pub use_mapping: UseMapping,
    /// K: use locations per viable grasp.
    pub uses_per_grasp: usize,
    /// U_g's neighbourhood: the surface within this radius of the use point (m,
    /// [`crate::curvature::patch_geometry`]), or with 0 the thesis' one-ring of the use
    /// triangle ([`crate::curvature::local_geometry`]), which reads the mesh's resolution.
    #[serde(default = "default_u_g_radius")]
    pub u_g_radius_m: f64,
}

/// U_g's default patch radius, 2 mm (see [`crate::task`] for how it was chosen).
pub const DEFAULT_U_G_RADIUS_M: f64 = 2e-3;

fn default_u_g_radius() -> f64 {
    DEFAULT_U_G_RADIUS_M
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            density_kg_m3: DEFAULT_DENSITY_KG_M3,
            physics: Physics::default(),
            lp: LpSettings::default(),
            hull_mode: HullMode::default(),
            param: Parameterisation::Unbiased,
            use_mapping: UseMapping::Uniform,
            uses_per_grasp: 8,
            u_g_radius_m: DEFAULT_U_G_RADIUS_M,
        }
    }
}

/// A failure to set up or run an evaluation (bad input, never a metric value).
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Mass properties could not be computed.
    #[error("mass properties: {0}")]
    Mass(#[from] MassError),
    /// The samplers could not be built.
    #[error("sampling: {0}")]
    Sample(#[from] SampleError),
    /// The grasp policy failed (bad pregrasp or mesh).
    #[error("grasp: {0}")]
    Grasp(#[from] GraspError),
    /// A contact could not give a wrench.
    #[error("contacts: {0}")]
    Wrench(#[from] WrenchError),
    /// An LP could not be built.
    #[error("LP: {0}")]
    Lp(#[from] LpError),
    /// The use location's geometry could not be read.
    #[error("use geometry: {0}")]
    Curvature(#[from] CurvatureError),
}

/// The six E_h values with their LP statuses.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HoldEffort {
    /// E_h for gravity +x, -x, +y, -y, +z, -z (dimensionless; +inf where infeasible).
    pub values: [f64; 6],
    /// How each LP ended.
    pub status: [LpStatus; 6],
}

/// The use-independent record of one grasp (DESIGN.md "grasp record").
#[derive(Debug, Clone, PartialEq)]
pub struct GraspRecord {
    /// The pregrasp the policy started from.
    pub pregrasp: Pregrasp,
    /// How the policy ended.
    pub status: GraspStatus,
    /// The final DoF values.
    pub dofs: Vec<f64>,
    /// The final palm pose (object frame).
    pub palm_pose: Pose,
    /// The hand-object contacts.
    pub contacts: Vec<Contact>,
    /// epsilon, its torque normaliser and the hull volume.
    pub epsilon: Epsilon,
    /// Whether epsilon found force closure.
    pub force_closure: bool,
    /// E_h\[6\], computed only for force-closure grasps.
    pub e_h: Option<HoldEffort>,
    /// Rotational inertia about the wrist axis, I (kg m^2).
    pub inertia: f64,
    /// The viable test (thesis eq. 6.1).
    pub viable: bool,
}

impl GraspRecord {
    /// The six E_h values; +inf where they were not computed.
    pub fn e_h_values(&self) -> [f64; 6] {
        self.e_h.map_or([f64::INFINITY; 6], |e| e.values)
    }

    /// The approach direction z_g of the final palm pose.
    pub fn approach(&self) -> Vector3<f64> {
        self.palm_pose.approach()
    }

    /// The grasp's part of the metric vector (use metrics NaN).
    pub fn metrics(&self) -> MetricVector {
        MetricVector {
            eps: self.epsilon.value,
            inertia: self.inertia,
            e_i: f64::NAN,
            e_h: self.e_h_values(),
            delta: f64::NAN,
            u_tau: f64::NAN,
            u_g: f64::NAN,
        }
    }
}

/// The use-dependent record of one (grasp, use location) (DESIGN.md "use record").
#[derive(Debug, Clone, PartialEq)]
pub struct UseRecord {
    /// Which of the grasp's K use locations this is (0-based).
    pub index: usize,
    /// The use point P_u (object frame, m).
    pub point: Point3<f64>,
    /// Its triangle in the evaluator's mesh.
    pub triangle: usize,
    /// Unit outward normal n_u of that triangle.
    pub normal_out: Vector3<f64>,
    /// E_i (N; +inf where infeasible).
    pub e_i: f64,
    /// How E_i's LP ended.
    pub e_i_status: LpStatus,
    /// U_tau (N; 0 where infeasible).
    pub u_tau: f64,
    /// How U_tau's LP ended.
    pub u_tau_status: LpStatus,
    /// Momentum discharge efficiency delta in [0, 1].
    pub delta: f64,
    /// Use local geometry U_g (1/m^2; NaN where the neighbourhood is degenerate).
    pub u_g: f64,
    /// Every task in every mode, in [`TaskSet::scores`] order (task-major).
    pub scores: Vec<f64>,
}

impl UseRecord {
    /// The full metric vector of this use location on `grasp`.
    pub fn metrics(&self, grasp: &GraspRecord) -> MetricVector {
        MetricVector {
            e_i: self.e_i,
            delta: self.delta,
            u_tau: self.u_tau,
            u_g: self.u_g,
            ..grasp.metrics()
        }
    }

    /// The score of `task` in `mode`, looked up in the task set the record was made with.
    pub fn score(&self, tasks: &TaskSet, task: &str, mode: ThresholdMode) -> Option<f64> {
        let modes = tasks.modes();
        let t = tasks.tasks().iter().position(|t| t.name == task)?;
        let m = modes.iter().position(|(m, _)| *m == mode)?;
        self.scores.get(t * modes.len() + m).copied()
    }
}

/// One sample: a grasp and, when viable, its use records.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRecord {
    /// The sample index within the object's stream.
    pub index: u64,
    /// The grasp.
    pub grasp: GraspRecord,
    /// Its use records (empty unless the grasp is viable).
    pub uses: Vec<UseRecord>,
}

/// Wall-clock seconds spent in each stage of the evaluation, summed over samples
/// (for benchmarks; the records never depend on it).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct StageTimes {
    /// The grasp policy (approach and close, contacts).
    pub simulate_s: f64,
    /// epsilon of grasps found not force closure (only the closure LP ran).
    pub force_closure_s: f64,
    /// epsilon of force-closure grasps (closure LP plus the hull).
    pub epsilon_s: f64,
    /// The six E_h LPs.
    pub e_h_s: f64,
    /// Use locations: E_i, U_tau, delta, U_g and the task scores.
    pub uses_s: f64,
}

impl StageTimes {
    /// Adds `other` stage by stage.
    pub fn add(&mut self, other: &Self) {
        self.simulate_s += other.simulate_s;
        self.force_closure_s += other.force_closure_s;
        self.epsilon_s += other.epsilon_s;
        self.e_h_s += other.e_h_s;
        self.uses_s += other.uses_s;
    }
}

/// Seconds since `t`, and `t` moved to now.
fn lap(t: &mut std::time::Instant) -> f64 {
    let now = std::time::Instant::now();
    let s = now.duration_since(*t).as_secs_f64();
    *t = now;
    s
}

/// Everything one object's evaluations share, built once per object.
pub struct Evaluator {
    mesh: Mesh,
    mass: MassProperties,
    adjacency: VertexTriangles,
    uses: UseMapper,
    pregrasps: PregraspMapper,
    sim: GraspSim,
    object: GraspObject,
    tasks: TaskSet,
    config: EvalConfig,
    object_id: u64,
}

impl std::fmt::Debug for Evaluator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Evaluator")
            .field("object", &self.mesh.name)
            .field("triangles", &self.mesh.tri.triangles.len())
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

/// The contacts as the wrench and LP code takes them.
pub fn contact_points(contacts: &[Contact]) -> Vec<ContactPoint> {
    contacts
        .iter()
        .map(|c| ContactPoint {
            point: c.point,
            normal_in: c.normal.into_inner(),
            mu: c.mu,
        })
        .collect()
}

impl Evaluator {
    /// Prepares `mesh` (metres, repaired) for evaluation with the grasp policy `sim`.
    ///
    /// The object id of the streams is [`object_id`] of `mesh.name`.
    pub fn new(
        mesh: Mesh,
        sim: GraspSim,
        config: EvalConfig,
        tasks: TaskSet,
    ) -> Result<Self, EvalError> {
        if !(config.u_g_radius_m.is_finite() && config.u_g_radius_m >= 0.0) {
            return Err(CurvatureError::BadRadius(config.u_g_radius_m).into());
        }
        let mass = mass_properties(&mesh, config.density_kg_m3)?;
        let com = mass.center_of_mass;
        let sampler = SurfaceSampler::new(&mesh.tri)?;
        let uses = UseMapper::new(sampler.clone(), com)?;
        let pregrasps = PregraspMapper::from_sampler(sampler, com, mass.max_radius_m)?;
        let adjacency = VertexTriangles::new(&mesh.tri);
        let object = GraspObject::new(&mesh.tri)?;
        let object_id = object_id(&mesh.name);
        Ok(Self {
            mesh,
            mass,
            adjacency,
            uses,
            pregrasps,
            sim,
            object,
            tasks,
            config,
            object_id,
        })
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The mass properties.
    pub fn mass(&self) -> &MassProperties {
        &self.mass
    }

    /// The pregrasp mapper.
    pub fn pregrasp_mapper(&self) -> &PregraspMapper {
        &self.pregrasps
    }

    /// The use mapper.
    pub fn use_mapper(&self) -> &UseMapper {
        &self.uses
    }

    /// The task set use records are scored with.
    pub fn tasks(&self) -> &TaskSet {
        &self.tasks
    }

    /// The configuration.
    pub fn config(&self) -> &EvalConfig {
        &self.config
    }

    /// The stream object id ([`object_id`] of the mesh name).
    pub fn object_id(&self) -> u64 {
        self.object_id
    }

    /// Simulates `pregrasp` and computes its use-independent metrics (steps 1-4 above).
    pub fn evaluate_grasp(&self, pregrasp: &Pregrasp) -> Result<GraspRecord, EvalError> {
        self.evaluate_grasp_timed(pregrasp, &mut StageTimes::default())
    }

    /// [`Evaluator::evaluate_grasp`], adding the time of each stage to `times`.
    pub fn evaluate_grasp_timed(
        &self,
        pregrasp: &Pregrasp,
        times: &mut StageTimes,
    ) -> Result<GraspRecord, EvalError> {
        let mut t = std::time::Instant::now();
        let outcome = self.sim.simulate(&self.object, pregrasp)?;
        times.simulate_s += lap(&mut t);
        let com = self.mass.center_of_mass;
        let points = contact_points(&outcome.contacts);
        let eps = epsilon(
            &points,
            &com,
            self.mass.max_radius_m,
            self.config.hull_mode,
            &self.config.lp,
        )?;
        let force_closure = eps.status == EpsilonStatus::ForceClosure;
        if force_closure {
            times.epsilon_s += lap(&mut t);
        } else {
            times.force_closure_s += lap(&mut t);
        }
        let e_h = if force_closure {
            let out = e_h(
                &points,
                com,
                self.config.physics.friction_model,
                &self.config.lp,
            )?;
            Some(HoldEffort {
                values: std::array::from_fn(|k| out[k].value),
                status: std::array::from_fn(|k| out[k].status),
            })
        } else {
            None
        };
        times.e_h_s += lap(&mut t);
        let palm = outcome.palm_pose;
        // thesis 5.3.3.1: the wrist axis is the approach axis through the palm origin.
        let inertia = rotational_inertia(
            &self.mass.inertia_kg_m2,
            self.mass.mass_kg,
            &com,
            &palm.position,
            &palm.approach(),
        );
        let mut record = GraspRecord {
            pregrasp: *pregrasp,
            status: outcome.status,
            dofs: outcome.dofs,
            palm_pose: palm,
            contacts: outcome.contacts,
            epsilon: eps,
            force_closure,
            e_h,
            inertia,
            viable: false,
        };
        record.viable = viable(&record.metrics());
        Ok(record)
    }

    /// The use metrics and task scores of `grasp` at the surface point `at`; `index` is
    /// stored in the record.
    pub fn evaluate_use(
        &self,
        grasp: &GraspRecord,
        at: &SurfacePoint,
        index: usize,
    ) -> Result<UseRecord, EvalError> {
        let com = self.mass.center_of_mass;
        let points = contact_points(&grasp.contacts);
        let location = UseLocation {
            point: at.point,
            normal_out: at.normal,
        };
        let approach = grasp.approach();
        let physics = &self.config.physics;
        let ei = e_i(
            &points,
            com,
            &location,
            &approach,
            grasp.inertia,
            physics,
            &self.config.lp,
        )?;
        let ut = u_tau(
            &points,
            com,
            &location,
            self.mass.mass_kg,
            physics,
            &self.config.lp,
        )?;
        let delta = momentum_discharge(&com, &at.point, &at.normal, &approach);
        let (tri, adj) = (&self.mesh.tri, &self.adjacency);
        let geometry = if self.config.u_g_radius_m > 0.0 {
            let r = self.config.u_g_radius_m;
            patch_geometry(tri, adj, at.triangle, &at.point, &at.normal, r)
        } else {
            local_geometry(tri, adj, at.triangle, &at.point, &at.normal)
        };
        let u_g = match geometry {
            Ok(g) => g.u_g,
            // A neighbourhood that fixes no quadric has no defined U_g: cut reads NaN as -inf.
            Err(CurvatureError::Degenerate { .. } | CurvatureError::NonFiniteResult) => f64::NAN,
            Err(e) => return Err(e.into()),
        };
        let mut record = UseRecord {
            index,
            point: at.point,
            triangle: at.triangle,
            normal_out: at.normal,
            e_i: ei.value,
            e_i_status: ei.status,
            u_tau: ut.value,
            u_tau_status: ut.status,
            delta,
            u_g,
            scores: Vec::new(),
        };
        let m = record.metrics(grasp);
        record.scores = self.tasks.scores(&m).map(|s| s.value).collect();
        Ok(record)
    }

    /// The use location of the two stream values `(a, b)` under the configured mapping.
    pub fn use_location(&self, a: f64, b: f64) -> Option<SurfacePoint> {
        match self.config.use_mapping {
            UseMapping::Uniform => Some(self.uses.uniform(a, b)),
            UseMapping::Direction => self.uses.direction(a, b),
        }
    }

    /// One sample from `stream` (layout in the module docs): the grasp and, when viable,
    /// its K use records.
    pub fn evaluate_stream(&self, stream: &mut Stream) -> Result<SampleRecord, EvalError> {
        self.evaluate_stream_timed(stream, &mut StageTimes::default())
    }

    /// [`Evaluator::evaluate_stream`], adding the time of each stage to `times`.
    pub fn evaluate_stream_timed(
        &self,
        stream: &mut Stream,
        times: &mut StageTimes,
    ) -> Result<SampleRecord, EvalError> {
        let x = stream.unit_point::<6>();
        let pregrasp = self.pregrasps.map(self.config.param, &x);
        let grasp = self.evaluate_grasp_timed(&pregrasp, times)?;
        let mut uses = Vec::new();
        let mut t = std::time::Instant::now();
        if grasp.viable {
            for k in 0..self.config.uses_per_grasp {
                let [a, b] = stream.unit_point::<2>();
                if let Some(at) = self.use_location(a, b) {
                    uses.push(self.evaluate_use(&grasp, &at, k)?);
                }
            }
            times.uses_s += lap(&mut t);
        }
        Ok(SampleRecord {
            index: stream.sample_index(),
            grasp,
            uses,
        })
    }

    /// Sample `index` of this object in the run seeded `run_seed`
    /// (stream `(run_seed, object_id, index)`).
    pub fn evaluate_sample(&self, run_seed: u64, index: u64) -> Result<SampleRecord, EvalError> {
        self.evaluate_sample_timed(run_seed, index, &mut StageTimes::default())
    }

    /// [`Evaluator::evaluate_sample`], adding the time of each stage to `times`.
    pub fn evaluate_sample_timed(
        &self,
        run_seed: u64,
        index: u64,
        times: &mut StageTimes,
    ) -> Result<SampleRecord, EvalError> {
        let mut stream = Stream::new(run_seed, self.object_id, index);
        self.evaluate_stream_timed(&mut stream, times)
    }

    /// The point of `[0, 1]^6` sample `index` maps to its pregrasp (stream layout above).
    pub fn sample_point(&self, run_seed: u64, index: u64) -> [f64; 6] {
        Stream::new(run_seed, self.object_id, index).unit_point::<6>()
    }

    /// Uses `material` as the object's material in the friction table (default plastic).
    pub fn with_object_material(mut self, material: &str) -> Self {
        self.object = self.object.with_material(material);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::GraspConfig;
    use crate::hand::Hand;

    fn evaluator_with(name: &str, config: EvalConfig, grasp: GraspConfig) -> Evaluator {
        let tri = crate::objects::build(name).unwrap();
        let mesh = Mesh::from_trimesh(name, tri).unwrap();
        let sim = GraspSim::new(Hand::builtin("barrett").unwrap(), grasp).unwrap();
        Evaluator::new(mesh, sim, config, TaskSet::default()).unwrap()
    }

    fn evaluator(name: &str, config: EvalConfig) -> Evaluator {
        evaluator_with(name, config, GraspConfig::default())
    }

    /// The first `want` viable samples of `ev` among indices `0..limit`, with the number
    /// of samples looked at.
    fn viable_samples(ev: &Evaluator, want: usize, limit: u64) -> (Vec<SampleRecord>, u64) {
        let mut out = Vec::new();
        let mut seen = 0;
        for i in 0..limit {
            seen += 1;
            let s = ev.evaluate_sample(11, i).unwrap();
            if s.grasp.viable {
                out.push(s);
                if out.len() == want {
                    break;
                }
            }
        }
        (out, seen)
    }

    #[test]
    fn contact_points_keep_point_normal_and_friction() {
        let c = Contact {
            point: Point3::new(0.1, 0.2, 0.3),
            hand_point: Point3::new(0.1, 0.2, 0.31),
            normal: nalgebra::Unit::new_normalize(Vector3::new(0.0, 0.0, -2.0)),
            link: 3,
            triangle: 7,
            separation: 1e-4,
            mu: 0.2,
        };
        let p = contact_points(&[c]);
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].point, c.point);
        assert_eq!(p[0].normal_in, Vector3::new(0.0, 0.0, -1.0));
        assert_eq!(p[0].mu, 0.2);
    }

    #[test]
    fn samples_follow_the_early_robustness_rules() {
        let ev = evaluator("chess_pawn", EvalConfig::default());
        let k = ev.config().uses_per_grasp;
        let mut closure = 0;
        for i in 0..40 {
            let s = ev.evaluate_sample(11, i).unwrap();
            let g = &s.grasp;
            assert_eq!(s.index, i);
            assert_eq!(g.e_h.is_some(), g.force_closure, "sample {i}");
            assert_eq!(g.force_closure, g.epsilon.value > 0.0, "sample {i}");
            if g.force_closure {
                closure += 1;
            } else {
                assert!(!g.viable && s.uses.is_empty(), "sample {i}");
                assert_eq!(g.epsilon.value, -1.0);
            }
            if g.status != GraspStatus::Ok {
                assert!(g.contacts.is_empty() && !g.force_closure);
            }
            assert_eq!(s.uses.len(), if g.viable { k } else { 0 }, "sample {i}");
            // I is at least the inertia about the parallel axis through the centre of mass.
            let d = g.approach().normalize();
            let i_com = d.dot(&(ev.mass().inertia_kg_m2 * d));
            assert!(g.inertia >= i_com * (1.0 - 1e-12) && g.inertia.is_finite());
        }
        assert!(closure > 0, "no force-closure grasp among 40 samples");
    }

    #[test]
    fn viable_grasps_get_consistent_use_records() {
        // The Barrett's rubber links (mu = 1 on plastic) make about half the mug's grasps
        // viable.
        let ev = evaluator("mug", EvalConfig::default());
        let (found, seen) = viable_samples(&ev, 2, 300);
        assert!(!found.is_empty(), "no viable grasp in {seen} samples");
        let com = ev.mass().center_of_mass;
        for s in &found {
            let g = &s.grasp;
            assert!(g.epsilon.value > 0.15 && g.metrics().e_h_sum() < 250.0);
            let points = contact_points(&g.contacts);
            let direct = e_h(&points, com, Default::default(), &LpSettings::default()).unwrap();
            for (a, b) in g.e_h_values().iter().zip(&direct) {
                assert_eq!(*a, b.value);
            }
            for (k, u) in s.uses.iter().enumerate() {
                assert_eq!(u.index, k);
                assert!((0.0..=1.0).contains(&u.delta));
                assert!(
                    u.e_i.is_finite() && u.e_i > 0.0,
                    "force closure: E_i is finite"
                );
                assert!(u.u_tau >= 0.0);
                let m = u.metrics(g);
                let want: Vec<f64> = ev.tasks().scores(&m).map(|t| t.value).collect();
                assert_eq!(u.scores, want);
                let pick = u.score(ev.tasks(), "pick", ThresholdMode::Default).unwrap();
                assert_eq!(pick, -m.e_h_sum());
                // The use point lies on its triangle's plane with the triangle's normal.
                let n = ev.mesh().tri.area_normal(u.triangle).normalize();
                assert!((n - u.normal_out).norm() < 1e-9);
                let [a, _, _] = ev.mesh().tri.corners(u.triangle);
                assert!((u.point - a).dot(&n).abs() < 1e-9);
            }
            // Re-evaluation gives the same record, bit for bit.
            assert_eq!(&ev.evaluate_sample(11, s.index).unwrap(), s);
        }
    }

    #[test]
    fn different_samples_and_seeds_differ() {
        let ev = evaluator("mug", EvalConfig::default());
        let a = ev.evaluate_sample(1, 0).unwrap();
        let b = ev.evaluate_sample(1, 1).unwrap();
        let c = ev.evaluate_sample(2, 0).unwrap();
        assert_ne!(a.grasp.pregrasp, b.grasp.pregrasp);
        assert_ne!(a.grasp.pregrasp, c.grasp.pregrasp);
        assert_eq!(ev.evaluate_sample(1, 0).unwrap(), a);
    }

    #[test]
    fn direction_mapping_gives_surface_points_of_the_mesh() {
        let config = EvalConfig {
            use_mapping: UseMapping::Direction,
            ..EvalConfig::default()
        };
        let ev = evaluator("chess_pawn", config);
        let hit = ev.use_location(0.3, 0.7).unwrap();
        let n = ev.mesh().tri.area_normal(hit.triangle).normalize();
        assert!((n - hit.normal).norm() < 1e-9);
        let com = ev.mass().center_of_mass;
        assert!(
            (hit.point - com)
                .normalize()
                .dot(&crate::sample::sphere_direction(0.3, 0.7))
                > 1.0 - 1e-9
        );
    }
}

/// The independent check on real grasps: contact sets of built-in objects grasped by the
/// Barrett, compared with scipy (qhull + HiGHS) by `tests/scipy_check.py` (the input
/// format of `metrics::scipy_check`). Runs when `TGRASP_PYTHON` names a Python with
/// numpy and scipy.
#[cfg(test)]
mod scipy_real_grasps {
    use super::*;
    use crate::grasp::GraspConfig;
    use crate::hand::Hand;
    use crate::metrics::epsilon_of_wrenches;
    use crate::metrics::scipy_check::{number, paired_lps, same, same_epsilon, same_lp, tally, v3};
    use crate::wrench::{ContactFrame, FrictionModel, edge_wrenches};
    use serde_json::{Value, json};

    const OBJECTS: [&str; 5] = ["chess_pawn", "mug", "hammer", "kitchen_knife", "wine_glass"];

    #[test]
    fn scipy_agrees_on_real_grasps() {
        let Some(python) = std::env::var_os("TGRASP_PYTHON") else {
            println!(
                "skipped: set TGRASP_PYTHON to a Python with numpy and scipy to run the scipy check"
            );
            return;
        };
        let per_object: usize = std::env::var("TGRASP_SCIPY_GRASPS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(20);
        let physics = Physics::default();
        let settings = LpSettings::default();
        let mut cases = Vec::new();
        let mut ours = Vec::new();
        for name in OBJECTS {
            let mesh = Mesh::from_trimesh(name, crate::objects::build(name).unwrap()).unwrap();
            let sim =
                GraspSim::new(Hand::builtin("barrett").unwrap(), GraspConfig::default()).unwrap();
            let ev = Evaluator::new(mesh, sim, EvalConfig::default(), TaskSet::default()).unwrap();
            let com = ev.mass().center_of_mass;
            let r_max = ev.mass().max_radius_m;
            let mut taken = 0;
            for i in 0..(40 * per_object as u64) {
                if taken == per_object {
                    break;
                }
                let mut stream = Stream::new(5, ev.object_id(), i);
                let x = stream.unit_point::<6>();
                let g = ev
                    .evaluate_grasp(&ev.pregrasp_mapper().unbiased(&x))
                    .unwrap();
                if g.contacts.len() < 2 {
                    continue;
                }
                taken += 1;
                let [a, b] = stream.unit_point::<2>();
                let at = ev.use_location(a, b).unwrap();
                let points = contact_points(&g.contacts);
                let w = edge_wrenches(&points, &com, r_max).unwrap();
                let frames: Vec<ContactFrame> = points
                    .iter()
                    .enumerate()
                    .map(|(k, c)| ContactFrame::new(c, k).unwrap())
                    .collect();
                let location = UseLocation {
                    point: at.point,
                    normal_out: at.normal,
                };
                let approach = g.approach();
                cases.push(json!({
                    "contacts": frames.iter().map(|f| json!({
                        "p": [f.point.x, f.point.y, f.point.z],
                        "n": v3(&f.normal), "u": v3(&f.u), "v": v3(&f.v), "mu": f.mu,
                    })).collect::<Vec<_>>(),
                    "com": [com.x, com.y, com.z],
                    "edges": w.wrenches.iter().map(|x| x.iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
                    "use_point": [at.point.x, at.point.y, at.point.z],
                    "use_normal": v3(&at.normal),
                    "approach": v3(&approach),
                    "inertia": g.inertia,
                    "mass": ev.mass().mass_kg,
                }));
                let eps = epsilon_of_wrenches(&w, HullMode::Always, &settings);
                let eh = e_h(&points, com, FrictionModel::Pyramid8, &settings).unwrap();
                let ei = e_i(
                    &points, com, &location, &approach, g.inertia, &physics, &settings,
                )
                .unwrap();
                let ut = u_tau(
                    &points,
                    com,
                    &location,
                    ev.mass().mass_kg,
                    &physics,
                    &settings,
                )
                .unwrap();
                ours.push((name, i, points.len(), eps, eh, ei, ut));
            }
            assert_eq!(taken, per_object, "{name}: too few grasps with 2 contacts");
        }
        let input = json!({
            "physics": {"g": physics.gravity_m_s2, "f_max": physics.f_max_n, "alpha": physics.alpha_impact_rad_s2},
            "cases": cases,
        });
        let path = std::env::temp_dir().join(format!(
            "tgrasp-scipy-real-{}-{:?}.json",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::write(&path, serde_json::to_vec(&input).unwrap()).unwrap();
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scipy_check.py");
        let run = std::process::Command::new(python)
            .arg(script)
            .arg(&path)
            .output()
            .unwrap();
        let _ = std::fs::remove_file(&path);
        assert!(
            run.status.success(),
            "scipy_check.py failed: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let out: Value = serde_json::from_slice(&run.stdout).unwrap();
        let results = out["results"].as_array().unwrap();
        assert_eq!(results.len(), ours.len());
        let mut failures = Vec::new();
        let (mut closure, mut lp_solved, mut lp_infeasible) = (0, 0, 0);
        // LPs HiGHS itself gave up on (its status 4, numerical difficulties) cannot be
        // compared; they are counted and must stay rare.
        let mut scipy_failed = Vec::new();
        for (r, (name, i, nc, eps, eh, ei, ut)) in results.iter().zip(&ours) {
            let tag = format!("{name} sample {i} ({nc} contacts)");
            let their_eps = number(&r["eps"]);
            if eps.value > 0.0 {
                closure += 1;
            }
            if !same_epsilon(eps.value, their_eps) {
                failures.push(format!(
                    "{tag}: epsilon ours {} scipy {their_eps}",
                    eps.value
                ));
            }
            let vol = eps.volume.unwrap_or(f64::NAN);
            let their_vol = number(&r["volume"]);
            if !same(vol, their_vol, 1e-12) {
                failures.push(format!("{tag}: volume ours {vol} scipy {their_vol}"));
            }
            assert_eq!(r["e_h"].as_array().map(Vec::len), Some(6));
            for (what, o, t) in paired_lps(eh, ei, ut, r) {
                tally(o.status, &mut lp_solved, &mut lp_infeasible);
                if t[1].as_str().is_some_and(|st| st.starts_with("failed")) {
                    scipy_failed.push(format!(
                        "{tag}: {what}: ours {} {:?}, scipy {}",
                        o.value, o.status, t[1]
                    ));
                    continue;
                }
                if let Err(e) = same_lp(o, t) {
                    failures.push(format!("{tag}: {what}: {e}"));
                }
            }
        }
        println!(
            "scipy real-grasp check: {} grasps, {closure} force closure, {lp_solved} LPs solved, {lp_infeasible} infeasible, {} mismatches, {} not solved by HiGHS: {:?}",
            ours.len(),
            failures.len(),
            scipy_failed.len(),
            scipy_failed
        );
        assert!(
            scipy_failed.len() * 100 <= ours.len() * 8,
            "HiGHS failed on over 1% of the LPs"
        );
        assert!(
            failures.is_empty(),
            "{} mismatches:\n{}",
            failures.len(),
            failures.join("\n")
        );
        assert!(closure > 0 && closure < ours.len());
        assert!(lp_solved > 0 && lp_infeasible > 0);
    }
}

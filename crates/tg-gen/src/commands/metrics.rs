//! `tg-gen metrics`: every grasp metric, use metric and task score of one grasp.
//!
//! Two inputs:
//! - **grasp mode** (`--object`): a hypercube point is mapped to a pregrasp, the grasp
//!   policy closes the hand and [`tg_core::evaluate::Evaluator`] scores the grasp
//!   exactly as the data loop does (so E_h is computed only for force-closure grasps,
//!   thesis 5.3.4), and, with `--use-x` or `--use-dir`, one use location;
//! - **contacts mode** (`--contacts FILE.json`): contacts given directly ([`ContactsFile`],
//!   format in [`LONG_ABOUT`]) are scored with [`tg_core::metrics`], [`tg_core::lp`] and
//!   [`tg_core::task`] directly; here all six E_h LPs are always solved.
//!
//! Grasp mode's JSON holds `contacts_input`, its grasp as a contacts file: fed back to
//! contacts mode it gives the same numbers for a force-closure grasp (up to an ulp of
//! the inputs: serde_json, without its `float_roundtrip` feature, may read a 17-digit
//! decimal one ulp off).

use std::path::Path;

use anyhow::{Context as _, anyhow, bail};
use serde::{Deserialize, Serialize};
use tg_core::evaluate::{EvalConfig, Evaluator, GraspRecord, HoldEffort, UseMapping, UseRecord};
use tg_core::grasp::{GraspConfig, GraspSim};
use tg_core::lp::{LpSettings, LpStatus, Physics, UseLocation, e_h, e_i, u_tau};
use tg_core::metrics::{
    Epsilon, EpsilonStatus, HullMode, MetricVector, epsilon, momentum_discharge, rotational_inertia,
};
use tg_core::task::{TaskConfig, TaskSet, viable};
use tg_core::wrench::{ContactPoint, FrictionModel};

use super::grasp::{load_object, parse_param, unit_numbers};
use super::hand::load_hand;
use crate::cli::MetricsArgs;

/// The long help of `tg-gen metrics`, with the contacts file format.
pub const LONG_ABOUT: &str = "\
Print every metric of one grasp: epsilon (with its status, hull volume and torque \
normaliser), force closure, E_h for the six gravity directions with each LP's status, \
the rotational inertia I about the wrist axis and the viable test (eps > 0.15 and \
sum E_h < 250); with a use location also E_i and U_tau with their statuses, delta, U_g \
and every task (pick, cut, beat and the user tasks of --tasks) in every threshold mode.

Grasp mode: --object maps --x through --param to a pregrasp, runs the grasp policy \
with --hand and scores it as the data loop does (E_h only for force-closure grasps: \
otherwise `e_h` is null and the metric vector reads E_h = inf). --use-x s0,s1 takes the \
use location uniformly on the surface, --use-dir u,v by the direction mapping DM. The \
JSON's `contacts_input` is the grasp as a contacts file.

Contacts mode: --contacts FILE.json evaluates contacts given directly (all six E_h \
LPs solved even without force closure). Object frame, SI units (m, kg, N):

  {
    \"contacts\": [                          one object per contact (may be empty)
      {\"point\": [x, y, z],                 on the object surface
       \"normal_in\": [x, y, z],             into the object, any non-zero length
       \"mu\": 0.5}                          static friction, >= 0
    ],
    \"center_of_mass\": [x, y, z],           torques are taken about it
    \"max_radius_m\": 0.1,                   > 0: epsilon's torque normaliser
    \"mass_kg\": 0.2,                        >= 0 (U_tau's weight)
    \"inertia_kg_m2\": 0.002,                I about the wrist axis, >= 0, or instead:
    \"inertia_tensor_kg_m2\": [[..], [..], [..]],  symmetric, about the centre of mass,
    \"palm_origin\": [x, y, z],              with the tensor: I = d^T T d + m |r_perp|^2
    \"approach\": [x, y, z],                 z_g, the wrist axis direction (non-zero)
    \"use\": {\"point\": [x, y, z],            the use point P_u
            \"normal_out\": [x, y, z],       its outward normal n_u (non-zero)
            \"u_g_per_m2\": 60.0},           U_g, optional (absent: NaN, cut is -inf)
    \"physics\": {\"gravity_m_s2\": 9.81, \"f_max_n\": 15.0,
                \"alpha_impact_rad_s2\": 1000.0, \"friction_model\": \"pyramid8\"}
  }

Only contacts, center_of_mass and max_radius_m are required. `use` needs mass_kg, \
approach and an inertia; inertia_tensor_kg_m2 needs mass_kg, approach and palm_origin. \
physics and each of its fields are optional (the defaults shown; friction_model \
\"pyramid8\" or \"cone\" applies to the LP metrics, epsilon always uses the 8-edge \
pyramid). Unknown fields are errors.

Numbers in the output JSON are JSON numbers when finite and the strings \"inf\", \
\"-inf\", \"nan\" otherwise (infeasible LPs: E = inf; infeasible tasks: -inf).";

// ---------------------------------------------------------------------------
// The contacts file
// ---------------------------------------------------------------------------

/// A contacts file of `tg-gen metrics --contacts` (the format in [`LONG_ABOUT`]): object
/// frame, metres, kilograms, newtons; torques about `center_of_mass`.
///
/// Every field's value is checked as it is read, so a bad value is reported with its
/// field name and serde_json's line and column; the rules between fields are checked by
/// `ContactsFile::validate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactsFile {
    /// The contacts (may be empty).
    pub contacts: Vec<ContactIn>,
    /// The centre of mass (m).
    #[serde(deserialize_with = "field::center_of_mass")]
    pub center_of_mass: [f64; 3],
    /// Epsilon's torque normaliser, the object's max radius (m, > 0).
    #[serde(deserialize_with = "field::max_radius_m")]
    pub max_radius_m: f64,
    /// The object's mass (kg, >= 0); needed with `use` and `inertia_tensor_kg_m2`.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::mass_kg"
    )]
    pub mass_kg: Option<f64>,
    /// I, the rotational inertia about the wrist axis (kg m^2, >= 0).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::inertia_kg_m2"
    )]
    pub inertia_kg_m2: Option<f64>,
    /// Or: the inertia tensor about the centre of mass (kg m^2, symmetric), rows.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::inertia_tensor_kg_m2"
    )]
    pub inertia_tensor_kg_m2: Option<[[f64; 3]; 3]>,
    /// The palm origin, a point of the wrist axis (m); only with the tensor.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::palm_origin"
    )]
    pub palm_origin: Option<[f64; 3]>,
    /// The approach direction z_g, the wrist axis (non-zero).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::approach"
    )]
    pub approach: Option<[f64; 3]>,
    /// The use location.
    #[serde(default, rename = "use", skip_serializing_if = "Option::is_none")]
    pub use_location: Option<UseIn>,
    /// Overrides of the physical parameters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<PhysicsIn>,
}

/// One contact of a [`ContactsFile`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactIn {
    /// The contact point (m).
    #[serde(deserialize_with = "field::point")]
    pub point: [f64; 3],
    /// The contact normal into the object (non-zero; normalised on use).
    #[serde(deserialize_with = "field::normal_in")]
    pub normal_in: [f64; 3],
    /// The static friction coefficient (>= 0).
    #[serde(deserialize_with = "field::mu")]
    pub mu: f64,
}

/// The use location of a [`ContactsFile`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UseIn {
    /// The use point P_u (m).
    #[serde(deserialize_with = "field::point")]
    pub point: [f64; 3],
    /// Its outward normal n_u (non-zero; normalised on use).
    #[serde(deserialize_with = "field::normal_out")]
    pub normal_out: [f64; 3],
    /// U_g (1/m^2); absent: unknown (NaN).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::u_g_per_m2"
    )]
    pub u_g_per_m2: Option<f64>,
}

/// Physical parameters of a [`ContactsFile`], each defaulting to [`Physics::default`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsIn {
    /// Gravitational acceleration (m/s^2, >= 0).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::gravity_m_s2"
    )]
    pub gravity_m_s2: Option<f64>,
    /// U_tau's per-contact normal force cap (N, >= 0).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::f_max_n"
    )]
    pub f_max_n: Option<f64>,
    /// Angular deceleration at impact (rad/s^2, >= 0).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::alpha_impact_rad_s2"
    )]
    pub alpha_impact_rad_s2: Option<f64>,
    /// Friction cone of the LP metrics: `pyramid8` or `cone`.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "field::friction_model"
    )]
    pub friction_model: Option<FrictionModel>,
}

impl PhysicsIn {
    /// The file's physics: every field given, as a contacts file writes them.
    fn from_physics(p: &Physics) -> Self {
        Self {
            gravity_m_s2: Some(p.gravity_m_s2),
            f_max_n: Some(p.f_max_n),
            alpha_impact_rad_s2: Some(p.alpha_impact_rad_s2),
            friction_model: Some(p.friction_model),
        }
    }

    /// The parameters with the defaults filled in.
    fn physics(&self) -> Physics {
        let d = Physics::default();
        Physics {
            gravity_m_s2: self.gravity_m_s2.unwrap_or(d.gravity_m_s2),
            f_max_n: self.f_max_n.unwrap_or(d.f_max_n),
            alpha_impact_rad_s2: self.alpha_impact_rad_s2.unwrap_or(d.alpha_impact_rad_s2),
            friction_model: self.friction_model.unwrap_or(d.friction_model),
        }
    }
}

/// Per-field readers: each names its field in every error (serde_json adds the line and
/// column) and checks the value.
mod field {
    use serde::de::{Deserialize, DeserializeOwned, Deserializer, Error as _};
    use tg_core::wrench::FrictionModel;

    /// Reads a value of `field` through a JSON value (so that the message carries one
    /// position, the one serde_json adds after the value) and checks it.
    fn checked<'de, D, T>(
        d: D,
        field: &str,
        check: impl FnOnce(&T) -> Result<(), String>,
    ) -> Result<T, D::Error>
    where
        D: Deserializer<'de>,
        T: DeserializeOwned,
    {
        let value = serde_json::Value::deserialize(d)?;
        let v: T = serde_json::from_value(value)
            .map_err(|e| D::Error::custom(format!("field `{field}`: {e}")))?;
        check(&v).map_err(|m| D::Error::custom(format!("field `{field}`: {m}")))?;
        Ok(v)
    }

    fn any<T>(_: &T) -> Result<(), String> {
        Ok(())
    }

    fn non_negative(x: &f64) -> Result<(), String> {
        if x.is_finite() && *x >= 0.0 {
            Ok(())
        } else {
            Err(format!("{x} is not a finite number >= 0"))
        }
    }

    fn positive(x: &f64) -> Result<(), String> {
        if x.is_finite() && *x > 0.0 {
            Ok(())
        } else {
            Err(format!("{x} is not a finite number > 0"))
        }
    }

    fn direction(v: &[f64; 3]) -> Result<(), String> {
        let len = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        // The LP and wrench code treat lengths up to 1e-12 as zero.
        if len.is_finite() && len > 1e-12 {
            Ok(())
        } else {
            Err(format!("{v:?} has zero length"))
        }
    }

    fn symmetric(t: &[[f64; 3]; 3]) -> Result<(), String> {
        let scale = t.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        let asym = (0..3)
            .flat_map(|r| (0..3).map(move |c| (r, c)))
            .map(|(r, c)| (t[r][c] - t[c][r]).abs())
            .fold(0.0f64, f64::max);
        if asym <= 1e-9 * scale {
            Ok(())
        } else {
            Err(format!("{t:?} is not symmetric"))
        }
    }

    fn optional<T>(
        check: fn(&T) -> Result<(), String>,
    ) -> impl Fn(&Option<T>) -> Result<(), String> {
        move |v| v.as_ref().map_or(Ok(()), check)
    }

    macro_rules! reader {
        ($name:ident: $ty:ty, $check:expr) => {
            #[doc = concat!("Reads and checks the field `", stringify!($name), "`.")]
            pub(super) fn $name<'de, D: Deserializer<'de>>(d: D) -> Result<$ty, D::Error> {
                checked(d, stringify!($name), $check)
            }
        };
    }

    reader!(point: [f64; 3], any);
    reader!(normal_in: [f64; 3], direction);
    reader!(mu: f64, non_negative);
    reader!(center_of_mass: [f64; 3], any);
    reader!(max_radius_m: f64, positive);
    reader!(mass_kg: Option<f64>, optional(non_negative));
    reader!(inertia_kg_m2: Option<f64>, optional(non_negative));
    reader!(inertia_tensor_kg_m2: Option<[[f64; 3]; 3]>, optional(symmetric));
    reader!(palm_origin: Option<[f64; 3]>, any);
    reader!(approach: Option<[f64; 3]>, optional(direction));
    reader!(normal_out: [f64; 3], direction);
    reader!(u_g_per_m2: Option<f64>, any);
    reader!(gravity_m_s2: Option<f64>, optional(non_negative));
    reader!(f_max_n: Option<f64>, optional(non_negative));
    reader!(alpha_impact_rad_s2: Option<f64>, optional(non_negative));
    reader!(friction_model: Option<FrictionModel>, any);
}

/// A contacts file after the checks between its fields.
#[derive(Debug, Clone)]
struct ContactsInput {
    points: Vec<ContactPoint>,
    com: [f64; 3],
    max_radius_m: f64,
    /// I about the wrist axis, when the file gives one.
    inertia: Option<f64>,
    /// The use location with its mass, approach and U_g (NaN when not given).
    use_case: Option<UseCase>,
    physics: Physics,
}

#[derive(Debug, Clone, Copy)]
struct UseCase {
    location: UseLocation,
    mass_kg: f64,
    approach: [f64; 3],
    u_g: f64,
}

impl ContactsFile {
    /// Checks the rules between fields (which fields need which) and converts.
    fn validate(&self) -> anyhow::Result<ContactsInput> {
        let com = self.center_of_mass;
        let approach = self.approach;
        let inertia = match (self.inertia_kg_m2, &self.inertia_tensor_kg_m2) {
            (Some(_), Some(_)) => {
                bail!("give `inertia_kg_m2` or `inertia_tensor_kg_m2`, not both")
            }
            (Some(i), None) => {
                if self.palm_origin.is_some() {
                    bail!("`palm_origin` is only read with `inertia_tensor_kg_m2`");
                }
                Some(i)
            }
            (None, Some(t)) => {
                let need = |what: &str| format!("`inertia_tensor_kg_m2` needs `{what}`");
                let palm = self.palm_origin.with_context(|| need("palm_origin"))?;
                let mass = self.mass_kg.with_context(|| need("mass_kg"))?;
                let axis = approach.with_context(|| need("approach"))?;
                // nalgebra reads nested arrays as columns: the same for a symmetric tensor.
                let tensor = (*t).into();
                // thesis 5.3.3.1: the wrist axis is the approach axis through the palm origin.
                Some(rotational_inertia(
                    &tensor,
                    mass,
                    &com.into(),
                    &palm.into(),
                    &axis.into(),
                ))
            }
            (None, None) => {
                if self.palm_origin.is_some() {
                    bail!("`palm_origin` is only read with `inertia_tensor_kg_m2`");
                }
                None
            }
        };
        let use_case = match &self.use_location {
            None => None,
            Some(u) => {
                let need = |what: &str| format!("`use` needs `{what}`");
                let mass_kg = self.mass_kg.with_context(|| need("mass_kg"))?;
                let approach = approach.with_context(|| need("approach"))?;
                if inertia.is_none() {
                    bail!("`use` needs `inertia_kg_m2` or `inertia_tensor_kg_m2`");
                }
                Some(UseCase {
                    location: UseLocation {
                        point: u.point.into(),
                        normal_out: u.normal_out.into(),
                    },
                    mass_kg,
                    approach,
                    u_g: u.u_g_per_m2.unwrap_or(f64::NAN),
                })
            }
        };
        Ok(ContactsInput {
            points: self
                .contacts
                .iter()
                .map(|c| ContactPoint {
                    point: c.point.into(),
                    normal_in: c.normal_in.into(),
                    mu: c.mu,
                })
                .collect(),
            com,
            max_radius_m: self.max_radius_m,
            inertia,
            use_case,
            physics: self.physics.map_or_else(Physics::default, |p| p.physics()),
        })
    }
}

// ---------------------------------------------------------------------------
// Results and their output
// ---------------------------------------------------------------------------

/// A number in the output JSON: a JSON number when finite, else `"inf"`, `"-inf"`,
/// `"nan"` (JSON has no infinities; serde_json would write `null` for all three).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Num(f64);

impl Serialize for Num {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let x = self.0;
        if x.is_finite() {
            s.serialize_f64(x)
        } else if x.is_nan() {
            s.serialize_str("nan")
        } else if x > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

/// The use metrics of one use location, from either mode.
#[derive(Debug, Clone)]
struct UseMetrics {
    point: [f64; 3],
    normal_out: [f64; 3],
    /// The mesh triangle (grasp mode only).
    triangle: Option<usize>,
    e_i: f64,
    e_i_status: LpStatus,
    u_tau: f64,
    u_tau_status: LpStatus,
    delta: f64,
    u_g: f64,
}

impl From<&UseRecord> for UseMetrics {
    fn from(u: &UseRecord) -> Self {
        Self {
            point: u.point.coords.into(),
            normal_out: u.normal_out.into(),
            triangle: Some(u.triangle),
            e_i: u.e_i,
            e_i_status: u.e_i_status,
            u_tau: u.u_tau,
            u_tau_status: u.u_tau_status,
            delta: u.delta,
            u_g: u.u_g,
        }
    }
}

/// Everything one grasp (and optionally one use location) scored, from either mode.
#[derive(Debug, Clone)]
struct Scored {
    contacts: usize,
    epsilon: Epsilon,
    e_h: Option<HoldEffort>,
    inertia: Option<f64>,
    viable: bool,
    use_metrics: Option<UseMetrics>,
    /// Task values in [`TaskSet::scores`] order; empty without a use location.
    scores: Vec<f64>,
}

#[derive(Serialize)]
struct EpsilonOut {
    value: Num,
    status: EpsilonStatus,
    hull_volume: Option<Num>,
    torque_normaliser_m: Num,
}

#[derive(Serialize)]
struct EhOut {
    gravity: [&'static str; 6],
    values: [Num; 6],
    status: [LpStatus; 6],
    sum: Num,
}

#[derive(Serialize)]
struct GraspMetricsOut {
    contacts: usize,
    epsilon: EpsilonOut,
    force_closure: bool,
    e_h: Option<EhOut>,
    inertia_kg_m2: Option<Num>,
    viable: bool,
}

#[derive(Serialize)]
struct LpOut {
    value: Num,
    status: LpStatus,
}

#[derive(Serialize)]
struct UseOut {
    #[serde(skip_serializing_if = "Option::is_none")]
    mapping: Option<UseMapping>,
    #[serde(skip_serializing_if = "Option::is_none")]
    map_input: Option<[f64; 2]>,
    point: [f64; 3],
    normal_out: [f64; 3],
    #[serde(skip_serializing_if = "Option::is_none")]
    triangle: Option<usize>,
    e_i: LpOut,
    u_tau: LpOut,
    delta: Num,
    u_g_per_m2: Num,
}

#[derive(Serialize)]
struct ModeOut {
    mode: &'static str,
    tau_eps: Num,
    tau_delta: Num,
    tau_u_g_per_m2: Num,
}

#[derive(Serialize)]
struct TaskOut {
    task: String,
    mode: &'static str,
    value: Num,
}

#[derive(Serialize)]
struct GraspSource {
    object: String,
    hand: String,
    param: &'static str,
    x: [f64; 6],
    density_kg_m3: f64,
    grasp_status: &'static str,
}

#[derive(Serialize)]
struct MetricsOut {
    #[serde(skip_serializing_if = "Option::is_none")]
    contacts_file: Option<String>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    source: Option<GraspSource>,
    frame: &'static str,
    physics: Physics,
    grasp: GraspMetricsOut,
    #[serde(rename = "use")]
    use_out: Option<UseOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    use_missed: Option<String>,
    modes: Option<Vec<ModeOut>>,
    tasks: Option<Vec<TaskOut>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    contacts_input: Option<ContactsFile>,
}

/// The labels of [`tg_core::lp::GRAVITY_DIRECTIONS`].
const GRAVITY_LABELS: [&str; 6] = ["+x", "-x", "+y", "-y", "+z", "-z"];

/// Where a use location came from (grasp mode).
#[derive(Debug, Clone, Copy)]
struct UseRequest {
    mapping: UseMapping,
    at: [f64; 2],
}

fn output(
    scored: &Scored,
    physics: Physics,
    tasks: &TaskSet,
    request: Option<UseRequest>,
) -> MetricsOut {
    let eps = &scored.epsilon;
    let grasp = GraspMetricsOut {
        contacts: scored.contacts,
        epsilon: EpsilonOut {
            value: Num(eps.value),
            status: eps.status,
            hull_volume: eps.volume.map(Num),
            torque_normaliser_m: Num(eps.torque_normaliser_m),
        },
        force_closure: eps.status == EpsilonStatus::ForceClosure,
        e_h: scored.e_h.map(|h| EhOut {
            gravity: GRAVITY_LABELS,
            values: h.values.map(Num),
            status: h.status,
            sum: Num(h.values.iter().sum()),
        }),
        inertia_kg_m2: scored.inertia.map(Num),
        viable: scored.viable,
    };
    let use_out = scored.use_metrics.as_ref().map(|u| UseOut {
        mapping: request.map(|r| r.mapping),
        map_input: request.map(|r| r.at),
        point: u.point,
        normal_out: u.normal_out,
        triangle: u.triangle,
        e_i: LpOut {
            value: Num(u.e_i),
            status: u.e_i_status,
        },
        u_tau: LpOut {
            value: Num(u.u_tau),
            status: u.u_tau_status,
        },
        delta: Num(u.delta),
        u_g_per_m2: Num(u.u_g),
    });
    let (modes, task_out) = if scored.use_metrics.is_some() {
        let modes = tasks
            .modes()
            .iter()
            .map(|(m, th)| ModeOut {
                mode: m.name(),
                tau_eps: Num(th.eps),
                tau_delta: Num(th.delta),
                tau_u_g_per_m2: Num(th.u_g),
            })
            .collect();
        let names = tasks
            .tasks()
            .iter()
            .flat_map(|t| tasks.modes().iter().map(move |(m, _)| (t.name.clone(), m)));
        let out = names
            .zip(&scored.scores)
            .map(|((task, mode), &value)| TaskOut {
                task,
                mode: mode.name(),
                value: Num(value),
            })
            .collect();
        (Some(modes), Some(out))
    } else {
        (None, None)
    };
    MetricsOut {
        contacts_file: None,
        source: None,
        frame: "object frame, metres; torques about the centre of mass; contact normals point into the object",
        physics,
        grasp,
        use_out,
        use_missed: None,
        modes,
        tasks: task_out,
        contacts_input: None,
    }
}

/// The JSON name of a status (its serde name).
fn status_name<T: Serialize>(status: &T) -> String {
    match serde_json::to_value(status) {
        Ok(serde_json::Value::String(s)) => s,
        _ => "?".to_string(),
    }
}

/// The short text form.
fn render(out: &MetricsOut) -> String {
    // Six significant digits, whatever the magnitude (I is often 1e-5 kg m^2).
    let f = |n: &Num| {
        let x = n.0;
        if x != 0.0 && x.is_finite() && !(1e-3..1e6).contains(&x.abs()) {
            format!("{x:.5e}")
        } else {
            format!("{x:.6}")
        }
    };
    let mut s = String::new();
    match (&out.source, &out.contacts_file) {
        (Some(g), _) => {
            s += &format!(
                "{} with {} ({}): {}, {} contacts\n",
                g.object, g.hand, g.param, g.grasp_status, out.grasp.contacts
            );
        }
        (None, Some(file)) => s += &format!("{file}: {} contacts\n", out.grasp.contacts),
        (None, None) => {}
    }
    let g = &out.grasp;
    let e = &g.epsilon;
    s += &format!(
        "  epsilon {} ({}), hull volume {}, torque normaliser {} m\n",
        f(&e.value),
        status_name(&e.status),
        e.hull_volume.as_ref().map_or_else(|| "-".into(), f),
        f(&e.torque_normaliser_m)
    );
    match &g.e_h {
        Some(h) => {
            let values: Vec<String> = h.values.iter().map(f).collect();
            let statuses: Vec<String> = h.status.iter().map(status_name).collect();
            let status = if h.status.iter().all(|st| *st == LpStatus::Solved) {
                "all solved".to_string()
            } else {
                statuses.join(" ")
            };
            s += &format!(
                "  E_h ({}) {}; sum {} ({status})\n",
                h.gravity.join(" "),
                values.join(" "),
                f(&h.sum)
            );
        }
        None => s += "  E_h not computed: not force closure (reads inf)\n",
    }
    s += &format!(
        "  I {} kg m^2; viable: {}\n",
        g.inertia_kg_m2.as_ref().map_or_else(|| "-".into(), f),
        if g.viable { "yes" } else { "no" }
    );
    if let Some(miss) = &out.use_missed {
        s += &format!("  no use location: {miss}\n");
    }
    if let Some(u) = &out.use_out {
        let [x, y, z] = u.point;
        let [nx, ny, nz] = u.normal_out;
        s += &format!(
            "  use at ({x:.4}, {y:.4}, {z:.4}) n ({nx:.3}, {ny:.3}, {nz:.3}): E_i {} N ({}), U_tau {} N ({}), delta {}, U_g {} 1/m^2\n",
            f(&u.e_i.value),
            status_name(&u.e_i.status),
            f(&u.u_tau.value),
            status_name(&u.u_tau.status),
            f(&u.delta),
            f(&u.u_g_per_m2)
        );
    }
    if let (Some(modes), Some(tasks)) = (&out.modes, &out.tasks) {
        let names: Vec<&str> = modes.iter().map(|m| m.mode).collect();
        s += &format!("  tasks ({}):\n", names.join(" / "));
        for chunk in tasks.chunks(modes.len().max(1)) {
            let values: Vec<String> = chunk.iter().map(|t| f(&t.value)).collect();
            if let Some(first) = chunk.first() {
                s += &format!("    {:10} {}\n", first.task, values.join(" / "));
            }
        }
    }
    s
}

/// Writes the output; a closed pipe (`| head`) ends the command quietly.
fn print(out: &MetricsOut, json: bool) -> anyhow::Result<()> {
    let text = if json {
        serde_json::to_string_pretty(out)? + "\n"
    } else {
        render(out)
    };
    super::emit(&text)
}

// ---------------------------------------------------------------------------
// The two modes
// ---------------------------------------------------------------------------

/// Reads `--tasks FILE.toml` (a [`TaskConfig`]); the default task set without it.
fn load_tasks(path: Option<&Path>) -> anyhow::Result<TaskSet> {
    let Some(path) = path else {
        return Ok(TaskSet::default());
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read task file {}", path.display()))?;
    let config: TaskConfig =
        toml::from_str(&text).map_err(|e| anyhow!("task file {}: {e}", path.display()))?;
    TaskSet::new(&config).map_err(|e| anyhow!("task file {}: {e}", path.display()))
}

/// Runs `tg-gen metrics`.
pub fn run(args: &MetricsArgs) -> anyhow::Result<()> {
    let tasks = load_tasks(args.tasks.as_deref())?;
    match (&args.object, &args.contacts) {
        (Some(object), None) => run_grasp(args, object, tasks),
        (None, Some(path)) => run_contacts(args, path, &tasks),
        // clap's argument group makes exactly one of them present.
        _ => bail!("give --object or --contacts"),
    }
}

fn run_grasp(args: &MetricsArgs, object: &str, tasks: TaskSet) -> anyhow::Result<()> {
    let x_text = args.x.as_deref().context("--object needs --x")?;
    let x = unit_numbers::<6>(x_text, "--x")?;
    let (param, param_name) = parse_param(&args.param)?;
    let request = match (&args.use_x, &args.use_dir) {
        (Some(t), _) => Some(UseRequest {
            mapping: UseMapping::Uniform,
            at: unit_numbers::<2>(t, "--use-x")?,
        }),
        (None, Some(t)) => Some(UseRequest {
            mapping: UseMapping::Direction,
            at: unit_numbers::<2>(t, "--use-dir")?,
        }),
        (None, None) => None,
    };
    let mesh = load_object(object, &args.scale)?;
    let hand = load_hand(&args.hand, args.sidecar.as_deref())?;
    let hand_name = hand.name().to_string();
    let sim = GraspSim::new(hand, GraspConfig::default())?;
    let config = EvalConfig {
        density_kg_m3: args.density,
        // An inspection reports the hull volume of every grasp.
        hull_mode: HullMode::Always,
        param,
        use_mapping: request.map_or(UseMapping::Uniform, |r| r.mapping),
        ..EvalConfig::default()
    };
    let ev = Evaluator::new(mesh, sim, config, tasks)
        .with_context(|| format!("cannot evaluate {object}"))?;
    let pregrasp = ev.pregrasp_mapper().map(param, &x);
    let grasp = ev.evaluate_grasp(&pregrasp)?;
    let (use_record, use_missed) = match request {
        None => (None, None),
        Some(r) => {
            let [a, b] = r.at;
            match ev.use_location(a, b) {
                Some(at) => (Some(ev.evaluate_use(&grasp, &at, 0)?), None),
                None => (
                    None,
                    Some(format!(
                        "the direction mapping's ray ({a}, {b}) from the centre of mass misses the surface"
                    )),
                ),
            }
        }
    };
    let scored = Scored {
        contacts: grasp.contacts.len(),
        epsilon: grasp.epsilon,
        e_h: grasp.e_h,
        inertia: Some(grasp.inertia),
        viable: grasp.viable,
        use_metrics: use_record.as_ref().map(UseMetrics::from),
        scores: use_record
            .as_ref()
            .map_or_else(Vec::new, |u| u.scores.clone()),
    };
    let physics = ev.config().physics;
    let mut out = output(&scored, physics, ev.tasks(), request);
    out.source = Some(GraspSource {
        object: ev.mesh().name.clone(),
        hand: hand_name,
        param: param_name,
        x,
        density_kg_m3: args.density,
        grasp_status: grasp.status.as_str(),
    });
    out.use_missed = use_missed;
    out.contacts_input = Some(contacts_file_of(&ev, &grasp, use_record.as_ref()));
    print(&out, args.json)
}

/// The grasp as a contacts file: contacts mode scores it like the evaluator did.
fn contacts_file_of(
    ev: &Evaluator,
    grasp: &GraspRecord,
    use_record: Option<&UseRecord>,
) -> ContactsFile {
    let mass = ev.mass();
    ContactsFile {
        contacts: grasp
            .contacts
            .iter()
            .map(|c| ContactIn {
                point: c.point.coords.into(),
                normal_in: c.normal.into_inner().into(),
                mu: c.mu,
            })
            .collect(),
        center_of_mass: mass.center_of_mass.coords.into(),
        max_radius_m: mass.max_radius_m,
        mass_kg: Some(mass.mass_kg),
        inertia_kg_m2: Some(grasp.inertia),
        inertia_tensor_kg_m2: None,
        palm_origin: None,
        approach: Some(grasp.approach().into()),
        use_location: use_record.map(|u| UseIn {
            point: u.point.coords.into(),
            normal_out: u.normal_out.into(),
            u_g_per_m2: u.u_g.is_finite().then_some(u.u_g),
        }),
        physics: Some(PhysicsIn::from_physics(&ev.config().physics)),
    }
}

fn run_contacts(args: &MetricsArgs, path: &Path, tasks: &TaskSet) -> anyhow::Result<()> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read contacts file {name}"))?;
    let file: ContactsFile =
        serde_json::from_str(&text).map_err(|e| anyhow!("contacts file {name}: {e}"))?;
    let input = file
        .validate()
        .map_err(|e| anyhow!("contacts file {name}: {e}"))?;
    let scored = score_contacts(&input, tasks).map_err(|e| anyhow!("contacts file {name}: {e}"))?;
    let mut out = output(&scored, input.physics, tasks, None);
    out.contacts_file = Some(name);
    print(&out, args.json)
}

/// Scores contacts given directly (thesis 5.3.3), as the evaluator would but with all
/// six E_h LPs solved whether or not the grasp is force closure.
fn score_contacts(input: &ContactsInput, tasks: &TaskSet) -> anyhow::Result<Scored> {
    let lp = LpSettings::default();
    let physics = &input.physics;
    let points = &input.points;
    let com = input.com.into();
    let eps = epsilon(points, &com, input.max_radius_m, HullMode::Always, &lp)?;
    let hold = e_h(points, com, physics.friction_model, &lp)?;
    let e_h = HoldEffort {
        values: std::array::from_fn(|k| hold[k].value),
        status: std::array::from_fn(|k| hold[k].status),
    };
    let inertia = input.inertia.unwrap_or(f64::NAN);
    let use_metrics = match &input.use_case {
        None => None,
        Some(u) => {
            let loc = &u.location;
            let approach = u.approach.into();
            let ei = e_i(points, com, loc, &approach, inertia, physics, &lp)?;
            let ut = u_tau(points, com, loc, u.mass_kg, physics, &lp)?;
            Some(UseMetrics {
                point: loc.point.coords.into(),
                normal_out: loc.normal_out.into(),
                triangle: None,
                e_i: ei.value,
                e_i_status: ei.status,
                u_tau: ut.value,
                u_tau_status: ut.status,
                // thesis eq. 5.3, torques about the centre of mass.
                delta: momentum_discharge(&com, &loc.point, &loc.normal_out, &approach),
                u_g: u.u_g,
            })
        }
    };
    let m = MetricVector {
        eps: eps.value,
        inertia,
        e_i: use_metrics.as_ref().map_or(f64::NAN, |u| u.e_i),
        e_h: e_h.values,
        delta: use_metrics.as_ref().map_or(f64::NAN, |u| u.delta),
        u_tau: use_metrics.as_ref().map_or(f64::NAN, |u| u.u_tau),
        u_g: use_metrics.as_ref().map_or(f64::NAN, |u| u.u_g),
    };
    let scores = if use_metrics.is_some() {
        tasks.scores(&m).map(|s| s.value).collect()
    } else {
        Vec::new()
    };
    Ok(Scored {
        contacts: points.len(),
        epsilon: eps,
        e_h: Some(e_h),
        inertia: input.inertia,
        viable: viable(&m),
        use_metrics,
        scores,
    })
}

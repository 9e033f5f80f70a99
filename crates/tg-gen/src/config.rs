//! The generator's configuration: a TOML file (unknown keys rejected with their
//! name), command-line overrides, and the resolved form recorded with the data.
//!
//! Defaults are the thesis' second round (6.1.1, round 2): unbiased pregrasps, the
//! Barrett BH8-280 with GraspIt!'s rubber links on hard plastic objects (mu = 1.0; the
//! hand file says why not the thesis' stated metal, mu = 0.2), 16 use locations
//! per viable grasp (about round 2's 91.3 M good samples over 5.7 M unique good
//! grasps), the Table 6.2 thresholds, on the built-in objects.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use serde::{Deserialize, Serialize};
use tg_core::evaluate::{EvalConfig, UseMapping};
use tg_core::lp::{LpSettings, Physics};
use tg_core::metrics::HullMode;
use tg_core::sample::Parameterisation;
use tg_core::task::TaskConfig;
use tg_core::wrench::FrictionModel;

/// One object entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectEntry {
    /// A mesh file, `builtin:NAME`, or `builtin:*` for every built-in object.
    pub path: String,
    /// Factor from file units to metres (files only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// Target longest bounding-box side in metres (files only; instead of `scale`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_m: Option<f64>,
    /// Density (kg/m^3); default the run's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_kg_m3: Option<f64>,
    /// Learning split label (`train`, `val`, `test`); for `builtin:*` it selects objects.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<String>,
    /// The object's name in the data (default: the built-in name or the file stem).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
}

/// Physical parameters of the metrics (recorded with the data).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Object density (kg/m^3).
    pub density_kg_m3: f64,
    /// g (m/s^2).
    pub gravity_m_s2: f64,
    /// Normal force cap of U_tau per contact (N).
    pub f_max_n: f64,
    /// E_i's angular deceleration (rad/s^2).
    pub alpha_impact_rad_s2: f64,
    /// Friction cone of the LP metrics: `pyramid8` or `cone`.
    pub friction_model: FrictionModel,
    /// The object material of the friction table (the thesis: hard plastic).
    pub object_material: Material,
    /// Every hand link made of this material instead of the hand file's (the built-in
    /// Barrett's is GraspIt!'s rubber; `metal` gives the thesis' stated mu = 0.2, 5.3.3).
    pub hand_material: Option<Material>,
}

/// Materials of GraspIt!'s friction table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Material {
    /// Glass.
    Glass,
    /// Metal.
    Metal,
    /// Hard plastic (default, thesis 5.3.3).
    Plastic,
    /// Wood.
    Wood,
    /// Rubber.
    Rubber,
    /// Stone.
    Stone,
}

impl Material {
    /// The friction-table name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Glass => "glass",
            Self::Metal => "metal",
            Self::Plastic => "plastic",
            Self::Wood => "wood",
            Self::Rubber => "rubber",
            Self::Stone => "stone",
        }
    }
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        let p = Physics::default();
        Self {
            density_kg_m3: tg_core::mass::DEFAULT_DENSITY_KG_M3,
            gravity_m_s2: p.gravity_m_s2,
            f_max_n: p.f_max_n,
            alpha_impact_rad_s2: p.alpha_impact_rad_s2,
            friction_model: p.friction_model,
            object_material: Material::Plastic,
            hand_material: None,
        }
    }
}

/// The whole configuration of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Run seed of every stream.
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
    /// Worker processes (0: one per core).
    pub workers: usize,
    /// Threads per worker (0: the cores divided among the workers).
    pub threads_per_worker: usize,
    /// Samples (pregrasps) per object; 0 with `seconds` set means "until the time is up".
    pub samples: u64,
    /// Time budget in seconds (0: none).
    pub seconds: f64,
    /// Samples per work unit.
    pub unit_samples: u64,
    /// A unit commits (closes a chunk) every this many samples...
    pub commit_samples: u64,
    /// ...or after this many seconds, whichever comes first.
    pub commit_seconds: f64,
    /// A worker without progress for this long is killed and replaced (s).
    pub watchdog_s: f64,
    /// `barrett`, `parallel-jaw`, a TOML hand description or a URDF file.
    pub hand: String,
    /// TOML sidecar of a URDF hand.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand_sidecar: Option<PathBuf>,
    /// Pregrasp parameterisation (`unbiased`, `minimal`).
    pub param: Parameterisation,
    /// Use locations per viable grasp (K).
    pub uses_per_grasp: usize,
    /// How use locations are drawn (`uniform`, `direction`).
    pub use_mapping: UseMapping,
    /// U_g's patch radius (m); 0 reads the thesis' one-ring of the use triangle instead.
    pub u_g_radius_m: f64,
    /// When the wrench hull is built.
    pub hull_mode: HullMode,
    /// Physical parameters.
    pub physics: PhysicsConfig,
    /// LP solver limits.
    pub lp: LpSettings,
    /// Tasks (built-in and user-defined) and threshold modes.
    pub tasks: TaskConfig,
    /// The objects.
    pub objects: Vec<ObjectEntry>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            seed: 0,
            out: PathBuf::from("tgrasp-data"),
            workers: 0,
            threads_per_worker: 0,
            samples: 5000,
            seconds: 0.0,
            unit_samples: 1000,
            commit_samples: 250,
            commit_seconds: 2.0,
            watchdog_s: 10.0,
            hand: "barrett".to_string(),
            hand_sidecar: None,
            param: Parameterisation::Unbiased,
            uses_per_grasp: 16,
            use_mapping: UseMapping::Uniform,
            u_g_radius_m: tg_core::evaluate::DEFAULT_U_G_RADIUS_M,
            hull_mode: HullMode::default(),
            physics: PhysicsConfig::default(),
            lp: LpSettings::default(),
            tasks: TaskConfig::default(),
            objects: vec![ObjectEntry {
                path: "builtin:*".to_string(),
                scale: None,
                size_m: None,
                density_kg_m3: None,
                split: None,
                name: None,
            }],
        }
    }
}

/// Command-line values that override the file.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--out`.
    pub out: Option<PathBuf>,
    /// `--workers`.
    pub workers: Option<usize>,
    /// `--samples`.
    pub samples: Option<u64>,
    /// `--seconds`.
    pub seconds: Option<f64>,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--objects` (comma-separated object specs).
    pub objects: Option<String>,
}

impl Config {
    /// Reads a TOML configuration; errors name the file, line and key.
    pub fn from_file(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read config {}", path.display()))?;
        Self::from_toml(&text).with_context(|| format!("invalid config {}", path.display()))
    }

    /// Parses a TOML configuration.
    pub fn from_toml(text: &str) -> anyhow::Result<Self> {
        let config: Self = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration as TOML (what the run records).
    pub fn to_toml(&self) -> anyhow::Result<String> {
        Ok(toml::to_string(self)?)
    }

    /// Applies the command-line overrides.
    pub fn apply(&mut self, o: &Overrides) -> anyhow::Result<()> {
        if let Some(v) = &o.out {
            self.out.clone_from(v);
        }
        if let Some(v) = o.workers {
            self.workers = v;
        }
        if let Some(v) = o.samples {
            self.samples = v;
        }
        if let Some(v) = o.seconds {
            self.seconds = v;
        }
        if let Some(v) = o.seed {
            self.seed = v;
        }
        if let Some(list) = &o.objects {
            self.objects = list
                .split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(|path| ObjectEntry {
                    path: path.to_string(),
                    scale: None,
                    size_m: None,
                    density_kg_m3: None,
                    split: None,
                    name: None,
                })
                .collect();
        }
        self.validate()
    }

    /// Checks values serde cannot.
    pub fn validate(&self) -> anyhow::Result<()> {
        if self.objects.is_empty() {
            bail!("objects: the list is empty");
        }
        if self.samples == 0 && self.seconds <= 0.0 {
            bail!("samples = 0 needs a time budget (seconds > 0)");
        }
        if !(self.seconds.is_finite() && self.seconds >= 0.0) {
            bail!("seconds = {}: must be finite and >= 0", self.seconds);
        }
        if self.unit_samples == 0 || self.commit_samples == 0 {
            bail!("unit_samples and commit_samples must be > 0");
        }
        if !(self.u_g_radius_m.is_finite() && self.u_g_radius_m >= 0.0) {
            bail!(
                "u_g_radius_m = {}: must be finite and >= 0",
                self.u_g_radius_m
            );
        }
        for (what, v) in [
            ("commit_seconds", self.commit_seconds),
            ("watchdog_s", self.watchdog_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bail!("{what} = {v}: must be finite and > 0");
            }
        }
        let p = &self.physics;
        for (what, v) in [
            ("physics.density_kg_m3", p.density_kg_m3),
            ("physics.gravity_m_s2", p.gravity_m_s2),
            ("physics.f_max_n", p.f_max_n),
            ("physics.alpha_impact_rad_s2", p.alpha_impact_rad_s2),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bail!("{what} = {v}: must be finite and > 0");
            }
        }
        for (k, o) in self.objects.iter().enumerate() {
            if o.scale.is_some() && o.size_m.is_some() {
                bail!("objects[{k}] ({}): give scale or size_m, not both", o.path);
            }
            if let Some(d) = o.density_kg_m3
                && !(d.is_finite() && d > 0.0)
            {
                bail!("objects[{k}] ({}): density_kg_m3 = {d}", o.path);
            }
        }
        Ok(())
    }

    /// The core's evaluation settings.
    pub fn eval_config(&self, density_kg_m3: f64) -> EvalConfig {
        EvalConfig {
            density_kg_m3,
            physics: Physics {
                gravity_m_s2: self.physics.gravity_m_s2,
                f_max_n: self.physics.f_max_n,
                alpha_impact_rad_s2: self.physics.alpha_impact_rad_s2,
                friction_model: self.physics.friction_model,
            },
            lp: self.lp,
            hull_mode: self.hull_mode,
            param: self.param,
            use_mapping: self.use_mapping,
            uses_per_grasp: self.uses_per_grasp,
            u_g_radius_m: self.u_g_radius_m,
        }
    }

    /// Worker processes and threads per worker on a machine with `cores` cores.
    pub fn pool_shape(&self, cores: usize) -> (usize, usize) {
        let workers = if self.workers == 0 {
            cores.max(1)
        } else {
            self.workers
        };
        let threads = if self.threads_per_worker == 0 {
            (cores / workers).max(1)
        } else {
            self.threads_per_worker
        };
        (workers, threads)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml() {
        let c = Config::default();
        let text = c.to_toml().unwrap();
        assert_eq!(Config::from_toml(&text).unwrap(), c);
    }

    #[test]
    fn hand_material_overrides_every_link() {
        let c = Config::default();
        let (hand, _) = crate::plan::hand(&c).unwrap();
        assert!(hand.links().iter().all(|l| l.material == "rubber"));
        let c = Config::from_toml("[physics]\nhand_material = \"metal\"\n").unwrap();
        let (hand, _) = crate::plan::hand(&c).unwrap();
        assert!(hand.links().iter().all(|l| l.material == "metal"));
        let err = Config::from_toml("[physics]\nhand_material = \"steel\"\n").unwrap_err();
        assert!(format!("{err:#}").contains("steel"), "{err:#}");
    }

    #[test]
    fn unknown_keys_are_named() {
        let err = Config::from_toml("sead = 3\n").unwrap_err();
        let msg = format!("{err:#}");
        assert!(msg.contains("sead"), "{msg}");
        let err = Config::from_toml("[physics]\nfmax = 3\n").unwrap_err();
        assert!(format!("{err:#}").contains("fmax"));
    }

    #[test]
    fn overrides_win() {
        let mut c = Config::from_toml("seed = 3\nsamples = 10\n").unwrap();
        c.apply(&Overrides {
            samples: Some(20),
            objects: Some("builtin:mug, builtin:hammer".into()),
            ..Overrides::default()
        })
        .unwrap();
        assert_eq!((c.seed, c.samples), (3, 20));
        assert_eq!(c.objects.len(), 2);
        assert_eq!(c.objects[1].path, "builtin:hammer");
    }

    #[test]
    fn bad_values_are_rejected() {
        assert!(Config::from_toml("watchdog_s = -1.0\n").is_err());
        assert!(Config::from_toml("samples = 0\n").is_err());
        assert!(Config::from_toml("objects = []\n").is_err());
    }
}

//! The run plan: the configuration's objects resolved to named entries, their work
//! units, and the evaluators workers build from them.
//!
//! A work unit is a fixed range of sample indices of one object: unit `u` of an
//! object covers `[u * unit_samples, min((u + 1) * unit_samples, samples))`. Units
//! never depend on how many workers run, so neither do the records.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use tg_core::evaluate::Evaluator;
use tg_core::grasp::{GraspConfig, GraspSim};
use tg_core::hand::Hand;
use tg_core::mesh::{Mesh, Scale};
use tg_core::task::TaskSet;

use crate::config::{Config, ObjectEntry};

/// One object of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedObject {
    /// Its name in the data (unique, safe as a file name).
    pub name: String,
    /// `builtin:NAME` or the mesh file.
    pub source: String,
    /// File units to metres.
    pub scale: Option<Scale>,
    /// Density (kg/m^3).
    pub density_kg_m3: f64,
    /// Split label, if any.
    pub split: Option<String>,
}

fn safe_name(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn expand(entry: &ObjectEntry, density: f64, out: &mut Vec<PlannedObject>) -> anyhow::Result<()> {
    let density = entry.density_kg_m3.unwrap_or(density);
    if let Some(name) = entry.path.strip_prefix("builtin:") {
        if entry.scale.is_some() || entry.size_m.is_some() {
            bail!(
                "object {}: built-in objects are already in metres (drop scale/size_m)",
                entry.path
            );
        }
        let specs: Vec<_> = tg_core::objects::catalogue()
            .iter()
            .filter(|s| name == "*" || s.name == name)
            .filter(|s| {
                name != "*"
                    || entry
                        .split
                        .as_deref()
                        .is_none_or(|want| format!("{:?}", s.split).eq_ignore_ascii_case(want))
            })
            .collect();
        if specs.is_empty() {
            bail!(
                "object {}: no such built-in object (expected builtin:* or one of {})",
                entry.path,
                builtin_names()
            );
        }
        let many = specs.len() > 1;
        for s in specs {
            out.push(PlannedObject {
                name: if many {
                    s.name.to_string()
                } else {
                    entry.name.clone().unwrap_or_else(|| s.name.to_string())
                },
                source: format!("builtin:{}", s.name),
                scale: None,
                density_kg_m3: density,
                split: Some(format!("{:?}", s.split).to_ascii_lowercase()),
            });
        }
        return Ok(());
    }
    let path = Path::new(&entry.path);
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("object");
    let scale = match (entry.scale, entry.size_m) {
        (Some(f), None) => Some(Scale::Factor(f)),
        (None, Some(l)) => Some(Scale::LongestSideM(l)),
        _ => None,
    };
    out.push(PlannedObject {
        name: safe_name(entry.name.as_deref().unwrap_or(stem)),
        source: entry.path.clone(),
        scale,
        density_kg_m3: density,
        split: entry.split.clone(),
    });
    Ok(())
}

/// The built-in objects' names, comma-separated, for error messages.
pub fn builtin_names() -> String {
    let names: Vec<&str> = tg_core::objects::catalogue()
        .iter()
        .map(|s| s.name)
        .collect();
    names.join(", ")
}

impl PlannedObject {
    /// Loads and repairs the mesh (metres).
    pub fn load(&self) -> anyhow::Result<Mesh> {
        if let Some(name) = self.source.strip_prefix("builtin:") {
            let tri = tg_core::objects::build(name)
                .with_context(|| format!("no built-in object {name}"))?;
            let mut mesh = Mesh::from_trimesh(name, tri)?;
            mesh.name.clone_from(&self.name);
            return Ok(mesh);
        }
        let mut mesh = Mesh::load(Path::new(&self.source), self.scale.unwrap_or_default())
            .with_context(|| format!("object {}", self.name))?;
        mesh.name.clone_from(&self.name);
        Ok(mesh)
    }
}

/// The objects of `config`, in order, names unique.
pub fn objects(config: &Config) -> anyhow::Result<Vec<PlannedObject>> {
    let mut out = Vec::new();
    for entry in &config.objects {
        expand(entry, config.physics.density_kg_m3, &mut out)?;
    }
    let mut seen = std::collections::BTreeSet::new();
    for o in &out {
        if !seen.insert(o.name.as_str()) {
            bail!(
                "two objects are named `{}`: give one a `name` in the config",
                o.name
            );
        }
    }
    Ok(out)
}

/// The hand of `config` and its description text (recorded in every shard).
pub fn hand(config: &Config) -> anyhow::Result<(Hand, String)> {
    let spec = config.hand.as_str();
    let path = Path::new(spec);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let text = match ext.as_deref() {
        Some("urdf" | "toml") => {
            let mut t = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read hand {spec}"))?;
            if let Some(side) = &config.hand_sidecar {
                let s = std::fs::read_to_string(side)
                    .with_context(|| format!("cannot read sidecar {}", side.display()))?;
                t.push_str("\n<!-- sidecar -->\n");
                t.push_str(&s);
            }
            t
        }
        _ => match spec.replace('-', "_").as_str() {
            "barrett" | "barrett_bh8_280" => tg_core::hand::BARRETT_BH8_280_TOML.to_string(),
            "parallel_jaw" => tg_core::hand::PARALLEL_JAW_TOML.to_string(),
            other => bail!("unknown hand `{other}` (barrett, parallel-jaw, or a .toml/.urdf file)"),
        },
    };
    let mut hand = crate::commands::load_hand(spec, config.hand_sidecar.as_deref())?;
    if let Some(m) = config.physics.hand_material {
        hand = hand.with_material(m.name());
    }
    Ok((hand, text))
}

/// The evaluator of `object` under `config`.
pub fn evaluator(
    config: &Config,
    object: &PlannedObject,
    hand: &Hand,
) -> anyhow::Result<Evaluator> {
    let mesh = object.load()?;
    let sim = GraspSim::new(hand.clone(), GraspConfig::default())?;
    let tasks = TaskSet::new(&config.tasks)?;
    let ev = Evaluator::new(mesh, sim, config.eval_config(object.density_kg_m3), tasks)
        .with_context(|| format!("object {}", object.name))?;
    Ok(ev.with_object_material(config.physics.object_material.name()))
}

/// Number of units of an object with `samples` samples (`u64::MAX` samples: unbounded).
pub fn unit_count(config: &Config) -> u64 {
    if config.samples == 0 {
        u64::MAX
    } else {
        config.samples.div_ceil(config.unit_samples)
    }
}

/// The sample range `[start, end)` of unit `unit`.
pub fn unit_range(config: &Config, unit: u64) -> (u64, u64) {
    let start = unit.saturating_mul(config.unit_samples);
    let end = start.saturating_add(config.unit_samples);
    let end = if config.samples == 0 {
        end
    } else {
        end.min(config.samples)
    };
    (start, end)
}

/// Where the shards of a run live.
pub fn shard_dir(out: &Path, object: &str) -> PathBuf {
    out.join("shards").join(object)
}

/// The shard of (object, unit, part).
pub fn shard_path(out: &Path, object: &str, unit: u64, part: u32) -> PathBuf {
    shard_dir(out, object).join(format!("u{unit:06}-p{part:03}.mcap"))
}

/// Parses a shard file name back to (unit, part).
pub fn parse_shard_name(path: &Path) -> Option<(u64, u32)> {
    let stem = path.file_stem()?.to_str()?;
    let rest = stem.strip_prefix('u')?;
    let (u, p) = rest.split_once("-p")?;
    Some((u.parse().ok()?, p.parse().ok()?))
}

/// The task names in the order of `Use.scores` (`task/mode`).
pub fn score_labels(config: &Config) -> anyhow::Result<Vec<String>> {
    let tasks = TaskSet::new(&config.tasks)?;
    let modes = tasks.modes();
    Ok(tasks
        .tasks()
        .iter()
        .flat_map(|t| {
            modes
                .iter()
                .map(move |(m, _)| format!("{}/{}", t.name, m.name()))
        })
        .collect())
}

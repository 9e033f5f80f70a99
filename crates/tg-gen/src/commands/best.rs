//! `tg-gen best DIR --task T`: the thesis' direct optimisation (6.2): per object, the
//! (grasp, use) pairs of the data with the highest task score, with their metrics and
//! pregrasps. Scores are recomputed from the stored metrics, so any mode and any user
//! task of the run's configuration can be asked for after the fact.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use serde::Serialize;
use tg_core::task::{TaskSet, ThresholdMode};

use super::merge::{ObjectRecords, object_records};
use crate::cli::BestArgs;
use crate::config::Config;
use crate::record::{metric_vector, pb};
use crate::scan::shard_files;
use crate::worker::CONFIG_FILE;

/// One ranked (grasp, use) pair.
#[derive(Debug, Clone, Serialize)]
pub struct Ranked {
    /// The task's value.
    pub score: f64,
    /// The grasp (sample index).
    pub sample_index: u64,
    /// The use location's index among the grasp's K.
    pub use_index: u32,
    /// The hypercube point of the pregrasp (thesis 6.4.1).
    pub x: Vec<f64>,
    /// Pregrasp palm pose: position (m) and quaternion (w, x, y, z).
    pub pregrasp: [f64; 7],
    /// Pregrasp spread DoF.
    pub spread: f64,
    /// Final palm pose.
    pub palm: [f64; 7],
    /// Final DoF values.
    pub dofs: Vec<f64>,
    /// The metrics the score came from.
    pub metrics: serde_json::Value,
    /// Use point (m) and outward normal.
    pub use_point: Vec<f32>,
    /// Outward normal at the use point.
    pub use_normal: Vec<f32>,
}

fn pose7(p: Option<&pb::Pose>) -> [f64; 7] {
    p.map_or([f64::NAN; 7], |p| {
        [p.px, p.py, p.pz, p.qw, p.qx, p.qy, p.qz]
    })
}

fn parse_mode(s: &str) -> anyhow::Result<ThresholdMode> {
    ThresholdMode::ALL
        .into_iter()
        .find(|m| m.name() == s)
        .with_context(|| {
            let names: Vec<_> = ThresholdMode::ALL.iter().map(|m| m.name()).collect();
            format!("unknown mode `{s}` (expected one of {})", names.join(", "))
        })
}

/// The top `k` pairs of `records` for `task` in `mode`; one pair per grasp (its best
/// use location), so that use-independent tasks such as pick rank distinct grasps.
pub fn top_k(
    records: &ObjectRecords,
    tasks: &TaskSet,
    task: &str,
    mode: ThresholdMode,
    k: usize,
) -> anyhow::Result<Vec<Ranked>> {
    let t = tasks
        .tasks()
        .iter()
        .find(|t| t.name == task)
        .with_context(|| {
            let names: Vec<_> = tasks.tasks().iter().map(|t| t.name.as_str()).collect();
            format!("unknown task `{task}` (this run has {})", names.join(", "))
        })?;
    let th = tasks
        .modes()
        .iter()
        .find(|(m, _)| *m == mode)
        .map(|(_, th)| *th)
        .with_context(|| format!("mode `{}` is not among this run's modes", mode.name()))?;
    let mut best: Vec<(f64, u64, u32)> = Vec::new();
    let mut current: Option<(f64, u64, u32)> = None;
    for (&(i, j), u) in &records.uses {
        let Some(g) = records.grasps.get(&i) else {
            continue;
        };
        let s = t.value(&metric_vector(g, Some(u)), &th);
        if !s.is_finite() {
            continue;
        }
        match current {
            Some((cs, ci, _)) if ci == i => {
                if s > cs {
                    current = Some((s, i, j));
                }
            }
            _ => {
                if let Some(c) = current.take() {
                    best.push(c);
                }
                current = Some((s, i, j));
            }
        }
    }
    if let Some(c) = current {
        best.push(c);
    }
    // Highest score first; ties in sample order, so the answer is deterministic.
    best.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    best.truncate(k);
    Ok(best
        .into_iter()
        .filter_map(|(score, i, j)| {
            let g = records.grasps.get(&i)?;
            let u = records.uses.get(&(i, j))?;
            let m = metric_vector(g, Some(u));
            Some(Ranked {
                score,
                sample_index: i,
                use_index: j,
                x: g.x.clone(),
                pregrasp: pose7(g.pregrasp.as_ref()),
                spread: g.spread,
                palm: pose7(g.palm.as_ref()),
                dofs: g.dofs.clone(),
                metrics: serde_json::json!({
                    "eps": m.eps, "I": m.inertia, "E_i": m.e_i, "E_h": m.e_h,
                    "E_h_sum": m.e_h.iter().sum::<f64>(), "delta": m.delta,
                    "U_tau": m.u_tau, "U_g": m.u_g,
                }),
                use_point: u.point.clone(),
                use_normal: u.normal.clone(),
            })
        })
        .collect())
}

/// The shard (or merged) files of every object of the run folder `dir`.
pub fn object_files(dir: &Path) -> anyhow::Result<Vec<(String, Vec<PathBuf>)>> {
    let shards = shard_files(dir).with_context(|| format!("cannot list {}", dir.display()))?;
    if !shards.is_empty() {
        return Ok(shards.into_iter().collect());
    }
    let merged = dir.join("merged");
    let mut out = Vec::new();
    if merged.is_dir() {
        for e in std::fs::read_dir(&merged)?.filter_map(Result::ok) {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "mcap")
                && let Some(stem) = p.file_stem()
            {
                out.push((stem.to_string_lossy().into_owned(), vec![p]));
            }
        }
    }
    if out.is_empty() {
        bail!("{}: no shards and no merged files", dir.display());
    }
    out.sort();
    Ok(out)
}

/// Runs `tg-gen best`.
pub fn run(args: &BestArgs) -> anyhow::Result<()> {
    let config = Config::from_file(&args.dir.join(CONFIG_FILE))?;
    let tasks = TaskSet::new(&config.tasks)?;
    let mode = parse_mode(&args.mode)?;
    let mut out = serde_json::Map::new();
    for (object, files) in object_files(&args.dir)? {
        let records = object_records(&object, &files)?;
        let top = top_k(&records, &tasks, &args.task, mode, args.k)?;
        if !args.json {
            crate::say!("{object}:");
            if top.is_empty() {
                crate::say!("  no (grasp, use) pair is feasible for {}", args.task);
            }
            for r in &top {
                crate::say!(
                    "  {:.6} sample {} use {}: eps {:.4} E_h_sum {:.3} delta {:.3} U_tau {:.3}",
                    r.score,
                    r.sample_index,
                    r.use_index,
                    r.metrics["eps"].as_f64().unwrap_or(f64::NAN),
                    r.metrics["E_h_sum"].as_f64().unwrap_or(f64::NAN),
                    r.metrics["delta"].as_f64().unwrap_or(f64::NAN),
                    r.metrics["U_tau"].as_f64().unwrap_or(f64::NAN),
                );
            }
        }
        out.insert(object, serde_json::to_value(top)?);
    }
    if args.json {
        let v = serde_json::json!({
            "task": args.task, "mode": mode.name(), "k": args.k, "objects": out,
        });
        crate::say!("{}", serde_json::to_string_pretty(&v)?);
    }
    Ok(())
}

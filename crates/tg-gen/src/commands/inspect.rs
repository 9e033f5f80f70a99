//! `tg-gen inspect PATH`: what a shard, or every shard of a run folder, holds: record
//! counts, viable fraction, policy statuses, schema names, time span and damage.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context as _;
use serde::Serialize;

use crate::cli::InspectArgs;
use crate::scan::{self, Counts, ShardSummary, summarise};
use crate::shard::{Damage, read_shard};

/// One object's summary.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectReport {
    /// Record counts.
    pub counts: Counts,
    /// Viable grasps among grasp records.
    pub viable_fraction: f64,
    /// Schema names seen.
    pub schemas: Vec<String>,
    /// Publish-time span in seconds since the epoch.
    pub time_span_unix_s: Option<(f64, f64)>,
    /// Shards read.
    pub shards: usize,
    /// Shards without a footer (cut off).
    pub unfinished_shards: usize,
    /// Bytes on disk.
    pub bytes: u64,
    /// Damaged stretches, with the shard they are in.
    pub damaged: Vec<DamageEntry>,
}

/// A damaged stretch of one shard.
#[derive(Debug, Clone, Serialize)]
pub struct DamageEntry {
    /// The shard.
    pub shard: String,
    /// Where and what.
    #[serde(flatten)]
    pub damage: Damage,
    /// Whether other parts of the unit hold every lost sample again (`--resume`
    /// computes holes again; a cut-off tail is continued).
    pub repaired: bool,
}

/// Summaries of `shards`, grouped by object.
pub fn report(shards: &[ShardSummary]) -> BTreeMap<String, ObjectReport> {
    let mut out: BTreeMap<String, ObjectReport> = BTreeMap::new();
    for s in shards {
        let r = out.entry(s.object.clone()).or_insert_with(|| ObjectReport {
            counts: Counts::default(),
            viable_fraction: 0.0,
            schemas: Vec::new(),
            time_span_unix_s: None,
            shards: 0,
            unfinished_shards: 0,
            bytes: 0,
            damaged: Vec::new(),
        });
        r.counts.add(&s.counts);
        r.shards += 1;
        r.unfinished_shards += usize::from(!s.complete);
        r.bytes += s.bytes;
        for name in &s.schemas {
            if !r.schemas.contains(name) {
                r.schemas.push(name.clone());
            }
        }
        if let Some((a, b)) = s.time_span_ns {
            let (a, b) = (a as f64 * 1e-9, b as f64 * 1e-9);
            r.time_span_unix_s = Some(match r.time_span_unix_s {
                Some((x, y)) => (x.min(a), y.max(b)),
                None => (a, b),
            });
        }
        let unit_parts: Vec<&ShardSummary> = if s.damaged.is_empty() {
            Vec::new()
        } else {
            shards
                .iter()
                .filter(|o| o.object == s.object && o.unit.is_some() && o.unit == s.unit)
                .collect()
        };
        for d in &s.damaged {
            // A cut-off tail ends where the unit does.
            let lost = d.samples.map(|(a, b)| match (b, s.range) {
                (u64::MAX, Some((_, end))) => (a, end),
                _ => (a, b),
            });
            let repaired =
                lost.is_some_and(|(a, b)| b != u64::MAX && scan::covered(&unit_parts, a, b));
            r.damaged.push(DamageEntry {
                shard: s.path.display().to_string(),
                damage: d.clone(),
                repaired,
            });
        }
    }
    for r in out.values_mut() {
        r.schemas.sort();
        r.viable_fraction = if r.counts.grasp_records == 0 {
            0.0
        } else {
            r.counts.viable as f64 / r.counts.grasp_records as f64
        };
    }
    out
}

/// The shard summaries under `path` (a file, a run folder, or a folder of merged files).
pub fn summaries(path: &Path) -> anyhow::Result<Vec<ShardSummary>> {
    if path.is_file() {
        let c = read_shard(path)?;
        return Ok(vec![summarise(&c, "?")]);
    }
    if !path.is_dir() {
        anyhow::bail!("{}: no such file or folder", path.display());
    }
    let run = scan::scan_run(path)?;
    if !run.is_empty() {
        return Ok(run.into_values().flatten().collect());
    }
    // A folder of .mcap files (e.g. DIR/merged).
    let mut files: Vec<_> = std::fs::read_dir(path)
        .with_context(|| format!("cannot list {}", path.display()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let c = read_shard(&f)?;
        let stem = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        out.push(summarise(&c, &stem));
    }
    Ok(out)
}

/// Runs `tg-gen inspect`.
pub fn run(args: &InspectArgs) -> anyhow::Result<()> {
    let shards = summaries(&args.path)?;
    let objects = report(&shards);
    if args.json {
        let v = serde_json::json!({
            "path": args.path.display().to_string(),
            "objects": objects,
        });
        crate::say!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    for (name, r) in &objects {
        crate::say!(
            "{name}: {} grasp records ({:.1}% viable, {} force closure), {} use records, {} errors, {} shards ({} unfinished), {} bytes",
            r.counts.grasp_records,
            100.0 * r.viable_fraction,
            r.counts.force_closure,
            r.counts.use_records,
            r.counts.errors,
            r.shards,
            r.unfinished_shards,
            r.bytes
        );
        for e in &r.damaged {
            let (path, d) = (&e.shard, &e.damage);
            let samples = d
                .samples
                .map(|(a, b)| {
                    if b == u64::MAX {
                        format!(", samples from {a}")
                    } else {
                        format!(", samples {a}..{b}")
                    }
                })
                .unwrap_or_default();
            let repaired = if e.repaired {
                " (every lost sample is in a later part)"
            } else {
                ""
            };
            crate::say!(
                "  damaged {path} bytes {}..{}{samples}: {}{repaired}",
                d.start_byte,
                d.end_byte,
                d.reason
            );
        }
    }
    Ok(())
}

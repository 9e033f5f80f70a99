//! `tg-gen bench`: throughput on a fixed workload, the thesis' round 2 as the
//! yardstick (Table 6.1: 3.77 good grasp-use samples and 0.236 unique good grasps per
//! core-second). The workload is the built-in objects with the round-2 configuration
//! (or `--config`), run by the real pool: first one worker with one thread, then one
//! single-threaded worker per core. Measured side by side in one invocation.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context as _;
use serde::Serialize;

use super::merge::object_records;
use crate::cli::BenchArgs;
use crate::config::Config;
use crate::plan;
use crate::pool::{self, PoolOutcome};
use crate::scan::{self, Counts, shard_files};
use crate::shard::ShardWriter;
use crate::worker::CONFIG_FILE;

/// Thesis round 2 (Table 6.1): good (viable) grasp-use samples per core-second.
const THESIS_GG_PER_CORE_S: f64 = 3.77;
/// Thesis round 2: unique good grasps per core-second.
const THESIS_UGG_PER_CORE_S: f64 = 0.236;

/// One measured pool run.
#[derive(Debug, Clone, Serialize)]
pub struct Leg {
    /// Worker processes.
    pub workers: usize,
    /// Cores used (workers x threads).
    pub cores: usize,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// Samples evaluated.
    pub samples: u64,
    /// Record counts.
    pub counts: Counts,
    /// Samples per core-second.
    pub samples_per_core_s: f64,
    /// Viable grasp-use samples (the thesis' GG) per core-second.
    pub gg_per_core_s: f64,
    /// Unique viable grasps (UGG) per core-second.
    pub ugg_per_core_s: f64,
    /// Samples per wall-clock second.
    pub samples_per_s: f64,
    /// Share of the evaluation time per stage.
    pub stage_seconds: BTreeMap<&'static str, f64>,
    /// Largest peak RSS of a worker (MB).
    pub peak_rss_mb_per_worker: f64,
}

/// The bench's report.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Samples per object.
    pub samples_per_object: u64,
    /// Objects.
    pub objects: usize,
    /// One worker, one thread.
    pub one_worker: Leg,
    /// One single-threaded worker per core.
    pub all_workers: Leg,
    /// all_workers samples/s over one_worker samples/s.
    pub scaling: f64,
    /// Bytes on disk per grasp record (zstd chunks as the generator writes them).
    pub bytes_per_grasp_record: f64,
    /// Bytes on disk per use record.
    pub bytes_per_use_record: f64,
    /// GG per core-second over the thesis' 3.77.
    pub gg_ratio_to_thesis: f64,
    /// UGG per core-second over the thesis' 0.236.
    pub ugg_ratio_to_thesis: f64,
}

fn stage_seconds(o: &PoolOutcome) -> BTreeMap<&'static str, f64> {
    let s = &o.stages;
    BTreeMap::from([
        ("simulation", s.simulate_s),
        ("force_closure", s.force_closure_s),
        ("epsilon", s.epsilon_s),
        ("e_h", s.e_h_s),
        ("use_metrics", s.uses_s),
        ("encoding", o.io.encode_s),
        ("writing", o.io.write_s),
    ])
}

fn leg(config: &Config, dir: &Path, workers: usize) -> anyhow::Result<Leg> {
    if dir.exists() {
        std::fs::remove_dir_all(dir).with_context(|| format!("cannot clear {}", dir.display()))?;
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut c = config.clone();
    c.workers = workers;
    c.threads_per_worker = 1;
    c.out = dir.to_path_buf();
    std::fs::write(dir.join(CONFIG_FILE), c.to_toml()?)?;
    let objects = plan::objects(&c)?;
    let outcome = pool::run(dir, &c, &objects, Arc::new(AtomicBool::new(false)), false)?;
    // Parts of a unit never overlap (each resumes after the last commit of the one
    // before), so viable grasp records are the unique viable grasps.
    let mut counts = Counts::default();
    for s in scan::scan_run(dir)?.values().flatten() {
        counts.add(&s.counts);
    }
    let unique_viable = counts.viable;
    let samples = c.samples * objects.len() as u64;
    let cores = outcome.shape.0 * outcome.shape.1;
    let core_s = outcome.wall_s * cores as f64;
    Ok(Leg {
        workers: outcome.shape.0,
        cores,
        wall_s: outcome.wall_s,
        samples,
        samples_per_core_s: samples as f64 / core_s,
        gg_per_core_s: counts.use_records as f64 / core_s,
        ugg_per_core_s: unique_viable as f64 / core_s,
        samples_per_s: samples as f64 / outcome.wall_s,
        stage_seconds: stage_seconds(&outcome),
        peak_rss_mb_per_worker: outcome.peak_rss_bytes as f64 / 1e6,
        counts,
    })
}

/// Bytes on disk per grasp and per use record: the run's records rewritten into
/// grasp-only and use-only files with the generator's chunking, less an empty file.
fn bytes_per_record(dir: &Path, config: &Config) -> anyhow::Result<(f64, f64)> {
    let scratch = dir.join("sizes");
    std::fs::create_dir_all(&scratch)?;
    let meta = BTreeMap::new();
    let size = |p: &PathBuf| std::fs::metadata(p).map(|m| m.len() as f64).unwrap_or(0.0);
    let empty = scratch.join("empty.mcap");
    ShardWriter::create(&empty, &meta, None)?.finish()?;
    let (gp, up) = (scratch.join("grasps.mcap"), scratch.join("uses.mcap"));
    let mut gw = ShardWriter::create(&gp, &meta, None)?;
    let mut uw = ShardWriter::create(&up, &meta, None)?;
    let (mut ng, mut nu) = (0u64, 0u64);
    let per_chunk = config.commit_samples.max(1);
    for (object, files) in shard_files(dir)? {
        let r = object_records(&object, &files)?;
        for g in r.grasps.values() {
            gw.grasp(g)?;
            ng += 1;
            if ng % per_chunk == 0 {
                gw.flush_chunk()?;
            }
        }
        for u in r.uses.values() {
            uw.use_record(u)?;
            nu += 1;
            if nu % (per_chunk * 4) == 0 {
                uw.flush_chunk()?;
            }
        }
    }
    gw.finish()?;
    uw.finish()?;
    let base = size(&empty);
    let per = |p: &PathBuf, n: u64| {
        if n == 0 {
            f64::NAN
        } else {
            (size(p) - base) / n as f64
        }
    };
    Ok((per(&gp, ng), per(&up, nu)))
}

/// Runs `tg-gen bench`.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let mut config = match &args.config {
        Some(p) => Config::from_file(p)?,
        None => Config::default(),
    };
    config.samples = args.samples;
    config.seconds = 0.0;
    let scratch = args.scratch.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("tgrasp-bench-{}", std::process::id()))
    });
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let one = leg(&config, &scratch.join("one"), 1)?;
    let all = leg(&config, &scratch.join("all"), cores)?;
    let (bg, bu) = bytes_per_record(&scratch.join("all"), &config)?;
    let report = BenchReport {
        samples_per_object: config.samples,
        objects: plan::objects(&config)?.len(),
        scaling: all.samples_per_s / one.samples_per_s,
        bytes_per_grasp_record: bg,
        bytes_per_use_record: bu,
        gg_ratio_to_thesis: all.gg_per_core_s / THESIS_GG_PER_CORE_S,
        ugg_ratio_to_thesis: all.ugg_per_core_s / THESIS_UGG_PER_CORE_S,
        one_worker: one,
        all_workers: all,
    };
    if args.scratch.is_none() {
        let _ = std::fs::remove_dir_all(&scratch);
    }
    if args.json {
        crate::say!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    for l in [&report.one_worker, &report.all_workers] {
        crate::say!(
            "{} worker(s), {} core(s): {:.1} s, {:.1} samples/core-s, {:.2} GG/core-s, {:.3} UGG/core-s, peak RSS {:.0} MB/worker",
            l.workers,
            l.cores,
            l.wall_s,
            l.samples_per_core_s,
            l.gg_per_core_s,
            l.ugg_per_core_s,
            l.peak_rss_mb_per_worker
        );
        let total: f64 = l.stage_seconds.values().sum();
        let parts: Vec<String> = l
            .stage_seconds
            .iter()
            .map(|(k, v)| format!("{k} {:.0}%", 100.0 * v / total.max(1e-12)))
            .collect();
        crate::say!("  stages: {}", parts.join(", "));
    }
    crate::say!(
        "scaling {:.2}x; {:.0} B/grasp record, {:.0} B/use record; vs thesis round 2: GG {:.1}x, UGG {:.1}x",
        report.scaling,
        report.bytes_per_grasp_record,
        report.bytes_per_use_record,
        report.gg_ratio_to_thesis,
        report.ugg_ratio_to_thesis
    );
    Ok(())
}

//! `tg-gen generate`: run the data generator (thesis 5.3.4, 5.4) into a run folder:
//! `config.toml` (the resolved configuration), `shards/<object>/u*-p*.mcap` and
//! `manifest.json`. `--resume DIR` continues a run that was stopped or killed.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context as _, bail};
use serde::Serialize;

use crate::cli::GenerateArgs;
use crate::config::{Config, Overrides};
use crate::plan;
use crate::pool::{self, PoolOutcome};
use crate::scan::{self, Counts};
use crate::worker::CONFIG_FILE;

/// A second interrupt leaves at once only this long after the first: one signal
/// delivered twice (to the process and to its group, as `timeout -s INT` does) is one
/// interrupt, which closes every shard and writes the manifest.
const FORCE_AFTER: Duration = Duration::from_millis(500);

/// The manifest's file name.
pub const MANIFEST_FILE: &str = "manifest.json";
const LOCK_FILE: &str = ".lock";

/// Per-object entry of the manifest.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectManifest {
    /// Mesh source.
    pub source: String,
    /// Split label.
    pub split: Option<String>,
    /// Units and scale of the mesh.
    pub scale: String,
    /// Samples evaluated (committed).
    pub samples: u64,
    /// Record counts.
    pub counts: Counts,
    /// Shard files.
    pub shards: usize,
    /// Bytes on disk.
    pub bytes: u64,
    /// Damaged stretches found.
    pub damaged: usize,
}

/// One invocation of `generate` on the folder.
#[derive(Debug, Clone, Serialize)]
pub struct RunEntry {
    /// Start time (s since the epoch).
    pub started_unix_s: u64,
    /// Whether it resumed.
    pub resumed: bool,
    /// How the pool went.
    pub pool: PoolOutcome,
}

/// `manifest.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Manifest {
    /// Format marker.
    pub format: &'static str,
    /// tgrasp version.
    pub tgrasp_version: &'static str,
    /// Run seed.
    pub seed: u64,
    /// Units: SI everywhere (m, kg, N, rad); frames: the mesh's own.
    pub units: &'static str,
    /// The resolved configuration (TOML text).
    pub config: String,
    /// The task score labels, in the order of `Use.scores`.
    pub score_labels: Vec<String>,
    /// Per object.
    pub objects: std::collections::BTreeMap<String, ObjectManifest>,
    /// Totals.
    pub totals: Counts,
    /// Every invocation so far ([`RunEntry`] each).
    pub runs: Vec<serde_json::Value>,
}

/// Holds the run folder against a second generator; removed on drop.
struct Lock(PathBuf);

impl Lock {
    fn take(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join(LOCK_FILE);
        if let Ok(pid) = std::fs::read_to_string(&path)
            && let Ok(pid) = pid.trim().parse::<u32>()
            && pid != std::process::id()
            && Path::new(&format!("/proc/{pid}")).exists()
        {
            bail!(
                "{} is in use by a running generator (pid {pid}); stop it first",
                dir.display()
            );
        }
        std::fs::write(&path, std::process::id().to_string())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(Self(path))
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

fn previous_runs(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join(MANIFEST_FILE))
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
        .and_then(|v| v.get("runs").and_then(|r| r.as_array().cloned()))
        .unwrap_or_default()
}

/// Builds the manifest of `dir` from its shards.
pub fn manifest(dir: &Path, config: &Config) -> anyhow::Result<Manifest> {
    let objects = plan::objects(config)?;
    let shards = scan::scan_run(dir)?;
    let states = scan::unit_states(&shards);
    let mut out = std::collections::BTreeMap::new();
    let mut totals = Counts::default();
    for o in &objects {
        let list = shards.get(&o.name).map(Vec::as_slice).unwrap_or_default();
        let mut counts = Counts::default();
        for s in list {
            counts.add(&s.counts);
        }
        totals.add(&counts);
        let samples = states
            .iter()
            .filter(|((name, _), _)| name == &o.name)
            .map(|((_, u), st)| {
                let (start, _) = plan::unit_range(config, *u);
                st.progress
                    .map_or(0, |p| p.next_index.saturating_sub(start))
            })
            .sum();
        out.insert(
            o.name.clone(),
            ObjectManifest {
                source: o.source.clone(),
                split: o.split.clone(),
                scale: match o.scale {
                    Some(s) => format!("{s:?} (file units to m)"),
                    None if o.source.starts_with("builtin:") => "built-in, metres".to_string(),
                    None => "file units taken as metres".to_string(),
                },
                samples,
                counts,
                shards: list.len(),
                bytes: list.iter().map(|s| s.bytes).sum(),
                damaged: list.iter().map(|s| s.damaged.len()).sum(),
            },
        );
    }
    Ok(Manifest {
        format: "tgrasp-run/1",
        tgrasp_version: env!("CARGO_PKG_VERSION"),
        seed: config.seed,
        units: "SI (m, kg, N, rad); poses in the object's mesh frame; quaternions (w, x, y, z)",
        config: config.to_toml()?,
        score_labels: plan::score_labels(config)?,
        objects: out,
        totals,
        runs: Vec::new(),
    })
}

/// Resolves the configuration and folder of `args` (fresh run or resume).
fn resolve(args: &GenerateArgs) -> anyhow::Result<(Config, PathBuf, bool)> {
    let overrides = Overrides {
        out: args.out.clone(),
        workers: args.workers,
        samples: args.samples,
        seconds: args.seconds,
        seed: args.seed,
        objects: args.objects.clone(),
    };
    if let Some(dir) = &args.resume {
        if args.config.is_some()
            || args.seed.is_some()
            || args.objects.is_some()
            || args.out.is_some()
        {
            bail!(
                "--resume {} continues the run with its own config.toml: --config, --seed, --objects and --out cannot change it",
                dir.display()
            );
        }
        let path = dir.join(CONFIG_FILE);
        if !path.is_file() {
            bail!("{}: no run here (missing {CONFIG_FILE})", dir.display());
        }
        let mut config = Config::from_file(&path)?;
        config.apply(&overrides)?;
        config.out.clone_from(dir);
        return Ok((config, dir.clone(), true));
    }
    let mut config = match &args.config {
        Some(p) => Config::from_file(p)?,
        None => Config::default(),
    };
    config.apply(&overrides)?;
    let dir = config.out.clone();
    if dir.join(CONFIG_FILE).exists() {
        bail!(
            "{} already holds a run: continue it with --resume {0}, or choose another --out",
            dir.display()
        );
    }
    Ok((config, dir, false))
}

/// Runs `tg-gen generate`.
pub fn run(args: &GenerateArgs) -> anyhow::Result<()> {
    let (config, dir, resumed) = resolve(args)?;
    let started_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    // Check every object and the hand here, so that bad input fails before any worker.
    let objects = plan::objects(&config)?;
    let (hand, _) = plan::hand(&config)?;
    for o in &objects {
        plan::evaluator(&config, o, &hand)?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let _lock = Lock::take(&dir)?;
    let dir = dir
        .canonicalize()
        .with_context(|| format!("cannot resolve {}", dir.display()))?;
    // A resumed run keeps its data-defining settings; only the budget may have changed.
    write_atomic(&dir.join(CONFIG_FILE), config.to_toml()?.as_bytes())?;
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        let first = std::sync::OnceLock::<Instant>::new();
        ctrlc::set_handler(move || {
            let now = Instant::now();
            if !flag.swap(true, Ordering::Relaxed) {
                let _ = first.set(now);
            } else if first.get().is_some_and(|t| now - *t >= FORCE_AFTER) {
                // A second Ctrl-C: leave now; shards stay valid up to their last commit.
                std::process::exit(130);
            }
        })
        .context("cannot install the Ctrl-C handler")?;
    }
    let show = std::io::stderr().is_terminal() && !args.json;
    let outcome = pool::run(&dir, &config, &objects, interrupt, show)?;
    let mut m = manifest(&dir, &config)?;
    m.runs = previous_runs(&dir);
    m.runs.push(serde_json::to_value(RunEntry {
        started_unix_s,
        resumed,
        pool: outcome.clone(),
    })?);
    let text = serde_json::to_string_pretty(&m)?;
    write_atomic(&dir.join(MANIFEST_FILE), text.as_bytes())?;
    if args.json {
        crate::say!("{text}");
    } else {
        let t = &m.totals;
        crate::say!(
            "{}: {} objects, {} grasp records ({} force closure, {} viable), {} use records, {} errors{}",
            dir.display(),
            m.objects.len(),
            t.grasp_records,
            t.force_closure,
            t.viable,
            t.use_records,
            t.errors,
            if outcome.stopped_early {
                " — stopped early: continue with --resume"
            } else {
                ""
            }
        );
        crate::say!(
            "{:.1} s wall, {} workers x {} threads, {} watchdog kills, {} worker deaths",
            outcome.wall_s,
            outcome.shape.0,
            outcome.shape.1,
            outcome.watchdog_kills,
            outcome.worker_deaths
        );
    }
    Ok(())
}

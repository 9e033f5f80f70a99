//! Reading a run folder's shards back: how far every work unit got, what each shard
//! holds, and what was lost. Resume, `inspect`, `merge` and the manifest all start here.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::plan::parse_shard_name;
use crate::protocol::UnitProgress;
use crate::record::status_name;
use crate::shard::{Damage, ShardContents, read_shard};

/// Counts over records (one shard, one object or a whole run).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Counts {
    /// Grasp records.
    pub grasp_records: u64,
    /// Use records.
    pub use_records: u64,
    /// Grasp records of force-closure grasps.
    pub force_closure: u64,
    /// Grasp records of viable grasps.
    pub viable: u64,
    /// Grasp records by policy status.
    pub status: BTreeMap<String, u64>,
    /// Failed samples.
    pub errors: u64,
    /// Failed samples by kind (`panic`, `error`, `crash`).
    pub error_kinds: BTreeMap<String, u64>,
}

impl Counts {
    /// Counts the records of `c`.
    pub fn of(c: &ShardContents) -> Self {
        let mut n = Self {
            grasp_records: c.grasps.len() as u64,
            use_records: c.uses.len() as u64,
            errors: c.errors.len() as u64,
            ..Self::default()
        };
        for g in &c.grasps {
            n.force_closure += u64::from(g.force_closure);
            n.viable += u64::from(g.viable);
            *n.status.entry(status_name(g).to_string()).or_default() += 1;
        }
        for e in &c.errors {
            *n.error_kinds.entry(e.kind.clone()).or_default() += 1;
        }
        n
    }

    /// Adds `o`.
    pub fn add(&mut self, o: &Self) {
        self.grasp_records += o.grasp_records;
        self.use_records += o.use_records;
        self.force_closure += o.force_closure;
        self.viable += o.viable;
        self.errors += o.errors;
        for (k, v) in &o.status {
            *self.status.entry(k.clone()).or_default() += v;
        }
        for (k, v) in &o.error_kinds {
            *self.error_kinds.entry(k.clone()).or_default() += v;
        }
    }
}

/// One shard file, summarised.
#[derive(Debug, Clone, Serialize)]
pub struct ShardSummary {
    /// The file.
    pub path: PathBuf,
    /// Object (from its metadata, else its folder).
    pub object: String,
    /// Unit and part (from the file name).
    pub unit: Option<u64>,
    /// Part.
    pub part: Option<u32>,
    /// Size on disk.
    pub bytes: u64,
    /// Whether the writer finished it.
    pub complete: bool,
    /// Record counts.
    pub counts: Counts,
    /// Schema names.
    pub schemas: Vec<String>,
    /// Publish-time span (ns since the epoch).
    pub time_span_ns: Option<(u64, u64)>,
    /// Unreadable stretches.
    pub damaged: Vec<Damage>,
    /// The last commit: where the part got to.
    #[serde(skip)]
    pub last: Option<UnitProgress>,
    /// The unit's range from the markers.
    #[serde(skip)]
    pub range: Option<(u64, u64)>,
    /// The sample ranges `[from, to)` its intact chunks cover, from their markers.
    #[serde(skip)]
    pub spans: Vec<(u64, u64)>,
    /// Lost stretches in the middle of the part that can be computed again.
    #[serde(skip)]
    pub holes: Vec<Hole>,
}

/// Samples lost to a damaged chunk between intact ones: where they start, with the
/// counters there (the intact chunk before closes with them), and where they end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hole {
    /// The state at the first lost sample.
    pub from: UnitProgress,
    /// One past the last lost sample.
    pub end: u64,
}

/// Summarises shard contents read from `path`.
pub fn summarise(c: &ShardContents, fallback_object: &str) -> ShardSummary {
    let (unit, part) = match parse_shard_name(&c.path) {
        Some((u, p)) => (Some(u), Some(p)),
        None => (None, None),
    };
    let last = c.last_progress();
    ShardSummary {
        path: c.path.clone(),
        object: c.meta("object").unwrap_or(fallback_object).to_string(),
        unit,
        part,
        bytes: c.bytes,
        complete: c.complete,
        counts: Counts::of(c),
        schemas: c.schemas.clone(),
        time_span_ns: c.publish_span,
        damaged: c.damaged.clone(),
        last: last.map(UnitProgress::from_pb),
        range: last.map(|p| (p.start_index, p.end_index)),
        spans: c
            .chunks
            .iter()
            .filter_map(|k| Some((k.open.as_ref()?.next_index, k.close.as_ref()?.next_index)))
            .collect(),
        holes: holes_of(c),
    }
}

/// The holes of `c`: damage whose lost range is bounded by intact chunks on both sides
/// (a cut-off tail is what an ordinary resume continues from).
fn holes_of(c: &ShardContents) -> Vec<Hole> {
    c.damaged
        .iter()
        .filter_map(|d| {
            let (start, end) = d.samples?;
            if end == u64::MAX || start >= end {
                return None;
            }
            // The counters at the hole: the intact chunk before closes with them, or,
            // for the first chunk, the part's metadata records them.
            let from = c
                .chunks
                .iter()
                .filter_map(|k| k.close.as_ref())
                .find(|p| p.next_index == start)
                .map(UnitProgress::from_pb)
                .or_else(|| {
                    let m = c.meta("resumed_from")?;
                    serde_json::from_str::<UnitProgress>(m).ok()
                })
                .filter(|p| p.next_index == start)?;
            Some(Hole { from, end })
        })
        .collect()
}

/// Whether the intact chunks of one unit's `parts` together hold every sample of
/// `[from, to)`.
pub fn covered(parts: &[&ShardSummary], from: u64, to: u64) -> bool {
    let mut spans: Vec<(u64, u64)> = parts.iter().flat_map(|p| p.spans.iter().copied()).collect();
    spans.sort_unstable();
    let mut at = from;
    for (a, b) in spans {
        if at >= to {
            break;
        }
        if a <= at && at < b {
            at = b;
        }
    }
    at >= to
}

/// The holes of one unit's parts that no part's intact chunks cover yet.
pub fn open_holes(parts: &[&ShardSummary]) -> Vec<Hole> {
    let mut out: Vec<Hole> = parts
        .iter()
        .flat_map(|p| p.holes.iter().copied())
        .filter(|h| !covered(parts, h.from.next_index, h.end))
        .collect();
    out.sort_by_key(|h| (h.from.next_index, h.end));
    out.dedup_by_key(|h| (h.from.next_index, h.end));
    out
}

/// The shard files under `dir/shards`, by object folder, sorted.
pub fn shard_files(dir: &Path) -> std::io::Result<BTreeMap<String, Vec<PathBuf>>> {
    let mut out = BTreeMap::new();
    let root = dir.join("shards");
    if !root.is_dir() {
        return Ok(out);
    }
    for entry in std::fs::read_dir(&root)? {
        let entry = entry?;
        if !entry.file_type()?.is_dir() {
            continue;
        }
        let name = entry.file_name().to_string_lossy().into_owned();
        let mut files: Vec<PathBuf> = std::fs::read_dir(entry.path())?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
            .collect();
        files.sort();
        out.insert(name, files);
    }
    Ok(out)
}

/// Every shard of the run folder `dir`, summarised, by object.
pub fn scan_run(dir: &Path) -> anyhow::Result<BTreeMap<String, Vec<ShardSummary>>> {
    let mut out = BTreeMap::new();
    for (object, files) in shard_files(dir)? {
        let mut list = Vec::new();
        for f in files {
            let c = read_shard(&f)?;
            list.push(summarise(&c, &object));
        }
        out.insert(object, list);
    }
    Ok(out)
}

/// How far one unit got over all its parts: the furthest commit and the next part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitState {
    /// The furthest commit.
    pub progress: Option<UnitProgress>,
    /// The part number a resumption writes.
    pub next_part: u32,
}

/// The state of every unit with shards, by (object, unit).
pub fn unit_states(
    shards: &BTreeMap<String, Vec<ShardSummary>>,
) -> BTreeMap<(String, u64), UnitState> {
    let mut out: BTreeMap<(String, u64), UnitState> = BTreeMap::new();
    for (object, list) in shards {
        for s in list {
            let (Some(unit), Some(part)) = (s.unit, s.part) else {
                continue;
            };
            let e = out.entry((object.clone(), unit)).or_insert(UnitState {
                progress: None,
                next_part: 0,
            });
            e.next_part = e.next_part.max(part + 1);
            if let Some(p) = s.last
                && e.progress.is_none_or(|q| p.next_index > q.next_index)
            {
                e.progress = Some(p);
            }
        }
    }
    out
}

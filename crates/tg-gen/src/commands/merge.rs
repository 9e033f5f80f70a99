//! `tg-gen merge DIR`: one file per object (thesis 5.4.3), records in sample-index
//! order, each record once, whatever the workers, restarts and parts that made them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use serde::Serialize;

use crate::cli::MergeArgs;
use crate::record::pb;
use crate::scan::shard_files;
use crate::shard::{Damage, ShardWriter, read_shard};

/// Records per chunk of a merged file.
const CHUNK_GRASPS: usize = 2048;

/// What merging one object gave.
#[derive(Debug, Clone, Serialize)]
pub struct MergedObject {
    /// The merged file.
    pub path: PathBuf,
    /// Grasp records.
    pub grasp_records: usize,
    /// Use records.
    pub use_records: usize,
    /// Failed samples.
    pub errors: usize,
    /// Records found more than once (identical copies, kept once).
    pub duplicates_dropped: usize,
    /// Shards read.
    pub shards: usize,
    /// Damaged stretches of those shards (their intact chunks were kept).
    pub damaged: Vec<(String, Damage)>,
}

/// An object's records from all its shards, each once, in merged order.
#[derive(Debug, Clone, Default)]
pub struct ObjectRecords {
    /// Grasp records by sample index.
    pub grasps: BTreeMap<u64, pb::Grasp>,
    /// Use records by (sample index, use index).
    pub uses: BTreeMap<(u64, u32), pb::Use>,
    /// Failed samples by sample index.
    pub errors: BTreeMap<u64, pb::SampleError>,
    /// Identical copies dropped.
    pub duplicates: usize,
    /// Damaged stretches, with their shard.
    pub damaged: Vec<(String, Damage)>,
    /// The first shard's `tgrasp` metadata.
    pub metadata: BTreeMap<String, String>,
}

/// Inserts `value` under `key`; a second copy must be the same bytes (NaN fields make
/// `==` useless, the encoding is exact).
fn put<K: Ord + std::fmt::Debug, V: prost::Message>(
    map: &mut BTreeMap<K, V>,
    key: K,
    value: V,
    object: &str,
    duplicates: &mut usize,
) -> anyhow::Result<()> {
    match map.entry(key) {
        std::collections::btree_map::Entry::Vacant(v) => {
            v.insert(value);
        }
        std::collections::btree_map::Entry::Occupied(o) => {
            if o.get().encode_to_vec() != value.encode_to_vec() {
                bail!(
                    "{object}: two different records for {:?}: the shards come from different runs or configs",
                    o.key()
                );
            }
            *duplicates += 1;
        }
    }
    Ok(())
}

/// Reads the shards `files` of `object` (intact chunks only) into one record set.
pub fn object_records(object: &str, files: &[PathBuf]) -> anyhow::Result<ObjectRecords> {
    let mut r = ObjectRecords::default();
    let mut have_meta = false;
    for f in files {
        let c = read_shard(f)?;
        for d in &c.damaged {
            r.damaged.push((f.display().to_string(), d.clone()));
        }
        if !have_meta && let Some(m) = c.metadata.get(crate::shard::METADATA_NAME) {
            r.metadata = m.clone();
            have_meta = true;
        }
        for g in c.grasps {
            put(&mut r.grasps, g.sample_index, g, object, &mut r.duplicates)?;
        }
        for u in c.uses {
            put(
                &mut r.uses,
                (u.sample_index, u.use_index),
                u,
                object,
                &mut r.duplicates,
            )?;
        }
        for e in c.errors {
            put(&mut r.errors, e.sample_index, e, object, &mut r.duplicates)?;
        }
    }
    Ok(r)
}

/// Merges the shards `files` of `object` into `out`.
pub fn merge_object(object: &str, files: &[PathBuf], out: &Path) -> anyhow::Result<MergedObject> {
    let r = object_records(object, files)?;
    let damaged = r.damaged.clone();
    let duplicates = r.duplicates;
    let mut meta = r.metadata.clone();
    for k in ["unit", "part", "start_index", "end_index", "resumed_at"] {
        meta.remove(k);
    }
    meta.insert("object".to_string(), object.to_string());
    meta.insert("merged_from_shards".to_string(), files.len().to_string());
    meta.insert(
        "damaged_stretches".to_string(),
        serde_json::to_string(&damaged)?,
    );
    let mut w = ShardWriter::create(out, &meta, None)?;
    let (mut g, mut u, mut e) = (0, 0, 0);
    let mut uses = r.uses.iter().peekable();
    let mut errors = r.errors.iter().peekable();
    for (i, grasp) in &r.grasps {
        while let Some(&(&j, x)) = errors.peek()
            && j < *i
        {
            w.error(x)?;
            e += 1;
            errors.next();
        }
        w.grasp(grasp)?;
        g += 1;
        while let Some(&(&(j, _), x)) = uses.peek()
            && j <= *i
        {
            w.use_record(x)?;
            u += 1;
            uses.next();
        }
        if g % CHUNK_GRASPS == 0 {
            w.flush_chunk()?;
        }
    }
    for (_, x) in uses {
        w.use_record(x)?;
        u += 1;
    }
    for (_, x) in errors {
        w.error(x)?;
        e += 1;
    }
    w.finish()?;
    Ok(MergedObject {
        path: out.to_path_buf(),
        grasp_records: g,
        use_records: u,
        errors: e,
        duplicates_dropped: duplicates,
        shards: files.len(),
        damaged,
    })
}

/// Merges every object of the run folder `dir` into `out` (created).
pub fn merge_run(dir: &Path, out: &Path) -> anyhow::Result<BTreeMap<String, MergedObject>> {
    let files = shard_files(dir).with_context(|| format!("cannot list {}", dir.display()))?;
    if files.is_empty() {
        bail!(
            "{}: no shards (expected {}/shards/<object>/*.mcap)",
            dir.display(),
            dir.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut result = BTreeMap::new();
    for (object, list) in files {
        let path = out.join(format!("{object}.mcap"));
        result.insert(object.clone(), merge_object(&object, &list, &path)?);
    }
    Ok(result)
}

/// Runs `tg-gen merge`.
pub fn run(args: &MergeArgs) -> anyhow::Result<()> {
    let out = args.out.clone().unwrap_or_else(|| args.dir.join("merged"));
    let merged = merge_run(&args.dir, &out)?;
    if args.json {
        crate::say!("{}", serde_json::to_string_pretty(&merged)?);
        return Ok(());
    }
    for (object, m) in &merged {
        crate::say!(
            "{object}: {} grasp, {} use records, {} errors from {} shards -> {}",
            m.grasp_records,
            m.use_records,
            m.errors,
            m.shards,
            m.path.display()
        );
        for (path, d) in &m.damaged {
            crate::say!(
                "  damaged {path} bytes {}..{} ({}): its other chunks were kept",
                d.start_byte,
                d.end_byte,
                d.reason
            );
        }
    }
    Ok(())
}

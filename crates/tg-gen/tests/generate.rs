//! End-to-end tests of `tg-gen generate` and the commands that read its output:
//! determinism across worker counts, SIGKILL + `--resume`, the watchdog against hung
//! and aborting workers, damaged shards, and merge/inspect/best/export.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use tg_gen::commands::merge::{ObjectRecords, object_records};
use tg_gen::scan::shard_files;

const BIN: &str = env!("CARGO_BIN_EXE_tg-gen");

/// Three quick objects, small units and frequent commits so that kills land mid-unit.
const CONFIG: &str = r#"
seed = 7
samples = 240
unit_samples = 60
commit_samples = 12
commit_seconds = 0.5
watchdog_s = 2.0
uses_per_grasp = 4

[[objects]]
path = "builtin:chess_pawn"

[[objects]]
path = "builtin:mug"

[[objects]]
path = "builtin:hammer"
"#;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tgrasp-gen-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write_config(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("run.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn tg(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "tg-gen failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `tg-gen generate --config C --out O --workers W`, not yet run.
fn generate_cmd(config: &Path, out: &Path, workers: usize) -> Command {
    let mut c = Command::new(BIN);
    c.args(["generate", "--config"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(["--workers", &workers.to_string()]);
    c
}

/// Runs `generate` with two workers into `out`, sends its supervisor `signals` SIGINTs
/// back to back after 1.5 s, and returns how it exited.
fn interrupted_generate(config: &Path, out: &Path, signals: usize) -> std::process::ExitStatus {
    let mut child = generate_cmd(config, out, 2)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let pid = child.id().to_string();
    for _ in 0..signals {
        assert!(
            Command::new("kill")
                .args(["-INT", &pid])
                .status()
                .unwrap()
                .success()
        );
    }
    child.wait().unwrap()
}

fn generate(config: &Path, out: &Path, workers: usize) {
    ok(&generate_cmd(config, out, workers).output().unwrap());
}

/// Every object's records (intact chunks of every shard, each record once).
fn records(run: &Path) -> BTreeMap<String, ObjectRecords> {
    shard_files(run)
        .unwrap()
        .into_iter()
        .map(|(o, files)| {
            let r = object_records(&o, &files).unwrap();
            (o, r)
        })
        .collect()
}

fn bytes<K: Clone, V: prost::Message>(m: &BTreeMap<K, V>) -> Vec<(K, Vec<u8>)> {
    m.iter()
        .map(|(k, v)| (k.clone(), v.encode_to_vec()))
        .collect()
}

fn assert_same_records(a: &BTreeMap<String, ObjectRecords>, b: &BTreeMap<String, ObjectRecords>) {
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "objects differ"
    );
    for (o, ra) in a {
        let rb = &b[o];
        assert_eq!(ra.grasps.len(), rb.grasps.len(), "{o}: grasp record count");
        assert_eq!(ra.uses.len(), rb.uses.len(), "{o}: use record count");
        // Compared as encoded bytes: exact, and NaN fields (no hull, no U_g) compare equal.
        assert!(
            bytes(&ra.grasps) == bytes(&rb.grasps),
            "{o}: grasp records differ"
        );
        assert!(
            bytes(&ra.uses) == bytes(&rb.uses),
            "{o}: use records differ"
        );
        assert!(bytes(&ra.errors) == bytes(&rb.errors), "{o}: errors differ");
    }
}

fn total_grasps(r: &BTreeMap<String, ObjectRecords>) -> usize {
    r.values().map(|x| x.grasps.len()).sum()
}

#[test]
fn one_worker_and_two_workers_write_the_same_records() {
    let dir = scratch("workers");
    let cfg = write_config(&dir, CONFIG);
    generate(&cfg, &dir.join("w1"), 1);
    generate(&cfg, &dir.join("w2"), 2);
    let (a, b) = (records(&dir.join("w1")), records(&dir.join("w2")));
    assert!(total_grasps(&a) > 0, "no grasp records at all");
    assert_same_records(&a, &b);
    // Balance (thesis 5.3.4): per unit, logged unstable grasps never outnumber stable ones.
    for r in a.values() {
        let fc = r.grasps.values().filter(|g| g.force_closure).count();
        let unstable = r.grasps.len() - fc;
        assert!(unstable <= fc, "{unstable} unstable logged for {fc} stable");
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("w2/manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["objects"]["mug"]["samples"], 240);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigkill_and_resume_end_with_the_uninterrupted_records() {
    let dir = scratch("resume");
    let cfg = write_config(&dir, CONFIG);
    let full = dir.join("full");
    generate(&cfg, &full, 2);
    let run = dir.join("killed");
    let mut first = true;
    // Kill at fixed, varied moments: early, mid-unit, late.
    for delay_ms in [400u64, 1300, 700, 2100] {
        let mut args = vec!["generate".to_string()];
        if first {
            args.extend([
                "--config".into(),
                cfg.display().to_string(),
                "--out".into(),
                run.display().to_string(),
                "--workers".into(),
                "2".into(),
            ]);
        } else {
            args.extend(["--resume".into(), run.display().to_string()]);
        }
        let mut child = Command::new(BIN)
            .args(&args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(delay_ms));
        let finished = child.try_wait().unwrap().is_some();
        if !finished {
            child.kill().unwrap(); // SIGKILL
        }
        child.wait().unwrap();
        first = false;
        // Orphaned workers notice the closed pipe and exit.
        std::thread::sleep(Duration::from_millis(300));
    }
    ok(&tg(&["generate", "--resume", run.to_str().unwrap()]));
    assert_same_records(&records(&full), &records(&run));
    // Merged files: one per object, sample order, nothing twice.
    let merged = ok(&tg(&["merge", run.to_str().unwrap(), "--json"]));
    let m: serde_json::Value = serde_json::from_str(&merged).unwrap();
    let full_records = records(&full);
    for (o, r) in &full_records {
        assert_eq!(
            m[o]["grasp_records"].as_u64().unwrap() as usize,
            r.grasps.len(),
            "{o}"
        );
        let file = run.join("merged").join(format!("{o}.mcap"));
        let c = tg_gen::shard::read_shard(&file).unwrap();
        assert!(c.complete && c.damaged.is_empty());
        let idx: Vec<u64> = c.grasps.iter().map(|g| g.sample_index).collect();
        assert!(
            idx.windows(2).all(|w| w[0] < w[1]),
            "{o}: not in sample order"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ctrl_c_closes_every_shard_and_resume_finishes_the_run() {
    let dir = scratch("sigint");
    let cfg = write_config(&dir, CONFIG);
    let full = dir.join("full");
    generate(&cfg, &full, 2);
    let run = dir.join("run");
    // SIGINT to the supervisor alone, as a terminal's Ctrl-C would deliver it to it.
    let status = interrupted_generate(&cfg, &run, 1);
    assert!(status.success(), "{status:?}");
    let mut unfinished = 0;
    for f in shard_files(&run).unwrap().into_values().flatten() {
        let c = tg_gen::shard::read_shard(&f).unwrap();
        assert!(c.damaged.is_empty(), "{}: {:?}", f.display(), c.damaged);
        unfinished += usize::from(!c.complete);
    }
    assert_eq!(unfinished, 0, "every shard has its footer");
    ok(&tg(&["generate", "--resume", run.to_str().unwrap()]));
    assert_same_records(&records(&full), &records(&run));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn one_interrupt_delivered_twice_still_closes_the_run() {
    // `timeout -s INT` signals the process and then its group, so the supervisor gets
    // SIGINT twice within microseconds: one interrupt, not the second Ctrl-C that leaves
    // at once without a manifest.
    let dir = scratch("sigint-twice");
    let cfg = write_config(&dir, CONFIG);
    let run = dir.join("run");
    let status = interrupted_generate(&cfg, &run, 2);
    assert!(status.success(), "{status:?}");
    assert!(run.join("manifest.json").is_file(), "no manifest");
    for f in shard_files(&run).unwrap().into_values().flatten() {
        let c = tg_gen::shard::read_shard(&f).unwrap();
        assert!(c.damaged.is_empty() && c.complete, "{}", f.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn watchdog_replaces_hung_and_aborting_workers_and_loses_nothing() {
    let dir = scratch("watchdog");
    let cfg = write_config(&dir, CONFIG);
    let clean = dir.join("clean");
    generate(&cfg, &clean, 2);
    let faulty = dir.join("faulty");
    let t0 = Instant::now();
    let out = generate_cmd(&cfg, &faulty, 2)
        .env(
            "TGRASP_FAULT",
            "hang:mug:37,abort:hammer:130,hang:chess_pawn:200",
        )
        .output()
        .unwrap();
    let wall = t0.elapsed();
    ok(&out);
    assert_same_records(&records(&clean), &records(&faulty));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(faulty.join("manifest.json")).unwrap())
            .unwrap();
    let pool = &manifest["runs"][0]["pool"];
    assert_eq!(pool["watchdog_kills"], 2, "{pool}");
    assert_eq!(pool["worker_deaths"], 1, "{pool}");
    // Each hang is noticed within the 2 s timeout plus 1 s, measured from the moment the
    // fault fired (its marker file) to the first kill the supervisor logged after it.
    let kills: Vec<f64> = pool["watchdog_events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k["at_unix_s"].as_f64().unwrap())
        .collect();
    let mut hangs = 0;
    for e in std::fs::read_dir(faulty.join("faults")).unwrap() {
        let e = e.unwrap();
        if !e.file_name().to_string_lossy().starts_with("hang-") {
            continue;
        }
        hangs += 1;
        let fired = e
            .metadata()
            .unwrap()
            .modified()
            .unwrap()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_secs_f64();
        let killed = kills
            .iter()
            .copied()
            .filter(|&k| k >= fired - 0.05)
            .fold(f64::INFINITY, f64::min);
        assert!(
            killed - fired <= 3.0,
            "hang fired at {fired}, killed at {killed}"
        );
    }
    assert_eq!(hangs, 2);
    assert!(wall < Duration::from_secs(120));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_panicking_sample_is_recorded_and_counted() {
    let dir = scratch("panic");
    let cfg = write_config(&dir, CONFIG);
    let run = dir.join("run");
    let out = generate_cmd(&cfg, &run, 1)
        .env("TGRASP_FAULT", "panic:mug:5")
        .output()
        .unwrap();
    ok(&out);
    let r = records(&run);
    let e = &r["mug"].errors;
    assert_eq!(e.len(), 1);
    assert_eq!(e[&5].kind, "panic");
    assert!(e[&5].message.contains("injected fault"));
    let inspect: serde_json::Value =
        serde_json::from_str(&ok(&tg(&["inspect", run.to_str().unwrap(), "--json"]))).unwrap();
    assert_eq!(inspect["objects"]["mug"]["counts"]["errors"], 1);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The largest shard of the run: the one with the most chunks to damage.
fn largest_shard(run: &Path) -> PathBuf {
    let mut files: Vec<PathBuf> = shard_files(run).unwrap().into_values().flatten().collect();
    files.sort_by_key(|f| std::fs::metadata(f).unwrap().len());
    files.pop().unwrap()
}

/// Byte offsets of a finished shard's data chunks (after the definitions chunk), from
/// the records' own framing.
fn data_chunks(bytes: &[u8]) -> Vec<usize> {
    let mut at = 8;
    let mut out = Vec::new();
    while bytes[at] != 0x0F {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 {
            out.push(at);
        }
        at += 9 + len;
    }
    out.remove(0);
    out
}

#[test]
fn truncated_and_bit_flipped_shards_are_reported_and_intact_chunks_kept() {
    let dir = scratch("damage");
    let cfg = write_config(&dir, CONFIG);
    let run = dir.join("run");
    generate(&cfg, &run, 2);
    let undamaged = records(&run);
    let shard = largest_shard(&run);
    let bytes = std::fs::read(&shard).unwrap();
    let intact = tg_gen::shard::read_shard(&shard).unwrap();
    assert!(intact.complete && intact.damaged.is_empty());
    assert!(intact.chunks.len() >= 4, "{} chunks", intact.chunks.len());

    let chunks = data_chunks(&bytes);
    assert!(chunks.len() >= 4, "{} data chunks", chunks.len());
    let middle = chunks[chunks.len() / 2];
    // Truncated inside a middle chunk: a complete prefix, the rest reported as cut off.
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..middle + 30]).unwrap();
    let c = tg_gen::shard::read_shard(&cut).unwrap();
    assert!(!c.complete);
    assert_eq!(c.damaged.len(), 1, "{:?}", c.damaged);
    assert!(
        !c.grasps.is_empty() && c.grasps.len() < intact.grasps.len(),
        "{} of {} grasps kept: {:?}",
        c.grasps.len(),
        intact.grasps.len(),
        c.damaged
    );
    assert!(
        c.grasps
            .iter()
            .zip(&intact.grasps)
            .all(|(a, b)| prost::Message::encode_to_vec(a) == prost::Message::encode_to_vec(b))
    );

    // One flipped bit inside a middle data chunk: that chunk is damaged, the rest kept.
    let mut flipped = bytes.clone();
    // Inside the chunk's compressed records (past its 40-odd-byte header).
    let at = middle + 9 + 60;
    flipped[at] ^= 0x10;
    let fp = dir.join("flipped.mcap");
    std::fs::write(&fp, &flipped).unwrap();
    let f = tg_gen::shard::read_shard(&fp).unwrap();
    assert_eq!(f.damaged.len(), 1, "{:?}", f.damaged);
    let d = &f.damaged[0];
    assert!(
        d.start_byte <= at as u64 && (at as u64) < d.end_byte,
        "{d:?}"
    );
    let (lo, hi) = d.samples.expect("the lost sample range is known");
    assert!(lo < hi && hi != u64::MAX, "{d:?}");
    // Every record outside the lost range survives.
    let want: Vec<Vec<u8>> = intact
        .grasps
        .iter()
        .filter(|g| g.sample_index < lo || g.sample_index >= hi)
        .map(prost::Message::encode_to_vec)
        .collect();
    let got: Vec<Vec<u8>> = f.grasps.iter().map(prost::Message::encode_to_vec).collect();
    assert!(got == want, "records outside the lost range changed");

    // inspect and merge report both, and keep going.
    for p in [&cut, &fp] {
        let v: serde_json::Value =
            serde_json::from_str(&ok(&tg(&["inspect", p.to_str().unwrap(), "--json"]))).unwrap();
        let objects = v["objects"].as_object().unwrap();
        let o = objects.values().next().unwrap();
        assert_eq!(o["damaged"].as_array().unwrap().len(), 1, "{v}");
    }
    std::fs::copy(&fp, &shard).unwrap();
    let merged: serde_json::Value =
        serde_json::from_str(&ok(&tg(&["merge", run.to_str().unwrap(), "--json"]))).unwrap();
    let object = shard
        .parent()
        .unwrap()
        .file_name()
        .unwrap()
        .to_str()
        .unwrap();
    assert_eq!(merged[object]["damaged"].as_array().unwrap().len(), 1);

    // Resume computes the lost samples again into a part of their own: the records are
    // then exactly the undamaged run's, and a second resume finds nothing to do.
    let parts = |run: &Path| {
        shard_files(run)
            .unwrap()
            .values()
            .map(Vec::len)
            .sum::<usize>()
    };
    let repaired = || {
        let v: serde_json::Value =
            serde_json::from_str(&ok(&tg(&["inspect", run.to_str().unwrap(), "--json"]))).unwrap();
        let damaged = v["objects"][object]["damaged"].as_array().unwrap().clone();
        assert_eq!(damaged.len(), 1, "{v}");
        damaged[0]["repaired"].as_bool().unwrap()
    };
    assert!(!repaired());
    let before = parts(&run);
    ok(&tg(&["generate", "--resume", run.to_str().unwrap()]));
    assert_eq!(parts(&run), before + 1, "one repair part");
    assert_same_records(&undamaged, &records(&run));
    assert!(repaired());
    ok(&tg(&["generate", "--resume", run.to_str().unwrap()]));
    assert_eq!(parts(&run), before + 1, "the hole is repaired once");

    // A damaged first chunk: the part's metadata holds the counters it started from.
    let mut first = std::fs::read(&shard).unwrap();
    let at = data_chunks(&first)[0] + 9 + 60;
    first[at] ^= 0x10;
    std::fs::write(&shard, &first).unwrap();
    let f = tg_gen::shard::read_shard(&shard).unwrap();
    assert_eq!(f.damaged.len(), 2, "{:?}", f.damaged);
    ok(&tg(&["generate", "--resume", run.to_str().unwrap()]));
    assert_eq!(parts(&run), before + 2, "the first chunk is computed again");
    assert_same_records(&undamaged, &records(&run));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn best_and_export_read_the_run() {
    let dir = scratch("best");
    let cfg = write_config(&dir, CONFIG);
    let run = dir.join("run");
    generate(&cfg, &run, 2);
    let r = records(&run);
    let viable: usize = r
        .values()
        .map(|x| x.grasps.values().filter(|g| g.viable).count())
        .sum();
    assert!(viable > 0, "no viable grasp to rank");
    let v: serde_json::Value = serde_json::from_str(&ok(&tg(&[
        "best",
        run.to_str().unwrap(),
        "--task",
        "pick",
        "-k",
        "3",
        "--json",
    ])))
    .unwrap();
    for (o, list) in v["objects"].as_object().unwrap() {
        let list = list.as_array().unwrap();
        assert!(list.len() <= 3);
        let scores: Vec<f64> = list.iter().map(|x| x["score"].as_f64().unwrap()).collect();
        assert!(scores.windows(2).all(|w| w[0] >= w[1]), "{o}: {scores:?}");
        for x in list {
            // pick = -sum E_h (Alg. 4).
            let s = x["score"].as_f64().unwrap();
            let e = x["metrics"]["E_h_sum"].as_f64().unwrap();
            assert!((s + e).abs() <= 1e-9 * e.abs().max(1.0), "{o}: {s} vs {e}");
        }
    }
    let bad = tg(&["best", run.to_str().unwrap(), "--task", "juggle"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("juggle"));

    let out = dir.join("graspgen");
    ok(&tg(&[
        "export",
        run.to_str().unwrap(),
        "--format",
        "graspgen",
        "--out",
        out.to_str().unwrap(),
    ]));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("grasp_data/mug.json")).unwrap())
            .unwrap();
    let t = doc["grasps"]["transforms"].as_array().unwrap();
    let s = doc["grasps"]["object_in_gripper"].as_array().unwrap();
    assert_eq!(t.len(), r["mug"].grasps.len());
    assert_eq!(t.len(), s.len());
    assert_eq!(doc["object"]["file"], "meshes/mug.obj");
    assert!(out.join("meshes/mug.obj").is_file());
    // Rotation blocks are orthonormal.
    for m in t {
        let m: Vec<Vec<f64>> = serde_json::from_value(m.clone()).unwrap();
        for row in m.iter().take(3) {
            let n: f64 = row.iter().take(3).map(|v| v * v).sum();
            assert!((n - 1.0).abs() < 1e-9);
        }
        assert_eq!(m[3], vec![0.0, 0.0, 0.0, 1.0]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_configs_name_the_key_and_resume_needs_a_run() {
    let dir = scratch("badcfg");
    let cfg = write_config(&dir, "sead = 3\n");
    let out = tg(&["generate", "--config", cfg.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sead") && err.contains("run.toml"), "{err}");
    let out = tg(&[
        "generate",
        "--resume",
        dir.join("nothing").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no run here"));
    let cfg = write_config(&dir, "[[objects]]\npath = \"/no/such/mesh.off\"\n");
    let out = tg(&[
        "generate",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/no/such/mesh.off"));
    let _ = std::fs::remove_dir_all(&dir);
}

//! A worker process (`tg-gen worker`, started by the supervisor): evaluates the work
//! units it is handed on a rayon pool and writes their shards (thesis 5.3.4, 5.4).
//!
//! Per unit part, samples run in small parallel batches; their records are applied in
//! sample-index order, so the balance decision (log a non-force-closure grasp only
//! while fewer have been logged than force-closure ones) is the same whatever the
//! thread count. A commit closes the shard's chunk with a progress marker.
//!
//! The worker ignores Ctrl-C (the supervisor stops it in order) and exits at once when
//! its stdin closes: a supervisor that died must not leave workers writing shards.

use std::collections::HashMap;
use std::io::{BufRead as _, Write as _};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use rayon::prelude::*;
use tg_core::evaluate::{Evaluator, SampleRecord, StageTimes};

use crate::config::Config;
use crate::plan::{self, PlannedObject};
use crate::protocol::{Assignment, IoTimes, Order, Report, UnitProgress};
use crate::record::{grasp_message, pb, use_message};
use crate::shard::ShardWriter;

/// The resolved configuration a run keeps in its folder.
pub const CONFIG_FILE: &str = "config.toml";
/// Exit status of a worker whose supervisor went away.
pub const EXIT_ORPHANED: i32 = 70;
/// Test-only fault injection: `kind:object:index[,...]` with kind `hang`, `abort` or
/// `panic`; each fires once per run folder.
pub const FAULT_ENV: &str = "TGRASP_FAULT";

type Out = Arc<Mutex<std::io::Stdout>>;

fn send(out: &Out, report: &Report) {
    let Ok(line) = serde_json::to_string(report) else {
        return;
    };
    let mut o = match out.lock() {
        Ok(o) => o,
        Err(p) => p.into_inner(),
    };
    // A closed pipe means the supervisor is gone.
    if writeln!(o, "{line}").and_then(|()| o.flush()).is_err() {
        std::process::exit(EXIT_ORPHANED);
    }
}

/// One planned fault.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Fault {
    kind: String,
    object: String,
    index: u64,
}

fn parse_faults(spec: &str) -> Vec<Fault> {
    spec.split(',')
        .filter_map(|f| {
            let mut it = f.trim().splitn(3, ':');
            let kind = it.next()?.to_string();
            let object = it.next()?.to_string();
            let index = it.next()?.parse().ok()?;
            Some(Fault {
                kind,
                object,
                index,
            })
        })
        .collect()
}

/// Fires the fault planned for (object, index), once per run folder.
fn maybe_fault(run_dir: &Path, faults: &[Fault], object: &str, index: u64) {
    for f in faults {
        if f.object != object || f.index != index {
            continue;
        }
        let dir = run_dir.join("faults");
        let _ = std::fs::create_dir_all(&dir);
        let marker = dir.join(format!("{}-{}-{}", f.kind, f.object, f.index));
        if std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&marker)
            .is_err()
        {
            continue;
        }
        match f.kind.as_str() {
            "hang" => loop {
                std::thread::sleep(Duration::from_secs(3600));
            },
            "abort" => std::process::abort(),
            "panic" => panic!("injected fault at {object}:{index}"),
            _ => {}
        }
    }
}

/// What one sample gave.
enum Outcome {
    Sample(Box<SampleRecord>, [f64; 6]),
    Failed { kind: &'static str, message: String },
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic with a non-string payload".to_string()
    }
}

/// Peak resident set size of this process (bytes), from /proc where there is one.
pub fn peak_rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

struct Worker {
    run_dir: PathBuf,
    config: Config,
    objects: Vec<PlannedObject>,
    hand: tg_core::hand::Hand,
    hand_text: String,
    labels: Vec<String>,
    evaluators: HashMap<usize, Evaluator>,
    pool: rayon::ThreadPool,
    threads: usize,
    faults: Vec<Fault>,
    done: Arc<AtomicU64>,
    out: Out,
}

/// Runs a worker process on the run folder `run_dir` with `threads` threads.
pub fn run(run_dir: &Path, threads: usize) -> anyhow::Result<()> {
    // Ctrl-C reaches the whole process group; only the supervisor acts on it.
    ctrlc::set_handler(|| {}).context("cannot install the Ctrl-C handler")?;
    let out: Out = Arc::new(Mutex::new(std::io::stdout()));
    let setup = || -> anyhow::Result<Worker> {
        let config = Config::from_file(&run_dir.join(CONFIG_FILE))?;
        let objects = plan::objects(&config)?;
        let (hand, hand_text) = plan::hand(&config)?;
        let labels = plan::score_labels(&config)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .build()?;
        Ok(Worker {
            run_dir: run_dir.to_path_buf(),
            config,
            objects,
            hand,
            hand_text,
            labels,
            evaluators: HashMap::new(),
            pool,
            threads: threads.max(1),
            faults: std::env::var(FAULT_ENV)
                .map(|s| parse_faults(&s))
                .unwrap_or_default(),
            done: Arc::new(AtomicU64::new(0)),
            out: out.clone(),
        })
    };
    let result = setup().and_then(|mut worker| {
        send(
            &out,
            &Report::Ready {
                pid: std::process::id(),
            },
        );
        let orders = spawn_stdin_reader();
        spawn_heartbeat(out.clone(), worker.done.clone());
        while let Ok(order) = orders.recv() {
            match order {
                Order::Stop => break,
                Order::Assign(a) => {
                    if worker.run_unit(&a, &orders)? {
                        break;
                    }
                }
            }
        }
        Ok(())
    });
    if let Err(e) = &result {
        send(
            &out,
            &Report::Failed {
                message: format!("{e:#}"),
            },
        );
    }
    result
}

fn spawn_stdin_reader() -> Receiver<Order> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let stdin = std::io::stdin();
        for line in stdin.lock().lines() {
            let Ok(line) = line else { break };
            match serde_json::from_str::<Order>(&line) {
                Ok(order) => {
                    if tx.send(order).is_err() {
                        return;
                    }
                }
                Err(e) => tracing::error!("worker: bad order `{line}`: {e}"),
            }
        }
        // The supervisor is gone: stop now, leaving every shard as the last commit left it.
        std::process::exit(EXIT_ORPHANED);
    });
    rx
}

fn spawn_heartbeat(out: Out, done: Arc<AtomicU64>) {
    std::thread::spawn(move || {
        loop {
            std::thread::sleep(Duration::from_millis(250));
            send(
                &out,
                &Report::Heartbeat {
                    done: done.load(Ordering::Relaxed),
                },
            );
        }
    });
}

impl Worker {
    fn evaluator(&mut self, object: usize) -> anyhow::Result<&Evaluator> {
        if !self.evaluators.contains_key(&object) {
            let o = self
                .objects
                .get(object)
                .with_context(|| format!("no object #{object} in the plan"))?;
            let ev = plan::evaluator(&self.config, o, &self.hand)?;
            self.evaluators.insert(object, ev);
        }
        self.evaluators
            .get(&object)
            .context("evaluator cache lost an entry")
    }

    fn metadata(
        &self,
        a: &Assignment,
        ev: &Evaluator,
    ) -> std::collections::BTreeMap<String, String> {
        let o = &self.objects[a.object];
        let mass = ev.mass();
        let c = mass.center_of_mass;
        let mut m = std::collections::BTreeMap::new();
        let mut put = |k: &str, v: String| {
            m.insert(k.to_string(), v);
        };
        put("object", o.name.clone());
        put("source", o.source.clone());
        put("scale", format!("{:?}", o.scale));
        put("split", o.split.clone().unwrap_or_default());
        put("density_kg_m3", o.density_kg_m3.to_string());
        put("mass_kg", mass.mass_kg.to_string());
        put("center_of_mass_m", format!("[{}, {}, {}]", c.x, c.y, c.z));
        put("max_radius_m", mass.max_radius_m.to_string());
        put("triangles", ev.mesh().tri.triangles.len().to_string());
        put("hand", self.config.hand.clone());
        put("hand_description", self.hand_text.clone());
        put(
            "tasks",
            serde_json::to_string(&self.labels).unwrap_or_default(),
        );
        put("seed", self.config.seed.to_string());
        put("unit", a.unit.to_string());
        put("part", a.part.to_string());
        put("start_index", a.start.to_string());
        put("end_index", a.end.to_string());
        put("resumed_at", a.from.next_index.to_string());
        // The counters the part starts from: a damaged first chunk can be computed again.
        put(
            "resumed_from",
            serde_json::to_string(&a.from).unwrap_or_default(),
        );
        put("config", self.config.to_toml().unwrap_or_default());
        put("tgrasp_version", env!("CARGO_PKG_VERSION").to_string());
        put(
            "record_schemas",
            "tgrasp.v1 (proto/tgrasp/v1/records.proto)".to_string(),
        );
        m
    }

    /// Runs one unit part; `Ok(true)` when a stop order ended it early.
    fn run_unit(&mut self, a: &Assignment, orders: &Receiver<Order>) -> anyhow::Result<bool> {
        self.evaluator(a.object)?;
        let ev = &self.evaluators[&a.object];
        let object = self.objects[a.object].name.clone();
        let dir = plan::shard_dir(&self.run_dir, &object);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let path = plan::shard_path(&self.run_dir, &object, a.unit, a.part);
        let meta = self.metadata(a, ev);
        let mut state = a.from;
        let marker = |s: &UnitProgress| s.to_pb(&object, a.unit, a.start, a.end);
        let mut shard = ShardWriter::create(&path, &meta, Some(&marker(&state)))?;
        let batch = if a.isolate {
            1
        } else {
            (self.threads as u64 * 4)
                .min(self.config.commit_samples)
                .max(1)
        };
        let seed = self.config.seed;
        let mut stages = StageTimes::default();
        let mut io = IoTimes::default();
        let (mut grasps, mut uses) = (0u64, 0u64);
        let mut since_commit = 0u64;
        let mut last_commit = Instant::now();
        let mut stopped = false;
        let mut i = state.next_index;
        while i < a.end {
            let j = (i + batch).min(a.end);
            let run_dir = &self.run_dir;
            let faults = &self.faults;
            let done = &self.done;
            let skip = &a.skip;
            let results: Vec<(u64, Outcome, StageTimes, f64)> = self.pool.install(|| {
                (i..j)
                    .into_par_iter()
                    .map(|idx| {
                        let t = Instant::now();
                        let mut times = StageTimes::default();
                        let outcome = if skip.contains(&idx) {
                            Outcome::Failed {
                                kind: "crash",
                                message:
                                    "the sample crashed or hung its worker repeatedly; skipped"
                                        .to_string(),
                            }
                        } else {
                            match std::panic::catch_unwind(AssertUnwindSafe(|| {
                                maybe_fault(run_dir, faults, &object, idx);
                                ev.evaluate_sample_timed(seed, idx, &mut times)
                            })) {
                                Ok(Ok(rec)) => {
                                    Outcome::Sample(Box::new(rec), ev.sample_point(seed, idx))
                                }
                                Ok(Err(e)) => Outcome::Failed {
                                    kind: "error",
                                    message: e.to_string(),
                                },
                                Err(p) => Outcome::Failed {
                                    kind: "panic",
                                    message: panic_message(p.as_ref()),
                                },
                            }
                        };
                        done.fetch_add(1, Ordering::Relaxed);
                        (idx, outcome, times, t.elapsed().as_secs_f64())
                    })
                    .collect()
            });
            for (idx, outcome, times, busy) in results {
                stages.add(&times);
                state.busy_s += busy;
                match outcome {
                    Outcome::Sample(rec, x) => {
                        let g = &rec.grasp;
                        if g.viable {
                            state.viable += 1;
                        }
                        // thesis 5.3.4: every stable grasp is logged, unstable ones only
                        // while fewer of them than stable ones are in the data.
                        let log = if g.force_closure {
                            state.force_closure += 1;
                            true
                        } else if state.unstable_logged < state.force_closure {
                            state.unstable_logged += 1;
                            true
                        } else {
                            false
                        };
                        if log {
                            let t = Instant::now();
                            let gm = grasp_message(&object, idx, &x, g);
                            let ums: Vec<pb::Use> =
                                rec.uses.iter().map(|u| use_message(idx, u)).collect();
                            let t2 = Instant::now();
                            io.encode_s += (t2 - t).as_secs_f64();
                            shard.grasp(&gm)?;
                            for u in &ums {
                                shard.use_record(u)?;
                            }
                            io.write_s += t2.elapsed().as_secs_f64();
                            grasps += 1;
                            uses += ums.len() as u64;
                        }
                    }
                    Outcome::Failed { kind, message } => {
                        state.errors += 1;
                        tracing::warn!("{object}:{idx}: {kind}: {message}");
                        shard.error(&pb::SampleError {
                            object: object.clone(),
                            sample_index: idx,
                            kind: kind.to_string(),
                            message,
                        })?;
                    }
                }
            }
            since_commit += j - i;
            i = j;
            state.next_index = i;
            match orders.try_recv() {
                Ok(Order::Stop) | Err(TryRecvError::Disconnected) => stopped = true,
                Ok(Order::Assign(_)) => {
                    tracing::error!("worker: an assignment arrived while busy; ignored");
                }
                Err(TryRecvError::Empty) => {}
            }
            let due = a.isolate
                || since_commit >= self.config.commit_samples
                || last_commit.elapsed().as_secs_f64() >= self.config.commit_seconds;
            if stopped || due || i == a.end {
                let t = Instant::now();
                shard.commit(&marker(&state))?;
                io.write_s += t.elapsed().as_secs_f64();
                since_commit = 0;
                last_commit = Instant::now();
                send(
                    &self.out,
                    &Report::Committed {
                        object: a.object,
                        unit: a.unit,
                        progress: state,
                        grasps,
                        uses,
                    },
                );
            }
            if stopped {
                break;
            }
        }
        let t = Instant::now();
        shard.finish()?;
        io.write_s += t.elapsed().as_secs_f64();
        send(
            &self.out,
            &Report::Finished {
                object: a.object,
                unit: a.unit,
                progress: state,
                stages,
                io,
                peak_rss_bytes: peak_rss_bytes(),
            },
        );
        Ok(stopped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_specs_parse() {
        let f = parse_faults("hang:mug:17, abort:hammer:3,bad,panic:x:y");
        assert_eq!(f.len(), 2);
        assert_eq!(
            f[0],
            Fault {
                kind: "hang".into(),
                object: "mug".into(),
                index: 17
            }
        );
        assert_eq!(f[1].object, "hammer");
    }
}

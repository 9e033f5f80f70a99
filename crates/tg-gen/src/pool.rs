//! The supervisor: a pool of worker processes with a watchdog (thesis 5.4).
//!
//! Processes are the unit of fault isolation: a hung thread cannot be killed, a hung
//! process can. The supervisor hands each worker one work unit part at a time, always
//! from the object with the least data assigned so far (thesis 5.4.2). A worker that
//! exits, or whose sample counter does not move for the watchdog timeout, is killed and
//! replaced; its unit resumes from the last commit in its shard as a new part (the
//! samples after it are recomputed, identical thanks to the counter-based streams). A
//! unit that fails twice at the same sample is rerun one sample per commit, and a
//! sample that then fails a third time is skipped and recorded as a `crash` error.
//! On resume, samples lost to a damaged chunk between two intact ones (a flipped bit
//! on disk) are computed again into a part of their own, from the counters the intact
//! chunk before them closes with (for a part's first chunk, the counters its metadata
//! records as `resumed_from`); a part whose chunks cover the hole marks it repaired.
//! Part numbers are handed out when a part is assigned, so no two parts share a file.

use std::collections::BTreeMap;
use std::io::{BufRead as _, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender};
use std::time::{Duration, Instant};

use anyhow::{Context as _, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use tg_core::evaluate::StageTimes;

use crate::config::Config;
use crate::plan::{self, PlannedObject};
use crate::protocol::{Assignment, IoTimes, Order, Report, UnitProgress};
use crate::scan;
use crate::shard::read_shard;

/// How a pool run ended.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PoolOutcome {
    /// Whether a Ctrl-C or the time budget stopped it before every unit was done.
    pub stopped_early: bool,
    /// Workers killed by the watchdog.
    pub watchdog_kills: u64,
    /// Workers that exited unexpectedly (crash, abort, kill from outside).
    pub worker_deaths: u64,
    /// Every watchdog kill, when and of what.
    pub watchdog_events: Vec<WatchdogEvent>,
    /// Samples skipped after crashing or hanging their worker repeatedly.
    pub skipped_samples: Vec<(String, u64)>,
    /// Wall-clock seconds of the pool.
    pub wall_s: f64,
    /// Stage times summed over all finished parts.
    pub stages: StageTimes,
    /// Encoding and writing times summed over all finished parts.
    pub io: IoTimes,
    /// The largest peak RSS a worker reported (bytes).
    pub peak_rss_bytes: u64,
    /// Worker processes and threads per worker.
    pub shape: (usize, usize),
}

/// One watchdog kill.
#[derive(Debug, Clone, Serialize)]
pub struct WatchdogEvent {
    /// Worker slot.
    pub worker: usize,
    /// Its process id.
    pub pid: u32,
    /// The object and unit it was on.
    pub object: Option<String>,
    /// The unit.
    pub unit: Option<u64>,
    /// When it was killed (s since the epoch).
    pub at_unix_s: f64,
    /// Seconds since it last made progress.
    pub silent_s: f64,
}

fn unix_now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// A unit the supervisor knows about.
#[derive(Debug, Clone)]
struct Unit {
    object: usize,
    unit: u64,
    start: u64,
    end: u64,
    progress: UnitProgress,
    /// The part it writes: given out when it is assigned, so parts never collide.
    part: u32,
    failures: (u64, u32),
    isolate: bool,
    skip: Vec<u64>,
}

impl Unit {
    fn assignment(&self) -> Assignment {
        Assignment {
            object: self.object,
            unit: self.unit,
            part: self.part,
            start: self.start,
            end: self.end,
            from: self.progress,
            isolate: self.isolate,
            skip: self.skip.clone(),
        }
    }
}

/// What a worker's reader thread saw; the serial tells a replaced worker's late news
/// from its successor's.
enum Event {
    Report(usize, u64, Report),
    Exited(usize, u64),
}

struct Handle {
    serial: u64,
    child: Child,
    stdin: Option<ChildStdin>,
    unit: Option<Unit>,
    done: u64,
    moved_at: Instant,
    ready: bool,
    stopping: bool,
    alive: bool,
}

impl Handle {
    fn order(&mut self, order: &Order) -> bool {
        let Some(stdin) = self.stdin.as_mut() else {
            return false;
        };
        let Ok(line) = serde_json::to_string(order) else {
            return false;
        };
        writeln!(stdin, "{line}")
            .and_then(|()| stdin.flush())
            .is_ok()
    }
}

fn spawn_worker(
    run_dir: &Path,
    threads: usize,
    id: usize,
    serials: &mut u64,
    tx: &Sender<Event>,
) -> anyhow::Result<Handle> {
    let serial = *serials;
    *serials += 1;
    let exe = std::env::current_exe().context("cannot find the tg-gen executable")?;
    let mut child = Command::new(exe)
        .arg("worker")
        .arg("--run")
        .arg(run_dir)
        .arg("--threads")
        .arg(threads.to_string())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("cannot start a worker process")?;
    let stdout = child.stdout.take().context("worker has no stdout")?;
    let stdin = child.stdin.take();
    let tx = tx.clone();
    std::thread::spawn(move || {
        let reader = std::io::BufReader::new(stdout);
        for line in reader.lines() {
            let Ok(line) = line else { break };
            match serde_json::from_str::<Report>(&line) {
                Ok(r) => {
                    if tx.send(Event::Report(id, serial, r)).is_err() {
                        return;
                    }
                }
                Err(_) => tracing::warn!("worker {id}: unexpected output `{line}`"),
            }
        }
        let _ = tx.send(Event::Exited(id, serial));
    });
    Ok(Handle {
        serial,
        child,
        stdin,
        unit: None,
        done: 0,
        moved_at: Instant::now(),
        ready: false,
        stopping: false,
        alive: true,
    })
}

/// Progress display: one bar per object and a total, hidden when stderr is no terminal.
struct Bars {
    multi: MultiProgress,
    total: ProgressBar,
    objects: Vec<ProgressBar>,
}

impl Bars {
    fn new(objects: &[PlannedObject], per_object: Option<u64>, show: bool) -> Self {
        let target = if show {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        let multi = MultiProgress::with_draw_target(target);
        let style = ProgressStyle::with_template(
            "{prefix:>18} [{bar:30}] {pos}/{len} samples {msg} {per_sec} eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        let len = per_object.unwrap_or(0);
        let total = multi.add(ProgressBar::new(len.saturating_mul(objects.len() as u64)));
        total.set_style(style.clone());
        total.set_prefix("total");
        let objects = objects
            .iter()
            .map(|o| {
                let b = multi.add(ProgressBar::new(len));
                b.set_style(style.clone());
                b.set_prefix(o.name.clone());
                b
            })
            .collect();
        Self {
            multi,
            total,
            objects,
        }
    }
}

/// Runs the pool until every unit of `plan` is done, the time budget is spent, or
/// `interrupt` is raised; returns how it went.
pub fn run(
    run_dir: &Path,
    config: &Config,
    objects: &[PlannedObject],
    interrupt: Arc<AtomicBool>,
    show_progress: bool,
) -> anyhow::Result<PoolOutcome> {
    let t0 = Instant::now();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (n_workers, threads) = config.pool_shape(cores);
    let mut outcome = PoolOutcome {
        shape: (n_workers, threads),
        ..PoolOutcome::default()
    };

    // What is already on disk (resume).
    let shards = scan::scan_run(run_dir)?;
    let states = scan::unit_states(&shards);
    let units_per_object = plan::unit_count(config);
    let mut pending: Vec<Vec<Unit>> = vec![Vec::new(); objects.len()];
    let mut next_fresh: Vec<u64> = vec![0; objects.len()];
    let mut assigned: Vec<u64> = vec![0; objects.len()];
    let mut finished_samples: Vec<u64> = vec![0; objects.len()];
    // The next free part of every unit with shards.
    let mut parts: BTreeMap<(usize, u64), u32> = BTreeMap::new();
    for (k, o) in objects.iter().enumerate() {
        let mut by_unit: BTreeMap<u64, Vec<&scan::ShardSummary>> = BTreeMap::new();
        for s in shards.get(&o.name).into_iter().flatten() {
            if let Some(unit) = s.unit {
                by_unit.entry(unit).or_default().push(s);
            }
        }
        let mut u = 0;
        loop {
            if u >= units_per_object {
                break;
            }
            let Some(state) = states.get(&(o.name.clone(), u)) else {
                break;
            };
            let (start, end) = plan::unit_range(config, u);
            let progress = state.progress.unwrap_or(UnitProgress {
                next_index: start,
                ..UnitProgress::default()
            });
            assigned[k] += end - start;
            finished_samples[k] += progress.next_index.saturating_sub(start);
            parts.insert((k, u), state.next_part);
            let fresh = |progress: UnitProgress, end: u64| Unit {
                object: k,
                unit: u,
                start,
                end,
                progress,
                part: 0,
                failures: (u64::MAX, 0),
                isolate: false,
                skip: Vec::new(),
            };
            if progress.next_index < end {
                pending[k].push(fresh(progress, end));
            }
            // Samples lost to damaged chunks between intact ones are computed again
            // into a part of their own (the counters at the hole make them identical).
            let unit_parts = by_unit.get(&u).map_or(&[][..], Vec::as_slice);
            for hole in scan::open_holes(unit_parts) {
                let lost = hole.end.saturating_sub(hole.from.next_index);
                finished_samples[k] = finished_samples[k].saturating_sub(lost);
                tracing::info!(
                    "{}: unit {u}: samples {}..{} were lost to a damaged chunk: computing them again",
                    o.name,
                    hole.from.next_index,
                    hole.end
                );
                pending[k].push(fresh(hole.from, hole.end));
            }
            u += 1;
        }
        next_fresh[k] = u;
    }

    let per_object = (config.samples > 0).then_some(config.samples);
    let bars = Bars::new(objects, per_object, show_progress);
    for (k, b) in bars.objects.iter().enumerate() {
        b.set_position(finished_samples[k]);
    }
    bars.total.set_position(finished_samples.iter().sum());

    let deadline = (config.seconds > 0.0).then(|| t0 + Duration::from_secs_f64(config.seconds));
    let watchdog = Duration::from_secs_f64(config.watchdog_s);
    let (tx, rx): (Sender<Event>, Receiver<Event>) = std::sync::mpsc::channel();
    let mut workers: Vec<Handle> = Vec::new();
    let mut serials = 0u64;
    for id in 0..n_workers {
        workers.push(spawn_worker(run_dir, threads, id, &mut serials, &tx)?);
    }
    let mut stopping = false;

    let next_unit = |pending: &mut Vec<Vec<Unit>>,
                     next_fresh: &mut Vec<u64>,
                     assigned: &mut Vec<u64>|
     -> Option<Unit> {
        // thesis 5.4.2: the object with the least data gets the next unit.
        let candidates = (0..objects.len())
            .filter(|&k| !pending[k].is_empty() || next_fresh[k] < units_per_object);
        let k = candidates.min_by_key(|&k| (assigned[k], k))?;
        if !pending[k].is_empty() {
            return Some(pending[k].remove(0));
        }
        let u = next_fresh[k];
        next_fresh[k] += 1;
        let (start, end) = plan::unit_range(config, u);
        assigned[k] += end - start;
        Some(Unit {
            object: k,
            unit: u,
            start,
            end,
            progress: UnitProgress {
                next_index: start,
                ..UnitProgress::default()
            },
            part: 0,
            failures: (u64::MAX, 0),
            isolate: false,
            skip: Vec::new(),
        })
    };

    loop {
        if !stopping
            && (interrupt.load(Ordering::Relaxed) || deadline.is_some_and(|d| Instant::now() >= d))
        {
            stopping = true;
            outcome.stopped_early = true;
            for w in workers.iter_mut().filter(|w| w.alive) {
                w.stopping = true;
                w.order(&Order::Stop);
            }
        }
        // Hand out work to idle workers.
        if !stopping {
            for w in workers
                .iter_mut()
                .filter(|w| w.alive && w.ready && w.unit.is_none())
            {
                match next_unit(&mut pending, &mut next_fresh, &mut assigned) {
                    Some(mut u) => {
                        let next = parts.entry((u.object, u.unit)).or_insert(0);
                        u.part = *next;
                        *next += 1;
                        if w.order(&Order::Assign(u.assignment())) {
                            w.moved_at = Instant::now();
                            w.unit = Some(u);
                        } else {
                            pending[u.object].insert(0, u);
                        }
                    }
                    None => {
                        w.stopping = true;
                        w.order(&Order::Stop);
                    }
                }
            }
        }
        if workers.iter().all(|w| !w.alive) {
            break;
        }
        let event = rx.recv_timeout(Duration::from_millis(100));
        match event {
            Ok(Event::Report(id, serial, _)) | Ok(Event::Exited(id, serial))
                if workers[id].serial != serial => {}
            Ok(Event::Report(id, _, report)) => {
                let w = &mut workers[id];
                match report {
                    Report::Ready { .. } => {
                        w.ready = true;
                        w.moved_at = Instant::now();
                        if stopping || w.stopping {
                            w.order(&Order::Stop);
                        }
                    }
                    Report::Heartbeat { done } => {
                        if done != w.done {
                            w.done = done;
                            w.moved_at = Instant::now();
                        }
                    }
                    Report::Committed {
                        object, progress, ..
                    } => {
                        w.moved_at = Instant::now();
                        if let Some(u) = w.unit.as_mut() {
                            let gained = progress.next_index.saturating_sub(u.progress.next_index);
                            u.progress = progress;
                            bars.objects[object].inc(gained);
                            bars.total.inc(gained);
                            bars.objects[object].set_message(format!(
                                "fc {} viable {}",
                                progress.force_closure, progress.viable
                            ));
                        }
                    }
                    Report::Finished {
                        object,
                        progress,
                        stages,
                        io,
                        peak_rss_bytes,
                        ..
                    } => {
                        outcome.stages.add(&stages);
                        outcome.io.encode_s += io.encode_s;
                        outcome.io.write_s += io.write_s;
                        outcome.peak_rss_bytes = outcome.peak_rss_bytes.max(peak_rss_bytes);
                        if let Some(mut u) = w.unit.take() {
                            u.progress = progress;
                            if progress.next_index < u.end {
                                // Stopped on order: resumable later.
                                pending[object].insert(0, u);
                            } else if object < bars.objects.len() {
                                bars.objects[object].set_message(format!(
                                    "fc {} viable {}",
                                    progress.force_closure, progress.viable
                                ));
                            }
                        }
                        w.moved_at = Instant::now();
                    }
                    Report::Failed { message } => {
                        for w in workers.iter_mut() {
                            let _ = w.child.kill();
                            let _ = w.child.wait();
                        }
                        bars.multi.clear().ok();
                        bail!("worker failed: {message}");
                    }
                }
            }
            Ok(Event::Exited(id, _)) => {
                let w = &mut workers[id];
                w.alive = false;
                let status = w.child.wait().ok();
                let expected = w.stopping && w.unit.is_none();
                if !expected {
                    outcome.worker_deaths += 1;
                    tracing::warn!(
                        "worker {id} (pid {}) exited unexpectedly ({status:?})",
                        w.child.id()
                    );
                    recover(w, run_dir, objects, &mut pending, &mut outcome);
                    if !stopping || !pending.iter().all(Vec::is_empty) {
                        workers[id] = spawn_worker(run_dir, threads, id, &mut serials, &tx)?;
                        if stopping {
                            workers[id].stopping = true;
                        }
                    }
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
        // The watchdog: a busy or starting worker must move within the timeout.
        let silent: Vec<usize> = workers
            .iter()
            .enumerate()
            .filter(|(_, w)| {
                let busy = w.unit.is_some() || !w.ready;
                w.alive && busy && w.moved_at.elapsed() > watchdog
            })
            .map(|(id, _)| id)
            .collect();
        for id in silent {
            let w = &mut workers[id];
            {
                outcome.watchdog_kills += 1;
                outcome.watchdog_events.push(WatchdogEvent {
                    worker: id,
                    pid: w.child.id(),
                    object: w.unit.as_ref().map(|u| objects[u.object].name.clone()),
                    unit: w.unit.as_ref().map(|u| u.unit),
                    at_unix_s: unix_now_s(),
                    silent_s: w.moved_at.elapsed().as_secs_f64(),
                });
                tracing::warn!(
                    "worker {id} (pid {}) made no progress for {:.1} s: killed and replaced",
                    w.child.id(),
                    watchdog.as_secs_f64()
                );
                let _ = w.child.kill();
                let _ = w.child.wait();
                w.alive = false;
                w.stdin = None;
                recover(w, run_dir, objects, &mut pending, &mut outcome);
                workers[id] = spawn_worker(run_dir, threads, id, &mut serials, &tx)?;
                if stopping {
                    workers[id].stopping = true;
                }
            }
        }
        if outcome.worker_deaths + outcome.watchdog_kills > 1000 {
            for w in workers.iter_mut() {
                let _ = w.child.kill();
            }
            bail!("more than 1000 worker failures: giving up (see the log above)");
        }
    }
    bars.total.finish_and_clear();
    for b in &bars.objects {
        b.finish_and_clear();
    }
    bars.multi.clear().ok();
    outcome.wall_s = t0.elapsed().as_secs_f64();
    Ok(outcome)
}

/// Puts the unit of a dead worker back in the queue, from its shard's last commit.
fn recover(
    w: &mut Handle,
    run_dir: &Path,
    objects: &[PlannedObject],
    pending: &mut [Vec<Unit>],
    outcome: &mut PoolOutcome,
) {
    let Some(mut u) = w.unit.take() else {
        return;
    };
    let name = &objects[u.object].name;
    let path: PathBuf = plan::shard_path(run_dir, name, u.unit, u.part);
    if let Ok(c) = read_shard(&path)
        && let Some(p) = c.last_progress()
        && p.next_index >= u.progress.next_index
    {
        u.progress = UnitProgress::from_pb(p);
    }
    let at = u.progress.next_index;
    u.failures = if u.failures.0 == at {
        (at, u.failures.1 + 1)
    } else {
        (at, 1)
    };
    if u.failures.1 >= 2 {
        if u.isolate && u.failures.1 >= 3 {
            // One sample per commit and it still failed: this sample is the cause.
            tracing::error!("{name}:{at} crashed or hung its worker three times: skipped");
            outcome.skipped_samples.push((name.clone(), at));
            u.skip.push(at);
            u.isolate = false;
            u.failures = (u64::MAX, 0);
        } else {
            u.isolate = true;
        }
    }
    pending[u.object].insert(0, u);
}

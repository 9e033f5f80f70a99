//! The messages between the supervisor and its worker processes: one JSON object per
//! line, on the worker's stdin (orders) and stdout (reports).

use serde::{Deserialize, Serialize};
use tg_core::evaluate::StageTimes;

use crate::record::pb;

/// The balance counters and position of a unit part (mirrors `pb::Progress`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UnitProgress {
    /// Next sample index to evaluate.
    pub next_index: u64,
    /// Force-closure grasps so far.
    pub force_closure: u64,
    /// Non-force-closure grasps logged so far.
    pub unstable_logged: u64,
    /// Viable grasps so far.
    pub viable: u64,
    /// Failed samples so far.
    pub errors: u64,
    /// Seconds spent evaluating so far.
    pub busy_s: f64,
}

impl UnitProgress {
    /// From a stored marker.
    pub fn from_pb(p: &pb::Progress) -> Self {
        Self {
            next_index: p.next_index,
            force_closure: p.force_closure,
            unstable_logged: p.unstable_logged,
            viable: p.viable,
            errors: p.errors,
            busy_s: p.busy_s,
        }
    }

    /// As a stored marker of (object, unit) over `[start, end)`.
    pub fn to_pb(&self, object: &str, unit: u64, start: u64, end: u64) -> pb::Progress {
        pb::Progress {
            object: object.to_string(),
            unit,
            start_index: start,
            end_index: end,
            next_index: self.next_index,
            force_closure: self.force_closure,
            unstable_logged: self.unstable_logged,
            viable: self.viable,
            errors: self.errors,
            busy_s: self.busy_s,
        }
    }
}

/// One work unit part handed to a worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// Index of the object in the run plan.
    pub object: usize,
    /// The unit.
    pub unit: u64,
    /// The part (0 for a fresh unit, +1 per resumption).
    pub part: u32,
    /// The unit's first sample.
    pub start: u64,
    /// One past the unit's last sample.
    pub end: u64,
    /// Where this part starts, with the counters up to there.
    pub from: UnitProgress,
    /// Commit after every sample, on one thread: after repeated failures, so that the
    /// next one pinpoints the sample.
    pub isolate: bool,
    /// Sample indices not to evaluate (they crashed or hung their worker repeatedly);
    /// each is recorded as a `SampleError` of kind `crash`.
    pub skip: Vec<u64>,
}

/// Orders to a worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Order {
    /// Work on this unit part.
    Assign(Assignment),
    /// Finish the open chunk, close the shard and exit.
    Stop,
}

/// Time spent outside the core's evaluation, per unit part.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct IoTimes {
    /// Building protobuf messages from records.
    pub encode_s: f64,
    /// Serialising and writing them (including zstd chunks).
    pub write_s: f64,
}

/// Reports from a worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Report {
    /// Started and ready for work.
    Ready {
        /// Its process id.
        pid: u32,
    },
    /// Alive; `done` samples evaluated since it started.
    Heartbeat {
        /// Samples evaluated so far (all units).
        done: u64,
    },
    /// A chunk of the current part is on disk.
    Committed {
        /// The object.
        object: usize,
        /// The unit.
        unit: u64,
        /// Counters at the commit.
        progress: UnitProgress,
        /// Grasp records written so far in this part.
        grasps: u64,
        /// Use records written so far in this part.
        uses: u64,
    },
    /// The part is finished (unit done, or stopped on order) and its shard closed.
    Finished {
        /// The object.
        object: usize,
        /// The unit.
        unit: u64,
        /// Counters at the end.
        progress: UnitProgress,
        /// Stage times of the part's samples.
        stages: StageTimes,
        /// Encoding and writing time.
        io: IoTimes,
        /// Peak resident memory of the worker (bytes; 0 where unknown).
        peak_rss_bytes: u64,
    },
    /// A failure the run cannot go on with (bad object file, unwritable folder).
    Failed {
        /// What went wrong.
        message: String,
    },
}

//! The shard records: the protobuf messages of `proto/tgrasp/v1/records.proto` and
//! their conversion from the core's evaluation records.

use tg_core::evaluate::{GraspRecord, UseRecord};
use tg_core::grasp::GraspStatus;
use tg_core::lp::LpStatus;
use tg_core::metrics::{EpsilonStatus, MetricVector};
use tg_core::sample::Pose;

/// The generated protobuf types (package `tgrasp.v1`).
#[allow(missing_docs, clippy::doc_markdown)]
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/tgrasp.v1.rs"));
}

/// The binary `FileDescriptorSet` of the record schemas, embedded in every shard.
pub const FILE_DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/records.fds"));

/// Fully qualified schema name of grasp records.
pub const GRASP_SCHEMA: &str = "tgrasp.v1.Grasp";
/// Fully qualified schema name of use records.
pub const USE_SCHEMA: &str = "tgrasp.v1.Use";

fn pose(p: &Pose) -> pb::Pose {
    let q = p.orientation.quaternion();
    pb::Pose {
        px: p.position.x,
        py: p.position.y,
        pz: p.position.z,
        qw: q.w,
        qx: q.i,
        qy: q.j,
        qz: q.k,
    }
}

fn grasp_status(s: GraspStatus) -> pb::GraspStatus {
    match s {
        GraspStatus::Ok => pb::GraspStatus::Ok,
        GraspStatus::Missed => pb::GraspStatus::Missed,
        GraspStatus::StartInCollision => pb::GraspStatus::StartInCollision,
        GraspStatus::NoContactAfterClose => pb::GraspStatus::NoContactAfterClose,
    }
}

fn epsilon_status(s: EpsilonStatus) -> pb::EpsilonStatus {
    match s {
        EpsilonStatus::ForceClosure => pb::EpsilonStatus::ForceClosure,
        EpsilonStatus::NotForceClosure => pb::EpsilonStatus::NotForceClosure,
        EpsilonStatus::NoContacts => pb::EpsilonStatus::NoContacts,
        EpsilonStatus::HullFailed => pb::EpsilonStatus::HullFailed,
    }
}

fn lp_status(s: LpStatus) -> pb::LpStatus {
    match s {
        LpStatus::Solved => pb::LpStatus::Solved,
        LpStatus::AlmostSolved => pb::LpStatus::AlmostSolved,
        LpStatus::Infeasible => pb::LpStatus::Infeasible,
        LpStatus::Unbounded => pb::LpStatus::Unbounded,
        LpStatus::MaxIterations => pb::LpStatus::MaxIterations,
        LpStatus::MaxTime => pb::LpStatus::MaxTime,
        LpStatus::InsufficientProgress => pb::LpStatus::InsufficientProgress,
        LpStatus::NumericalError => pb::LpStatus::NumericalError,
        LpStatus::SolverFailed => pb::LpStatus::SolverFailed,
    }
}

fn f32s<const N: usize>(v: [f64; N]) -> Vec<f32> {
    // Positions and normals in f32: 0.1 um at 1 m, far below the 0.2 mm contact threshold.
    v.iter().map(|&x| x as f32).collect()
}

/// The grasp record of sample `sample_index` of `object`, mapped from the point `x`.
pub fn grasp_message(object: &str, sample_index: u64, x: &[f64; 6], g: &GraspRecord) -> pb::Grasp {
    let contacts = g
        .contacts
        .iter()
        .map(|c| pb::Contact {
            point: f32s(c.point.coords.into()),
            normal: f32s(c.normal.into_inner().into()),
            link: u32::try_from(c.link).unwrap_or(u32::MAX),
            mu: c.mu as f32,
        })
        .collect();
    let (e_h, e_h_status) = match &g.e_h {
        Some(h) => (
            h.values.to_vec(),
            h.status.iter().map(|&s| lp_status(s) as i32).collect(),
        ),
        None => (Vec::new(), Vec::new()),
    };
    pb::Grasp {
        object: object.to_string(),
        sample_index,
        x: x.to_vec(),
        pregrasp: Some(pose(&g.pregrasp.pose)),
        spread: g.pregrasp.spread,
        status: grasp_status(g.status) as i32,
        dofs: g.dofs.clone(),
        palm: Some(pose(&g.palm_pose)),
        contacts,
        epsilon: g.epsilon.value,
        epsilon_status: epsilon_status(g.epsilon.status) as i32,
        hull_volume: g.epsilon.volume.unwrap_or(f64::NAN),
        torque_normaliser_m: g.epsilon.torque_normaliser_m,
        force_closure: g.force_closure,
        e_h,
        e_h_status,
        inertia_kg_m2: g.inertia,
        viable: g.viable,
    }
}

/// The use record `u` of the grasp `sample_index`.
pub fn use_message(sample_index: u64, u: &UseRecord) -> pb::Use {
    pb::Use {
        sample_index,
        use_index: u32::try_from(u.index).unwrap_or(u32::MAX),
        point: f32s(u.point.coords.into()),
        normal: f32s(u.normal_out.into()),
        e_i: u.e_i as f32,
        e_i_status: lp_status(u.e_i_status) as i32,
        u_tau: u.u_tau as f32,
        u_tau_status: lp_status(u.u_tau_status) as i32,
        delta: u.delta as f32,
        u_g: u.u_g as f32,
        scores: u.scores.iter().map(|&s| s as f32).collect(),
    }
}

/// The metric vector of a stored (grasp, use) pair, as the task functions read it.
///
/// E_h not evaluated (empty) reads +inf, as the core's records do.
pub fn metric_vector(g: &pb::Grasp, u: Option<&pb::Use>) -> MetricVector {
    let e_h = if g.e_h.len() == 6 {
        std::array::from_fn(|k| g.e_h[k])
    } else {
        [f64::INFINITY; 6]
    };
    MetricVector {
        eps: g.epsilon,
        inertia: g.inertia_kg_m2,
        e_i: u.map_or(f64::NAN, |u| f64::from(u.e_i)),
        e_h,
        delta: u.map_or(f64::NAN, |u| f64::from(u.delta)),
        u_tau: u.map_or(f64::NAN, |u| f64::from(u.u_tau)),
        u_g: u.map_or(f64::NAN, |u| f64::from(u.u_g)),
    }
}

/// The status word of a stored grasp (`ok`, `missed`, ...).
pub fn status_name(g: &pb::Grasp) -> &'static str {
    match pb::GraspStatus::try_from(g.status) {
        Ok(pb::GraspStatus::Ok) => "ok",
        Ok(pb::GraspStatus::Missed) => "missed",
        Ok(pb::GraspStatus::StartInCollision) => "start_in_collision",
        Ok(pb::GraspStatus::NoContactAfterClose) => "no_contact_after_close",
        _ => "unknown",
    }
}

/// Fully qualified schema name of unit progress markers.
pub const PROGRESS_SCHEMA: &str = "tgrasp.v1.Progress";
/// Fully qualified schema name of failed samples.
pub const ERROR_SCHEMA: &str = "tgrasp.v1.SampleError";

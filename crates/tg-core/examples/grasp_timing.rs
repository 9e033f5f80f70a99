//! Per-grasp timing of the Barrett policy: the distribution (median, mean, p10, p90) of
//! single `simulate` calls from N random unbiased pregrasps, overall and per status.
//! The criterion bench `grasp` reports batch means over varied pregrasps; this gives the
//! median of single grasps, the figure issue 3's target is stated in.
//!
//! `cargo run --release -p tg-core --example grasp_timing -- [N] [OBJECT]`: N default
//! 1000; OBJECT is `sphere` (default: the bench's 10k-triangle UV sphere, 40 mm radius),
//! a built-in object name, or a mesh path (`.off` scaled to a 0.3 m longest side, `.obj`
//! in metres). Every pregrasp is simulated twice and the second pass is timed (warm caches).

use std::path::Path;
use std::time::Instant;

use nalgebra::Point3;
use tg_core::grasp::{GraspConfig, GraspObject, GraspSim, GraspStatus};
use tg_core::hand::Hand;
use tg_core::mass::mass_properties;
use tg_core::mesh::{Mesh, Scale};
use tg_core::sample::PregraspMapper;
use tg_core::stream::Stream;

/// Median, mean, 10th and 90th percentile of `v` (sorted in place), in microseconds.
fn summary(v: &mut [f64]) -> String {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v.get(((v.len() as f64 * q) as usize).min(v.len().saturating_sub(1)));
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    format!(
        "median {:.1} us, mean {:.1}, p10 {:.1}, p90 {:.1}",
        at(0.5).copied().unwrap_or(f64::NAN),
        mean,
        at(0.1).copied().unwrap_or(f64::NAN),
        at(0.9).copied().unwrap_or(f64::NAN)
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(1000);
    let which = args.get(2).map_or("sphere", String::as_str);
    let mesh = if which == "sphere" {
        Mesh::from_trimesh(
            "uv_sphere",
            tg_core::objects::uv_sphere(Point3::origin(), 0.04, 100, 51),
        )?
    } else if which.ends_with(".off") {
        Mesh::load(Path::new(which), Scale::LongestSideM(0.3))?
    } else if which.ends_with(".obj") {
        Mesh::load(Path::new(which), Scale::Factor(1.0))?
    } else {
        let tri = tg_core::objects::build(which).ok_or(format!("no built-in object {which}"))?;
        Mesh::from_trimesh(which, tri)?
    };
    let mass = mass_properties(&mesh, 1000.0)?;
    let mapper = PregraspMapper::new(&mesh.tri, mass.center_of_mass, mass.max_radius_m)?;
    let object = GraspObject::new(&mesh.tri)?;
    let sim = GraspSim::new(Hand::builtin("barrett")?, GraspConfig::default())?;
    let pregrasps: Vec<_> = (0..n)
        .map(|i| mapper.unbiased(&Stream::new(1, 0, i).unit_point::<6>()))
        .collect();
    for p in &pregrasps {
        sim.simulate(&object, p)?;
    }
    let mut runs: Vec<(f64, GraspStatus, usize)> = Vec::with_capacity(pregrasps.len());
    for p in &pregrasps {
        let t = Instant::now();
        let o = sim.simulate(&object, p)?;
        runs.push((t.elapsed().as_secs_f64() * 1e6, o.status, o.contacts.len()));
    }
    println!(
        "{which}: {} triangles, {n} grasps",
        mesh.tri.triangles.len()
    );
    let mut all: Vec<f64> = runs.iter().map(|r| r.0).collect();
    println!("all: {}", summary(&mut all));
    for status in [
        GraspStatus::Ok,
        GraspStatus::Missed,
        GraspStatus::StartInCollision,
        GraspStatus::NoContactAfterClose,
    ] {
        let of: Vec<&(f64, GraspStatus, usize)> = runs.iter().filter(|r| r.1 == status).collect();
        if of.is_empty() {
            continue;
        }
        let contacts = of.iter().map(|r| r.2).sum::<usize>() as f64 / of.len() as f64;
        let mut times: Vec<f64> = of.iter().map(|r| r.0).collect();
        println!(
            "{}: {} grasps, {contacts:.2} contacts, {}",
            status.as_str(),
            of.len(),
            summary(&mut times)
        );
    }
    Ok(())
}

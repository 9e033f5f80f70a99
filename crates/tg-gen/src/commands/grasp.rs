//! `tg-gen grasp`: map a hypercube point to a pregrasp, run the grasp policy and
//! print the pregrasp, the outcome and the contacts.

use anyhow::{Context as _, bail};
use tg_core::grasp::{GraspConfig, GraspObject, GraspSim};
use tg_core::mass::mass_properties;
use tg_core::mesh::Mesh;
use tg_core::sample::{Parameterisation, Pose, PregraspMapper};

use super::hand::{load_hand, parse_list};
use super::mesh::scale_of;
use crate::cli::GraspArgs;

/// Loads an object: `builtin:NAME` or a mesh file with its scale flags.
pub fn load_object(spec: &str, scale: &crate::cli::ScaleArgs) -> anyhow::Result<Mesh> {
    if let Some(name) = spec.strip_prefix("builtin:") {
        let tri = tg_core::objects::build(name).with_context(|| {
            format!(
                "no built-in object '{name}' (expected one of: {})",
                crate::plan::builtin_names()
            )
        })?;
        if scale.scale.is_some() || scale.size_m.is_some() {
            bail!("built-in objects are already in metres: drop --scale/--size-m");
        }
        return Ok(Mesh::from_trimesh(name, tri)?);
    }
    Ok(Mesh::load(std::path::Path::new(spec), scale_of(scale))?)
}

#[derive(serde::Serialize)]
struct PoseOut {
    position: [f64; 3],
    quaternion_wxyz: [f64; 4],
    approach: [f64; 3],
}

impl From<&Pose> for PoseOut {
    fn from(p: &Pose) -> Self {
        let q = p.orientation.quaternion();
        let a = p.approach();
        Self {
            position: p.position.coords.into(),
            quaternion_wxyz: [q.w, q.i, q.j, q.k],
            approach: a.into(),
        }
    }
}

#[derive(serde::Serialize)]
struct ContactOut {
    point: [f64; 3],
    normal: [f64; 3],
    link: String,
    triangle: usize,
    separation_m: f64,
    mu: f64,
}

#[derive(serde::Serialize)]
struct GraspOut {
    object: String,
    hand: String,
    param: &'static str,
    x: [f64; 6],
    frame: &'static str,
    pregrasp: PoseOut,
    spread: f64,
    target: [f64; 3],
    status: &'static str,
    approach_travel_m: f64,
    palm: PoseOut,
    dofs: Vec<f64>,
    joints: Vec<f64>,
    contacts: Vec<ContactOut>,
}

/// `N` numbers in [0, 1] from `a,b,..` (a point of a unit hypercube).
pub fn unit_numbers<const N: usize>(text: &str, what: &str) -> anyhow::Result<[f64; N]> {
    let v: [f64; N] = parse_list(text, what)?.try_into().map_err(|v: Vec<f64>| {
        anyhow::anyhow!("{what} needs {N} numbers in [0, 1], got {}", v.len())
    })?;
    if let Some(bad) = v.iter().find(|x| !(0.0..=1.0).contains(*x)) {
        bail!("{what}: {bad} is outside the unit interval");
    }
    Ok(v)
}

/// The parameterisation named by `--param`, with its name.
pub fn parse_param(name: &str) -> anyhow::Result<(Parameterisation, &'static str)> {
    Ok(match name {
        "unbiased" => (Parameterisation::Unbiased, "unbiased"),
        "minimal" => (Parameterisation::Minimal, "minimal"),
        other => bail!("--param: '{other}' is not a parameterisation (unbiased or minimal)"),
    })
}

/// Runs `tg-gen grasp`.
pub fn run(args: &GraspArgs) -> anyhow::Result<()> {
    let mesh = load_object(&args.object, &args.scale)?;
    let mass = mass_properties(&mesh, args.density)?;
    let hand = load_hand(&args.hand, args.sidecar.as_deref())?;
    let x = unit_numbers::<6>(&args.x, "--x")?;
    let (param, param_name) = parse_param(&args.param)?;
    let mapper = PregraspMapper::new(&mesh.tri, mass.center_of_mass, mass.max_radius_m)?;
    let pregrasp = mapper.map(param, &x);
    let sim = GraspSim::new(hand, GraspConfig::default())?;
    let object = GraspObject::new(&mesh.tri)?;
    let outcome = sim.simulate(&object, &pregrasp)?;
    let links = sim.hand().links();
    let out = GraspOut {
        object: mesh.name.clone(),
        hand: sim.hand().name().to_string(),
        param: param_name,
        x,
        frame: "object frame, metres; palm +z is the approach direction; normals point into the object",
        pregrasp: PoseOut::from(&pregrasp.pose),
        spread: pregrasp.spread,
        target: pregrasp.target.coords.into(),
        status: outcome.status.as_str(),
        approach_travel_m: outcome.approach_travel,
        palm: PoseOut::from(&outcome.palm_pose),
        dofs: outcome.dofs.clone(),
        joints: outcome.joints.clone(),
        contacts: outcome
            .contacts
            .iter()
            .map(|c| ContactOut {
                point: c.point.coords.into(),
                normal: c.normal.into_inner().into(),
                link: links
                    .get(c.link)
                    .map_or_else(|| c.link.to_string(), |l| l.name.clone()),
                triangle: c.triangle,
                separation_m: c.separation,
                mu: c.mu,
            })
            .collect(),
    };
    if args.json {
        crate::say!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        let [px, py, pz] = out.pregrasp.position;
        crate::say!(
            "{} with {} ({param_name}): {}",
            out.object,
            out.hand,
            out.status
        );
        crate::say!(
            "  pregrasp palm at ({px:.4}, {py:.4}, {pz:.4}) m, spread {:.3}, travel {:.4} m",
            out.spread,
            out.approach_travel_m
        );
        crate::say!(
            "  dofs {:?}",
            out.dofs
                .iter()
                .map(|d| format!("{d:.4}"))
                .collect::<Vec<_>>()
        );
        for c in &out.contacts {
            let [x, y, z] = c.point;
            let [nx, ny, nz] = c.normal;
            crate::say!(
                "  contact {:12} at ({x:.4}, {y:.4}, {z:.4}) n ({nx:.3}, {ny:.3}, {nz:.3}) mu {}",
                c.link,
                c.mu
            );
        }
    }
    Ok(())
}

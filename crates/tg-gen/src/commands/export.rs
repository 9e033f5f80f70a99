//! `tg-gen export DIR --format graspgen --out DIR2`: the run as GraspGen's dataset
//! format (one JSON per object: `object.file` and `object.scale`, `grasps.transforms`
//! as 4x4 palm poses in the object frame, `grasps.object_in_gripper` = viable), plus
//! the meshes of built-in objects as OBJ files, so the data feeds tools people already
//! train with. tgrasp's extra labels go under `tgrasp`.

use std::path::Path;

use anyhow::{Context as _, bail};
use nalgebra::{Quaternion, UnitQuaternion};
use serde::Serialize;

use super::best::object_files;
use super::merge::object_records;
use crate::cli::ExportArgs;
use crate::config::Config;
use crate::plan;
use crate::record::pb;
use crate::worker::CONFIG_FILE;

/// What was exported for one object.
#[derive(Debug, Clone, Serialize)]
pub struct Exported {
    /// The JSON file.
    pub json: String,
    /// The mesh it points to.
    pub mesh: String,
    /// Grasps written.
    pub grasps: usize,
    /// Of which viable.
    pub viable: usize,
}

/// The row-major 4x4 transform of a pose.
fn transform(p: &pb::Pose) -> [[f64; 4]; 4] {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(p.qw, p.qx, p.qy, p.qz));
    let r = q.to_rotation_matrix();
    let m = r.matrix();
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)], p.px],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)], p.py],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)], p.pz],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

fn export_graspgen(dir: &Path, out: &Path) -> anyhow::Result<Vec<(String, Exported)>> {
    let config = Config::from_file(&dir.join(CONFIG_FILE))?;
    let planned = plan::objects(&config)?;
    let mesh_dir = out.join("meshes");
    let grasp_dir = out.join("grasp_data");
    for d in [&mesh_dir, &grasp_dir] {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    let mut result = Vec::new();
    for (object, files) in object_files(dir)? {
        let Some(o) = planned.iter().find(|o| o.name == object) else {
            bail!(
                "{object}: not an object of {}",
                dir.join(CONFIG_FILE).display()
            );
        };
        let (mesh_file, scale) = if o.source.starts_with("builtin:") {
            let mesh = o.load()?;
            let path = mesh_dir.join(format!("{object}.obj"));
            std::fs::write(&path, tg_core::mesh::write_obj(&mesh.tri))
                .with_context(|| format!("cannot write {}", path.display()))?;
            (format!("meshes/{object}.obj"), 1.0)
        } else {
            let mesh = o.load()?;
            let abs = std::fs::canonicalize(&o.source)
                .with_context(|| format!("cannot resolve {}", o.source))?;
            (abs.display().to_string(), mesh.scale_factor)
        };
        let records = object_records(&object, &files)?;
        let mut transforms = Vec::new();
        let mut success = Vec::new();
        let mut extra = Vec::new();
        for g in records.grasps.values() {
            let Some(palm) = g.palm.as_ref() else {
                continue;
            };
            transforms.push(transform(palm));
            success.push(g.viable);
            extra.push(serde_json::json!({
                "sample_index": g.sample_index,
                "dofs": g.dofs,
                "epsilon": g.epsilon,
                "force_closure": g.force_closure,
                "e_h": g.e_h,
            }));
        }
        let viable = success.iter().filter(|&&s| s).count();
        let doc = serde_json::json!({
            "object": { "file": mesh_file, "scale": scale },
            "gripper": { "name": config.hand },
            "grasps": { "transforms": transforms, "object_in_gripper": success },
            "tgrasp": {
                "success_means": "viable (thesis 6.1: epsilon > 0.15 and sum E_h < 250)",
                "transform_is": "final palm pose in the object frame (palm-face centre, +z approach), metres",
                "per_grasp": extra,
            },
        });
        let path = grasp_dir.join(format!("{object}.json"));
        std::fs::write(&path, serde_json::to_vec(&doc)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        result.push((
            object,
            Exported {
                json: path.display().to_string(),
                mesh: mesh_file,
                grasps: transforms.len(),
                viable,
            },
        ));
    }
    let split_dir = out.join("splits");
    std::fs::create_dir_all(&split_dir)?;
    for split in ["train", "valid", "test"] {
        let want = if split == "valid" { "val" } else { split };
        let lines: Vec<String> = planned
            .iter()
            .filter(|o| o.split.as_deref() == Some(want))
            .filter(|o| result.iter().any(|(n, _)| n == &o.name))
            .map(|o| {
                if o.source.starts_with("builtin:") {
                    format!("meshes/{}.obj", o.name)
                } else {
                    o.source.clone()
                }
            })
            .collect();
        std::fs::write(split_dir.join(format!("{split}.txt")), lines.join("\n"))?;
    }
    Ok(result)
}

/// Runs `tg-gen export`.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    let result = match args.format.as_str() {
        "graspgen" => export_graspgen(&args.dir, &args.out)?,
        other => bail!("unknown export format `{other}` (supported: graspgen)"),
    };
    if args.json {
        let map: serde_json::Map<String, serde_json::Value> = result
            .iter()
            .map(|(k, v)| Ok((k.clone(), serde_json::to_value(v)?)))
            .collect::<anyhow::Result<_>>()?;
        crate::say!("{}", serde_json::to_string_pretty(&map)?);
    } else {
        for (object, e) in &result {
            crate::say!(
                "{object}: {} grasps ({} viable) -> {}",
                e.grasps,
                e.viable,
                e.json
            );
        }
    }
    Ok(())
}

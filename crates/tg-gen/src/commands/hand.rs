//! `tg-gen hand`: load a hand and print its forward kinematics.

use std::path::Path;

use anyhow::{Context as _, bail};
use tg_core::hand::Hand;

use crate::cli::HandArgs;

/// Loads a hand: a built-in name (`barrett`, `parallel-jaw`), a TOML description or a URDF
/// (with an optional TOML sidecar for couplings, closing directions and materials).
pub fn load_hand(spec: &str, sidecar: Option<&Path>) -> anyhow::Result<Hand> {
    let path = Path::new(spec);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("urdf") => {
            let side = sidecar
                .map(|p| {
                    std::fs::read_to_string(p)
                        .with_context(|| format!("cannot read sidecar {}", p.display()))
                })
                .transpose()?;
            Hand::from_urdf_file(path, side.as_deref())
                .with_context(|| format!("invalid URDF hand {spec}"))
        }
        Some("toml") => {
            if sidecar.is_some() {
                bail!("--sidecar goes with a URDF hand, not with the TOML description {spec}");
            }
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read hand {spec}"))?;
            Hand::from_toml_str(&text).with_context(|| format!("invalid hand description {spec}"))
        }
        _ => Ok(Hand::builtin(&spec.replace('-', "_"))?),
    }
}

/// Parses `a,b,c` into numbers, naming the bad one.
pub fn parse_list(text: &str, what: &str) -> anyhow::Result<Vec<f64>> {
    text.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .with_context(|| format!("{what}: '{}' is not a number", s.trim()))
        })
        .collect()
}

#[derive(serde::Serialize)]
struct Named {
    name: String,
    value: f64,
    lower: f64,
    upper: f64,
}

#[derive(serde::Serialize)]
struct LinkOut {
    name: String,
    /// Link frame origin in the palm frame (m).
    position: [f64; 3],
    /// Link frame orientation in the palm frame, (w, x, y, z).
    quaternion_wxyz: [f64; 4],
    material: String,
}

#[derive(serde::Serialize)]
struct HandOut {
    hand: String,
    frame: &'static str,
    dofs: Vec<Named>,
    joints: Vec<Named>,
    links: Vec<LinkOut>,
}

pub fn run(args: &HandArgs) -> anyhow::Result<()> {
    let hand = load_hand(&args.hand, args.sidecar.as_deref())?;
    let dofs = match &args.dofs {
        Some(text) => hand.clamp_dofs(&parse_list(text, "--dofs")?)?,
        None => hand.open_dofs(),
    };
    let joints = hand.joint_values(&dofs)?;
    let poses = hand.forward(&dofs)?;
    let out = HandOut {
        hand: hand.name().to_string(),
        frame: "palm: origin at the palm-face centre, +z the approach direction; metres",
        dofs: hand
            .dofs()
            .iter()
            .zip(&dofs)
            .map(|(d, &v)| Named {
                name: d.name.clone(),
                value: v,
                lower: d.lower,
                upper: d.upper,
            })
            .collect(),
        joints: hand
            .joints()
            .iter()
            .zip(&joints)
            .map(|(j, &v)| Named {
                name: j.name.clone(),
                value: v,
                lower: j.lower,
                upper: j.upper,
            })
            .collect(),
        links: poses
            .iter()
            .filter_map(|lp| {
                let link = hand.links().get(lp.link)?;
                let t = lp.pose.translation.vector;
                let q = lp.pose.rotation.quaternion();
                Some(LinkOut {
                    name: link.name.clone(),
                    position: [t.x, t.y, t.z],
                    quaternion_wxyz: [q.w, q.i, q.j, q.k],
                    material: link.material.clone(),
                })
            })
            .collect(),
    };
    if args.json {
        crate::say!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        crate::say!("{} ({})", out.hand, out.frame);
        for d in &out.dofs {
            crate::say!(
                "  dof {:12} {:9.5}  [{:.5}, {:.5}]",
                d.name,
                d.value,
                d.lower,
                d.upper
            );
        }
        for l in &out.links {
            let [x, y, z] = l.position;
            crate::say!("  link {:14} at ({x:8.5}, {y:8.5}, {z:8.5}) m", l.name);
        }
    }
    Ok(())
}

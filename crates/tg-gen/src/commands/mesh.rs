//! `tg-gen mesh`: load, repair, scale and report one mesh file.

use anyhow::Context as _;
use tg_core::mass::mass_properties;
use tg_core::mesh::{Mesh, Scale};
use tg_core::summary::MeshSummary;

use crate::cli::{MeshArgs, ScaleArgs};

/// The scale the flags ask for (a factor of 1 by default).
pub fn scale_of(args: &ScaleArgs) -> Scale {
    match (args.scale, args.size_m) {
        (_, Some(size)) => Scale::LongestSideM(size),
        (Some(factor), None) => Scale::Factor(factor),
        (None, None) => Scale::Factor(1.0),
    }
}

pub fn run(args: &MeshArgs) -> anyhow::Result<()> {
    let mesh = Mesh::load(&args.path, scale_of(&args.scale))?;
    let mass = mass_properties(&mesh, args.density)
        .with_context(|| format!("mass properties of {}", args.path.display()))?;
    let summary = MeshSummary::new(&mesh, &mass);
    if args.json {
        crate::say!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", render(&summary));
    }
    Ok(())
}

/// A human-readable report.
pub fn render(s: &MeshSummary) -> String {
    let mut out = format!(
        "{}\n  {} vertices, {} faces, {} shells, {}\n  repair: {} welded, {} degenerate and {} duplicate faces dropped, {} faces and {} shells flipped\n",
        s.name,
        s.vertices,
        s.faces,
        s.shells,
        if s.watertight {
            "watertight"
        } else {
            "NOT watertight"
        },
        s.welded_vertices,
        s.degenerate_faces_dropped,
        s.duplicate_faces_dropped,
        s.faces_reoriented,
        s.flipped_shells,
    );
    let [x0, y0, z0] = s.bbox_min;
    let [x1, y1, z1] = s.bbox_max;
    out += &format!(
        "  size {:.4} x {:.4} x {:.4} m (scale {:.6}), volume {:.4e} m^3, mass {:.4} kg ({})\n",
        x1 - x0,
        y1 - y0,
        z1 - z0,
        s.scale_factor,
        s.volume_m3,
        s.mass_kg,
        s.mass_method
    );
    let [cx, cy, cz] = s.center_of_mass;
    let i = s.inertia_kg_m2;
    out += &format!(
        "  centre of mass ({cx:.5}, {cy:.5}, {cz:.5}) m, max radius {:.4} m\n  inertia diag ({:.4e}, {:.4e}, {:.4e}) kg m^2\n",
        s.max_radius_m, i[0][0], i[1][1], i[2][2]
    );
    for w in &s.warnings {
        out += &format!("  warning: {w}\n");
    }
    out
}

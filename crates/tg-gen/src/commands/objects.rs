//! `tg-gen objects`: write the built-in objects and their catalogue.

use anyhow::Context as _;
use tg_core::mass::mass_properties;
use tg_core::mesh::{Mesh, write_off};
use tg_core::objects;
use tg_core::summary::MeshSummary;

use crate::cli::ObjectsArgs;

/// One catalogue entry, as written to `catalogue.toml`.
#[derive(serde::Serialize)]
struct Entry<'a> {
    name: &'a str,
    category: &'a str,
    split: objects::Split,
    file: String,
    size_m: [f64; 3],
    faces: usize,
    volume_m3: f64,
    mass_kg: f64,
    description: &'a str,
}

/// The catalogue file.
#[derive(serde::Serialize)]
struct Catalogue<'a> {
    units: &'static str,
    density_kg_m3: f64,
    object: Vec<Entry<'a>>,
}

pub fn run(args: &ObjectsArgs) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut entries = Vec::new();
    let mut summaries = Vec::new();
    for spec in objects::catalogue() {
        let tri = objects::build(spec.name).with_context(|| {
            format!(
                "built-in object {} is in the catalogue but not built",
                spec.name
            )
        })?;
        let file = format!("{}.off", spec.name);
        let path = args.out.join(&file);
        std::fs::write(&path, write_off(&tri))
            .with_context(|| format!("cannot write {}", path.display()))?;
        let mesh = Mesh::from_trimesh(spec.name, tri)?;
        let mass = mass_properties(&mesh, args.density)?;
        let summary = MeshSummary::new(&mesh, &mass);
        entries.push(Entry {
            name: spec.name,
            category: spec.category,
            split: spec.split,
            file,
            size_m: [0, 1, 2].map(|k| summary.bbox_max[k] - summary.bbox_min[k]),
            faces: summary.faces,
            volume_m3: summary.volume_m3,
            mass_kg: summary.mass_kg,
            description: spec.description,
        });
        summaries.push(summary);
    }
    let path = args.out.join("catalogue.toml");
    let catalogue = Catalogue {
        units: "m",
        density_kg_m3: args.density,
        object: entries,
    };
    let text = format!(
        "# tgrasp built-in objects, written by `tg-gen objects`.\n{}",
        toml::to_string(&catalogue)?
    );
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    if args.json {
        crate::say!("{}", serde_json::to_string_pretty(&summaries)?);
    } else {
        for s in &summaries {
            print!("{}", super::mesh::render(s));
        }
        crate::say!(
            "wrote {} objects and catalogue.toml to {}",
            summaries.len(),
            args.out.display()
        );
    }
    Ok(())
}

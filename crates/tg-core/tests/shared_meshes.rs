//! Every third-party mesh in ../shared/meshes loads, repairs and gets physical
//! mass properties (skipped with a message where the folder is absent).

use std::path::{Path, PathBuf};

use tg_core::mass::{MassMethod, mass_properties};
use tg_core::mesh::{Mesh, Scale};

fn shared_meshes() -> Option<PathBuf> {
    let dir = std::env::var_os("TGRASP_SHARED_MESHES")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes"));
    dir.is_dir().then_some(dir)
}

fn mesh_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            mesh_files(&path, out);
        } else if tg_core::mesh::Format::from_path(&path).is_some() {
            out.push(path);
        }
    }
}

#[test]
fn every_shared_mesh_loads_with_physical_mass_properties() {
    let Some(dir) = shared_meshes() else {
        eprintln!("skipped: ../shared/meshes is absent (set TGRASP_SHARED_MESHES)");
        return;
    };
    let mut files = Vec::new();
    mesh_files(&dir, &mut files);
    assert!(
        files.len() >= 20,
        "expected the PSB and scanned meshes in {}",
        dir.display()
    );
    for path in &files {
        let scale = if path.extension().is_some_and(|e| e == "off") {
            // PSB models have no unit: the project scales them to a 0.3 m longest side here.
            Scale::LongestSideM(0.3)
        } else {
            Scale::Factor(1.0)
        };
        let mesh = Mesh::load(path, scale).unwrap_or_else(|e| panic!("{e}"));
        let m =
            mass_properties(&mesh, 1000.0).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let (lo, hi) = mesh.tri.bbox().unwrap();
        let r = &mesh.report;
        eprintln!(
            "{:60} shells {:3} watertight {:5} flipped {:2} reoriented {:5} welded {:6} method {:12} volume {:.4e} mass {:.4} kg degenerate {} duplicate {} boundary {} non-manifold {}",
            path.strip_prefix(&dir).unwrap_or(path).display(),
            r.shells.len(),
            r.watertight,
            r.flipped_shells,
            r.faces_reoriented,
            r.welded_vertices,
            m.method.name(),
            m.volume_m3,
            m.mass_kg,
            r.degenerate_faces_dropped,
            r.duplicate_faces_dropped,
            r.boundary_edges,
            r.non_manifold_edges
        );
        assert!(m.volume_m3 > 0.0 && m.mass_kg > 0.0, "{}", path.display());
        let hull_box = (hi - lo).product();
        assert!(
            m.volume_m3 <= hull_box,
            "{}: volume above its bounding box",
            path.display()
        );
        for k in 0..3 {
            assert!(
                m.center_of_mass[k] >= lo[k] && m.center_of_mass[k] <= hi[k],
                "{}",
                path.display()
            );
        }
        let eig = m.inertia_kg_m2.symmetric_eigenvalues();
        assert!(
            eig.iter().all(|&e| e > 0.0),
            "{}: inertia not positive definite",
            path.display()
        );
        // Principal moments of a solid obey the triangle inequality.
        let (a, b, c) = (eig[0], eig[1], eig[2]);
        assert!(
            a <= b + c + 1e-12 * (a + b + c)
                && b <= a + c + 1e-12 * (a + b + c)
                && c <= a + b + 1e-12 * (a + b + c)
        );
        assert!(m.max_radius_m > 0.0);
        if m.method != MassMethod::Exact {
            assert!(
                !m.warnings.is_empty(),
                "{}: approximate without a warning",
                path.display()
            );
        }
    }
}

//! The inspection summary of a mesh: what `tg-gen mesh --json` prints and the
//! Python bindings return.

use crate::mass::MassProperties;
use crate::mesh::Mesh;

/// Everything a user checks about a loaded mesh, in SI units.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MeshSummary {
    /// File or object name.
    pub name: String,
    /// Vertices after repair.
    pub vertices: usize,
    /// Triangles after repair.
    pub faces: usize,
    /// Connected shells.
    pub shells: usize,
    /// Every shell closed and consistently wound.
    pub watertight: bool,
    /// Shells that were inside out and were flipped.
    pub flipped_shells: usize,
    /// Faces flipped to agree with their neighbours.
    pub faces_reoriented: usize,
    /// Vertices merged into a coincident one.
    pub welded_vertices: usize,
    /// Degenerate faces removed.
    pub degenerate_faces_dropped: usize,
    /// Duplicate faces removed.
    pub duplicate_faces_dropped: usize,
    /// Factor from file units to metres.
    pub scale_factor: f64,
    /// Enclosed volume (m^3).
    pub volume_m3: f64,
    /// Density (kg/m^3).
    pub density_kg_m3: f64,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass, object frame (m).
    pub center_of_mass: [f64; 3],
    /// Inertia tensor about the centre of mass, object axes (kg m^2), row-major.
    pub inertia_kg_m2: [[f64; 3]; 3],
    /// Largest centre-of-mass-to-vertex distance (m).
    pub max_radius_m: f64,
    /// Bounding box minimum corner (m).
    pub bbox_min: [f64; 3],
    /// Bounding box maximum corner (m).
    pub bbox_max: [f64; 3],
    /// Surface area (m^2).
    pub area_m2: f64,
    /// `exact` or `voxel_parity`.
    pub mass_method: String,
    /// Everything repair and mass properties warned about.
    pub warnings: Vec<String>,
}

impl MeshSummary {
    /// Summarises a repaired mesh and its mass properties.
    pub fn new(mesh: &Mesh, mass: &MassProperties) -> Self {
        let (lo, hi) = mesh.tri.bbox().unwrap_or_default();
        let inertia = mass.inertia_kg_m2;
        let mut warnings = mesh.report.warnings.clone();
        warnings.extend(mass.warnings.iter().cloned());
        Self {
            name: mesh.name.clone(),
            vertices: mesh.tri.vertices.len(),
            faces: mesh.tri.triangles.len(),
            shells: mesh.report.shells.len(),
            watertight: mesh.report.watertight,
            flipped_shells: mesh.report.flipped_shells,
            faces_reoriented: mesh.report.faces_reoriented,
            welded_vertices: mesh.report.welded_vertices,
            degenerate_faces_dropped: mesh.report.degenerate_faces_dropped,
            duplicate_faces_dropped: mesh.report.duplicate_faces_dropped,
            scale_factor: mesh.scale_factor,
            volume_m3: mass.volume_m3,
            density_kg_m3: mass.density_kg_m3,
            mass_kg: mass.mass_kg,
            center_of_mass: mass.center_of_mass.coords.into(),
            inertia_kg_m2: [0, 1, 2].map(|r| [0, 1, 2].map(|c| inertia[(r, c)])),
            max_radius_m: mass.max_radius_m,
            bbox_min: lo.coords.into(),
            bbox_max: hi.coords.into(),
            area_m2: mesh.tri.area(),
            mass_method: mass.method.name().to_string(),
            warnings,
        }
    }
}

//! Placeholder.
use super::{MeshError, TriMesh};

/// What repair did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RepairReport {
    /// Polygons read.
    pub polygons_in: usize,
    /// Polygons that could not be triangulated.
    pub polygons_not_triangulated: usize,
}

pub(crate) fn repair(_name: &str, tri: TriMesh) -> Result<(TriMesh, RepairReport), MeshError> {
    Ok((tri, RepairReport::default()))
}

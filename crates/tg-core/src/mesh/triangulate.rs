//! Placeholder.
use super::{PolygonSoup, TriMesh};

pub(crate) fn triangulate(_soup: &PolygonSoup) -> (TriMesh, usize) {
    (TriMesh::default(), 0)
}

//! Mass properties of a homogeneous solid bounded by a mesh (thesis 5.3.3.1).
//!
//! Closed, non-overlapping meshes are integrated exactly by the divergence
//! theorem over signed tetrahedra (the closed-form polyhedral integrals that
//! Kallay's method, cited by the thesis, also evaluates). Open soups, meshes
//! without a consistent winding and shells that intersect have no exact
//! enclosed volume; for them the solid is found by voxel solidification with a
//! parity vote along the three axes (robust to holes and to any winding), and
//! the method and a warning say so.

use nalgebra::{Matrix3, Point3, Vector3};

use crate::mesh::{Mesh, TriMesh};

/// Default density: water, as the thesis assumes a homogeneous object of density 1 (kg/m^3 x 1000).
pub const DEFAULT_DENSITY_KG_M3: f64 = 1000.0;

/// Default voxel resolution (cells along the longest side) of the robust method.
pub const DEFAULT_VOXELS: usize = 160;

/// How the mass properties were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MassMethod {
    /// Exact integrals over the closed, consistently wound shells.
    Exact,
    /// Voxel solidification with a three-axis parity vote (approximate).
    VoxelParity {
        /// Cells along the longest side of the bounding box.
        resolution: usize,
    },
}

impl MassMethod {
    /// A short stable name, as written to reports.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::VoxelParity { .. } => "voxel_parity",
        }
    }
}

/// Mass properties of a homogeneous solid, in SI units, in the mesh's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MassProperties {
    /// Enclosed volume (m^3).
    pub volume_m3: f64,
    /// Density used (kg/m^3).
    pub density_kg_m3: f64,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the object frame (m).
    pub center_of_mass: Point3<f64>,
    /// Inertia tensor about the centre of mass, object axes (kg m^2).
    pub inertia_kg_m2: Matrix3<f64>,
    /// Largest distance from the centre of mass to a vertex (m): the epsilon torque normaliser.
    pub max_radius_m: f64,
    /// How the values were obtained.
    pub method: MassMethod,
    /// Why the exact method was not used, or other caveats.
    pub warnings: Vec<String>,
}

/// A mass-property failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MassError {
    /// The density is not a positive finite number.
    #[error("density {0} kg/m^3 is not a positive finite number")]
    InvalidDensity(f64),
    /// The mesh encloses no volume.
    #[error("mesh {name} encloses no volume ({method} method)")]
    NoVolume {
        /// The mesh.
        name: String,
        /// The method that found none.
        method: &'static str,
    },
}

/// Volume integrals of a region: volume, first and second moments about `origin`.
#[derive(Debug, Clone, Copy)]
struct Moments {
    origin: Point3<f64>,
    volume: f64,
    first: Vector3<f64>,
    second: Matrix3<f64>,
}

impl Moments {
    fn new(origin: Point3<f64>) -> Self {
        Self {
            origin,
            volume: 0.0,
            first: Vector3::zeros(),
            second: Matrix3::zeros(),
        }
    }

    /// Adds the signed tetrahedron (origin, a, b, c); a, b, c relative to the origin.
    fn add_tetrahedron(&mut self, a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) {
        let v = a.dot(&b.cross(c)) / 6.0;
        let s = a + b + c;
        self.volume += v;
        self.first += s * (v / 4.0);
        // The tetrahedron's covariance: V/20 (sum_k v_k v_k^T + s s^T), with v_0 = 0.
        self.second +=
            (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose())
                * (v / 20.0);
    }

    fn finish(
        &self,
        name: &str,
        density: f64,
        method: MassMethod,
        mesh: &TriMesh,
        warnings: Vec<String>,
    ) -> Result<MassProperties, MassError> {
        if !(self.volume.is_finite() && self.volume > 0.0) {
            return Err(MassError::NoVolume {
                name: name.to_string(),
                method: method.name(),
            });
        }
        let com_rel = self.first / self.volume;
        let central = self.second - com_rel * com_rel.transpose() * self.volume;
        let inertia = (Matrix3::identity() * central.trace() - central) * density;
        // Symmetrise: the two halves are equal up to rounding.
        let inertia = (inertia + inertia.transpose()) * 0.5;
        let com = self.origin + com_rel;
        let max_radius = mesh
            .vertices
            .iter()
            .map(|p| (p - com).norm())
            .fold(0.0, f64::max);
        Ok(MassProperties {
            volume_m3: self.volume,
            density_kg_m3: density,
            mass_kg: self.volume * density,
            center_of_mass: com,
            inertia_kg_m2: inertia,
            max_radius_m: max_radius,
            method,
            warnings,
        })
    }
}

/// Mass properties of `mesh` at `density`, choosing the exact method where it is valid.
pub fn mass_properties(mesh: &Mesh, density_kg_m3: f64) -> Result<MassProperties, MassError> {
    if !(density_kg_m3.is_finite() && density_kg_m3 > 0.0) {
        return Err(MassError::InvalidDensity(density_kg_m3));
    }
    match exact_blocker(mesh) {
        None => exact(&mesh.name, &mesh.tri, density_kg_m3, Vec::new()),
        Some(reason) => {
            let warning = format!(
                "{reason}: mass properties from voxel solidification ({DEFAULT_VOXELS} cells along the longest side), approximate"
            );
            voxel_parity(
                &mesh.name,
                &mesh.tri,
                density_kg_m3,
                DEFAULT_VOXELS,
                vec![warning],
            )
        }
    }
}

/// Why the exact method would be wrong for this mesh, if it would.
fn exact_blocker(mesh: &Mesh) -> Option<String> {
    let shells = &mesh.report.shells;
    if let Some(s) = shells.iter().find(|s| !s.orientable) {
        return Some(format!(
            "a shell of {} triangles has no consistent winding",
            s.triangles
        ));
    }
    if !mesh.report.watertight {
        return Some("the mesh is not closed".to_string());
    }
    if shells.iter().any(|s| s.overlaps_another) {
        return Some("shells intersect each other".to_string());
    }
    for (i, shell) in shells.iter().enumerate() {
        let mut depth = 0usize;
        let mut cursor = shell.inside_of;
        while let Some(j) = cursor {
            depth += 1;
            cursor = shells
                .get(j)
                .and_then(|s| s.inside_of)
                .filter(|_| depth <= shells.len());
        }
        if depth % 2 == 1 && !shell.cavity {
            return Some(format!("shell {i} is a solid inside another solid"));
        }
    }
    None
}

/// Exact mass properties of a closed, consistently wound mesh.
pub fn exact(
    name: &str,
    mesh: &TriMesh,
    density_kg_m3: f64,
    warnings: Vec<String>,
) -> Result<MassProperties, MassError> {
    // Integrate about the vertex centroid: far-off meshes keep their precision.
    let origin = centroid(mesh);
    let mut m = Moments::new(origin);
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.vertices[i as usize] - origin);
        m.add_tetrahedron(&a, &b, &c);
    }
    m.finish(name, density_kg_m3, MassMethod::Exact, mesh, warnings)
}

fn centroid(mesh: &TriMesh) -> Point3<f64> {
    let sum = mesh
        .vertices
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.coords);
    Point3::from(sum / mesh.vertices.len().max(1) as f64)
}

/// Mass properties of the solid a soup bounds, by voxel solidification.
///
/// Rays along x, y and z through every column of a grid (`resolution` cells along
/// the longest side) collect the surface crossings with their direction (entering
/// or leaving by the winding). Where they balance, a cell is inside when the
/// winding number before it is positive (so solids inside solids form a union and
/// inward-wound cavities stay hollow); where they do not (a hole or a wrong
/// winding on the way) but their count is even, a cell is inside when an odd
/// number of crossings lies before it; otherwise the column casts no vote. A cell
/// is solid when at least half of the valid votes say inside. Every solid cell
/// adds its exact cube moments.
pub fn voxel_parity(
    name: &str,
    mesh: &TriMesh,
    density_kg_m3: f64,
    resolution: usize,
    warnings: Vec<String>,
) -> Result<MassProperties, MassError> {
    let method = MassMethod::VoxelParity { resolution };
    let no_volume = || MassError::NoVolume {
        name: name.to_string(),
        method: method.name(),
    };
    let (lo, hi) = mesh.bbox().ok_or_else(no_volume)?;
    let extent = hi - lo;
    let longest = extent.max();
    if longest.is_nan() || longest <= 0.0 {
        return Err(no_volume());
    }
    let h = longest / resolution.max(1) as f64;
    let dims = [0, 1, 2].map(|a| ((extent[a] / h).ceil() as usize).max(1));
    let origin = lo;
    let cells = dims[0] * dims[1] * dims[2];
    let mut inside = vec![0u8; cells];
    let mut valid = vec![0u8; cells];
    let index = |i: usize, j: usize, k: usize| (k * dims[1] + j) * dims[0] + i;

    let mut hits: Vec<(f64, i32)> = Vec::new();
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let bins = ColumnBins::new(mesh, &origin, h, [dims[u], dims[v]], u, v);
        for cu in 0..dims[u] {
            for cv in 0..dims[v] {
                // Off-centre by an irrational fraction: rays through exact edges and
                // vertices of axis-aligned meshes would double-count crossings.
                let pu = origin[u] + (cu as f64 + 0.5 + 0.013_7 * std::f64::consts::SQRT_2) * h;
                let pv = origin[v] + (cv as f64 + 0.5 + 0.011_3 * std::f64::consts::PI) * h;
                hits.clear();
                for &t in bins.column(cu, cv) {
                    let [a, b, c] = mesh.triangles[t as usize].map(|i| mesh.vertices[i as usize]);
                    if let Some(hit) = ray_crossing([a, b, c], u, v, axis, pu, pv) {
                        hits.push(hit);
                    }
                }
                let balanced = hits.iter().map(|h| h.1).sum::<i32>() == 0;
                if !balanced && hits.len() % 2 == 1 {
                    continue;
                }
                hits.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
                let mut next_hit = 0;
                let mut winding = 0;
                for ca in 0..dims[axis] {
                    let pa = origin[axis] + (ca as f64 + 0.5) * h;
                    while next_hit < hits.len() && hits[next_hit].0 < pa {
                        winding += hits[next_hit].1;
                        next_hit += 1;
                    }
                    let solid = if balanced {
                        winding > 0
                    } else {
                        next_hit % 2 == 1
                    };
                    let mut ijk = [0usize; 3];
                    ijk[axis] = ca;
                    ijk[u] = cu;
                    ijk[v] = cv;
                    let cell = index(ijk[0], ijk[1], ijk[2]);
                    valid[cell] += 1;
                    if solid {
                        inside[cell] += 1;
                    }
                }
            }
        }
    }

    let mut m = Moments::new(origin);
    let cube = h * h * h;
    let cube_second = Matrix3::identity() * (cube * h * h / 12.0);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let cell = index(i, j, k);
                let (yes, votes) = (inside[cell], valid[cell]);
                if votes == 0 || yes == 0 || 2 * yes < votes {
                    continue;
                }
                let c = Vector3::new(
                    (i as f64 + 0.5) * h,
                    (j as f64 + 0.5) * h,
                    (k as f64 + 0.5) * h,
                );
                m.volume += cube;
                m.first += c * cube;
                m.second += c * c.transpose() * cube + cube_second;
            }
        }
    }
    m.finish(name, density_kg_m3, method, mesh, warnings)
}

/// Where the line `{x_u = pu, x_v = pv}` crosses a triangle, as its `axis`
/// coordinate, with +1 where the line enters the solid (the outward normal points
/// against the axis) and -1 where it leaves.
fn ray_crossing(
    tri: [Point3<f64>; 3],
    u: usize,
    v: usize,
    axis: usize,
    pu: f64,
    pv: f64,
) -> Option<(f64, i32)> {
    let [a, b, c] = tri;
    let edge = |p: &Point3<f64>, q: &Point3<f64>| {
        (q[u] - p[u]) * (pv - p[v]) - (q[v] - p[v]) * (pu - p[u])
    };
    let (wa, wb, wc) = (edge(&b, &c), edge(&c, &a), edge(&a, &b));
    let inside = (wa >= 0.0 && wb >= 0.0 && wc >= 0.0) || (wa <= 0.0 && wb <= 0.0 && wc <= 0.0);
    let sum = wa + wb + wc;
    if !inside || sum == 0.0 {
        return None;
    }
    // `sum` is twice the signed projected area: its sign is the normal's along `axis`.
    let entering = if sum < 0.0 { 1 } else { -1 };
    Some(((wa * a[axis] + wb * b[axis] + wc * c[axis]) / sum, entering))
}

/// Triangles binned by the grid columns (perpendicular to one axis) their projection covers.
struct ColumnBins {
    dims: [usize; 2],
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl ColumnBins {
    fn new(
        mesh: &TriMesh,
        origin: &Point3<f64>,
        h: f64,
        dims: [usize; 2],
        u: usize,
        v: usize,
    ) -> Self {
        let range = |t: &[u32; 3]| {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
            let cell = |x: f64, o: f64, n: usize| {
                (((x - o) / h - 0.5).floor().max(-1.0) as isize + 1).clamp(0, n as isize) as usize
            };
            let lo_u = a[u].min(b[u]).min(c[u]);
            let hi_u = a[u].max(b[u]).max(c[u]);
            let lo_v = a[v].min(b[v]).min(c[v]);
            let hi_v = a[v].max(b[v]).max(c[v]);
            // Columns whose ray coordinate (centre plus a small offset) can fall inside.
            (
                cell(lo_u - h, origin[u], dims[0]),
                cell(hi_u, origin[u], dims[0]),
                cell(lo_v - h, origin[v], dims[1]),
                cell(hi_v, origin[v], dims[1]),
            )
        };
        let columns = dims[0] * dims[1];
        let mut counts = vec![0u32; columns + 1];
        for t in &mesh.triangles {
            let (u0, u1, v0, v1) = range(t);
            for cu in u0..u1.min(dims[0]) {
                for cv in v0..v1.min(dims[1]) {
                    counts[cu * dims[1] + cv + 1] += 1;
                }
            }
        }
        for k in 0..columns {
            counts[k + 1] += counts[k];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; counts[columns] as usize];
        for (ti, t) in mesh.triangles.iter().enumerate() {
            let (u0, u1, v0, v1) = range(t);
            for cu in u0..u1.min(dims[0]) {
                for cv in v0..v1.min(dims[1]) {
                    let slot = &mut fill[cu * dims[1] + cv];
                    items[*slot as usize] = ti as u32;
                    *slot += 1;
                }
            }
        }
        Self {
            dims,
            starts: counts,
            items,
        }
    }

    fn column(&self, cu: usize, cv: usize) -> &[u32] {
        let c = cu * self.dims[1] + cv;
        &self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{PolygonSoup, Scale};

    fn cube_soup(size: [f64; 3], offset: [f64; 3]) -> PolygonSoup {
        let mut s = PolygonSoup::default();
        for k in 0..8 {
            let c = [(k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64];
            s.positions
                .push([0, 1, 2].map(|a| offset[a] + c[a] * size[a]));
        }
        for q in [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ] {
            s.push_face(&q);
        }
        s
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-300)
    }

    #[test]
    fn box_matches_the_closed_form() {
        let (a, b, c) = (0.3, 0.2, 0.1);
        let mesh = Mesh::from_soup(
            "box",
            &cube_soup([a, b, c], [1.0, -2.0, 3.0]),
            Scale::Factor(1.0),
        )
        .unwrap();
        let m = mass_properties(&mesh, 1000.0).unwrap();
        assert_eq!(m.method, MassMethod::Exact);
        let mass = a * b * c * 1000.0;
        assert!(close(m.volume_m3, a * b * c, 1e-12));
        assert!((m.center_of_mass - Point3::new(1.15, -1.9, 3.05)).norm() < 1e-12);
        assert!(close(
            m.inertia_kg_m2[(0, 0)],
            mass * (b * b + c * c) / 12.0,
            1e-10
        ));
        assert!(close(
            m.inertia_kg_m2[(1, 1)],
            mass * (a * a + c * c) / 12.0,
            1e-10
        ));
        assert!(close(
            m.inertia_kg_m2[(2, 2)],
            mass * (a * a + b * b) / 12.0,
            1e-10
        ));
        assert!(m.inertia_kg_m2[(0, 1)].abs() < 1e-15);
        let r = (a * a + b * b + c * c).sqrt() / 2.0;
        assert!(close(m.max_radius_m, r, 1e-12));
    }

    #[test]
    fn cavity_subtracts_and_solid_in_solid_does_not_double() {
        let mut soup = cube_soup([1.0; 3], [0.0; 3]);
        let inner = cube_soup([0.5; 3], [0.25; 3]);
        let base = soup.positions.len() as u32;
        soup.positions.extend(inner.positions.iter());
        // Inner cube wound inward: a hollow.
        for f in inner.faces() {
            let flipped: Vec<u32> = f.iter().rev().map(|i| i + base).collect();
            soup.push_face(&flipped);
        }
        let mesh = Mesh::from_soup("hollow", &soup, Scale::Factor(1.0)).unwrap();
        let m = mass_properties(&mesh, 1.0).unwrap();
        assert_eq!(m.method, MassMethod::Exact);
        assert!(close(m.volume_m3, 1.0 - 0.125, 1e-12), "{}", m.volume_m3);

        let mut soup = cube_soup([1.0; 3], [0.0; 3]);
        for f in inner.faces() {
            let same: Vec<u32> = f.iter().map(|i| i + base).collect();
            soup.push_face(&same);
        }
        soup.positions.extend(inner.positions.iter());
        let mesh = Mesh::from_soup("solid-in-solid", &soup, Scale::Factor(1.0)).unwrap();
        let m = mass_properties(&mesh, 1.0).unwrap();
        assert!(matches!(m.method, MassMethod::VoxelParity { .. }));
        assert!(close(m.volume_m3, 1.0, 0.02), "{}", m.volume_m3);
        assert!(!m.warnings.is_empty());
    }

    #[test]
    fn voxels_agree_with_exact_on_a_closed_mesh() {
        let mesh = Mesh::from_soup(
            "box",
            &cube_soup([0.3, 0.2, 0.1], [0.0; 3]),
            Scale::Factor(1.0),
        )
        .unwrap();
        let e = exact("box", &mesh.tri, 1000.0, vec![]).unwrap();
        let v = voxel_parity("box", &mesh.tri, 1000.0, 120, vec![]).unwrap();
        assert!(
            close(v.volume_m3, e.volume_m3, 0.02),
            "{} vs {}",
            v.volume_m3,
            e.volume_m3
        );
        assert!((v.center_of_mass - e.center_of_mass).norm() < 0.003);
        for d in 0..3 {
            assert!(close(
                v.inertia_kg_m2[(d, d)],
                e.inertia_kg_m2[(d, d)],
                0.05
            ));
        }
    }

    #[test]
    fn open_box_gets_a_physical_answer_with_a_warning() {
        let mut soup = cube_soup([0.3, 0.2, 0.1], [0.0; 3]);
        // Remove the top face: an open box (a soup).
        let keep: Vec<Vec<u32>> = soup
            .faces()
            .enumerate()
            .filter(|(k, _)| *k != 1)
            .map(|(_, f)| f.to_vec())
            .collect();
        soup.indices.clear();
        soup.face_ends.clear();
        for f in &keep {
            soup.push_face(f);
        }
        let mesh = Mesh::from_soup("open", &soup, Scale::Factor(1.0)).unwrap();
        let m = mass_properties(&mesh, 1000.0).unwrap();
        assert!(matches!(m.method, MassMethod::VoxelParity { .. }));
        assert!(!m.warnings.is_empty());
        // Two of three axes see the box as solid: the solid box is recovered.
        assert!(close(m.volume_m3, 0.006, 0.03), "{}", m.volume_m3);
    }

    #[test]
    fn bad_density_is_an_error() {
        let mesh =
            Mesh::from_soup("box", &cube_soup([1.0; 3], [0.0; 3]), Scale::Factor(1.0)).unwrap();
        assert!(mass_properties(&mesh, f64::NAN).is_err());
        assert!(mass_properties(&mesh, -1.0).is_err());
    }
}

//! Python bindings of tgrasp: the private native module `tgrasp._native`.
//!
//! The public API is the pure-Python package `tgrasp`, which wraps these
//! functions; everything here takes and returns plain numbers, strings and numpy
//! arrays, and releases the GIL while Rust computes.

use pyo3::prelude::*;

/// The native module behind the `tgrasp` Python package.
#[pymodule]
mod _native {
    use nalgebra::Point3;
    use numpy::ndarray::{Array1, Array2};
    use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
    use pyo3::exceptions::{PyKeyError, PyValueError};
    use pyo3::prelude::*;
    use tg_core::mass::mass_properties;
    use tg_core::mesh::{Mesh, Scale, TriMesh};
    use tg_core::sample::{Parameterisation, PregraspMapper, SurfaceSampler};
    use tg_core::stream::{Stream, object_id};
    use tg_core::summary::MeshSummary;

    /// The version of the Rust core the module was built from.
    #[pymodule_export]
    #[expect(non_upper_case_globals, reason = "Python's dunder name")]
    const __version__: &str = env!("CARGO_PKG_VERSION");

    /// Vertices (V, 3) float64 metres, triangles (F, 3) uint32 and the summary as JSON.
    type MeshParts<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<u32>>, String);

    fn parts<'py>(py: Python<'py>, mesh: &Mesh, density: f64) -> PyResult<MeshParts<'py>> {
        let mass =
            mass_properties(mesh, density).map_err(|e| PyValueError::new_err(format!("{e}")))?;
        let summary = MeshSummary::new(mesh, &mass);
        let json =
            serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(format!("{e}")))?;
        let v: Vec<f64> = mesh
            .tri
            .vertices
            .iter()
            .flat_map(|p| [p.x, p.y, p.z])
            .collect();
        let t: Vec<u32> = mesh.tri.triangles.iter().flatten().copied().collect();
        let vertices = Array2::from_shape_vec((mesh.tri.vertices.len(), 3), v)
            .map_err(|e| PyValueError::new_err(format!("{e}")))?;
        let triangles = Array2::from_shape_vec((mesh.tri.triangles.len(), 3), t)
            .map_err(|e| PyValueError::new_err(format!("{e}")))?;
        Ok((vertices.into_pyarray(py), triangles.into_pyarray(py), json))
    }

    /// Loads, repairs and scales a mesh file; see `tgrasp.load_mesh`.
    #[pyfunction]
    #[pyo3(signature = (path, scale=None, size_m=None, density=1000.0))]
    fn load_mesh<'py>(
        py: Python<'py>,
        path: std::path::PathBuf,
        scale: Option<f64>,
        size_m: Option<f64>,
        density: f64,
    ) -> PyResult<MeshParts<'py>> {
        let scale = match (scale, size_m) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err("give scale or size_m, not both"));
            }
            (_, Some(size)) => Scale::LongestSideM(size),
            (Some(f), None) => Scale::Factor(f),
            (None, None) => Scale::Factor(1.0),
        };
        let mesh = py
            .detach(|| Mesh::load(&path, scale))
            .map_err(|e| PyValueError::new_err(format!("{e}")))?;
        parts(py, &mesh, density)
    }

    /// The names of the built-in objects, in catalogue order.
    #[pyfunction]
    fn builtin_names() -> Vec<&'static str> {
        tg_core::objects::catalogue()
            .iter()
            .map(|s| s.name)
            .collect()
    }

    /// Builds a built-in object; see `tgrasp.builtin_object`.
    #[pyfunction]
    #[pyo3(signature = (name, density=1000.0))]
    fn builtin_object<'py>(py: Python<'py>, name: &str, density: f64) -> PyResult<MeshParts<'py>> {
        let tri = tg_core::objects::build(name)
            .ok_or_else(|| PyKeyError::new_err(format!("no built-in object named {name:?}")))?;
        let mesh =
            Mesh::from_trimesh(name, tri).map_err(|e| PyValueError::new_err(format!("{e}")))?;
        parts(py, &mesh, density)
    }

    fn value_error(e: impl std::fmt::Display) -> PyErr {
        PyValueError::new_err(format!("{e}"))
    }

    /// Rebuilds a mesh from (V, 3) vertices and (F, 3) triangles.
    fn trimesh(
        vertices: &PyReadonlyArray2<'_, f64>,
        triangles: &PyReadonlyArray2<'_, u32>,
    ) -> PyResult<TriMesh> {
        let v = vertices.as_array();
        let t = triangles.as_array();
        if v.ncols() != 3 || t.ncols() != 3 {
            return Err(PyValueError::new_err(
                "vertices must be (V, 3) and triangles (F, 3)",
            ));
        }
        Ok(TriMesh {
            vertices: v
                .rows()
                .into_iter()
                .map(|r| Point3::new(r[0], r[1], r[2]))
                .collect(),
            triangles: t.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
        })
    }

    /// Surface points from (N, 2) unit-square points (thesis eq. 6.19): points, triangles, outward normals.
    #[pyfunction]
    #[allow(clippy::type_complexity)]
    fn sample_surface<'py>(
        py: Python<'py>,
        vertices: PyReadonlyArray2<'py, f64>,
        triangles: PyReadonlyArray2<'py, u32>,
        u: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray2<f64>>,
    )> {
        let mesh = trimesh(&vertices, &triangles)?;
        let u = u.as_array();
        if u.ncols() != 2 {
            return Err(PyValueError::new_err("u must be (N, 2)"));
        }
        let rows: Vec<[f64; 2]> = u.rows().into_iter().map(|r| [r[0], r[1]]).collect();
        let (points, tris, normals) = py
            .detach(|| -> Result<_, tg_core::sample::SampleError> {
                let sampler = SurfaceSampler::new(&mesh)?;
                let mut points = Vec::with_capacity(3 * rows.len());
                let mut tris = Vec::with_capacity(rows.len());
                let mut normals = Vec::with_capacity(3 * rows.len());
                for [s0, s1] in &rows {
                    let p = sampler.sample(*s0, *s1);
                    points.extend([p.point.x, p.point.y, p.point.z]);
                    tris.push(p.triangle as u32);
                    normals.extend([p.normal.x, p.normal.y, p.normal.z]);
                }
                Ok((points, tris, normals))
            })
            .map_err(value_error)?;
        let n = rows.len();
        Ok((
            Array2::from_shape_vec((n, 3), points)
                .map_err(value_error)?
                .into_pyarray(py),
            Array1::from_vec(tris).into_pyarray(py),
            Array2::from_shape_vec((n, 3), normals)
                .map_err(value_error)?
                .into_pyarray(py),
        ))
    }

    /// Pregrasps from (N, 6) hypercube points (thesis 5.3.1.2, 6.4.1):
    /// palm positions (N, 3), quaternions (N, 4) as (w, x, y, z), spreads (N,), targets (N, 3).
    #[pyfunction]
    #[pyo3(signature = (vertices, triangles, com, max_radius, x, param="unbiased", tau_g=0.1, standoff_m=None))]
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn map_pregrasps<'py>(
        py: Python<'py>,
        vertices: PyReadonlyArray2<'py, f64>,
        triangles: PyReadonlyArray2<'py, u32>,
        com: [f64; 3],
        max_radius: f64,
        x: PyReadonlyArray2<'py, f64>,
        param: &str,
        tau_g: f64,
        standoff_m: Option<f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray2<f64>>,
    )> {
        let param = match param {
            "unbiased" => Parameterisation::Unbiased,
            "minimal" => Parameterisation::Minimal,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown parameterisation {other:?} (unbiased or minimal)"
                )));
            }
        };
        let mesh = trimesh(&vertices, &triangles)?;
        let x = x.as_array();
        if x.ncols() != 6 {
            return Err(PyValueError::new_err("x must be (N, 6)"));
        }
        let rows: Vec<[f64; 6]> = x
            .rows()
            .into_iter()
            .map(|r| [r[0], r[1], r[2], r[3], r[4], r[5]])
            .collect();
        let out = py
            .detach(|| -> Result<_, tg_core::sample::SampleError> {
                let mut mapper =
                    PregraspMapper::new(&mesh, Point3::from(com), max_radius)?.with_tau_g(tau_g)?;
                if let Some(s) = standoff_m {
                    mapper = mapper.with_standoff(s)?;
                }
                let mut pos = Vec::with_capacity(3 * rows.len());
                let mut quat = Vec::with_capacity(4 * rows.len());
                let mut spread = Vec::with_capacity(rows.len());
                let mut target = Vec::with_capacity(3 * rows.len());
                for row in &rows {
                    let g = mapper.map(param, row);
                    let p = g.pose.position;
                    let q = g.pose.orientation.quaternion();
                    pos.extend([p.x, p.y, p.z]);
                    quat.extend([q.w, q.i, q.j, q.k]);
                    spread.push(g.spread);
                    target.extend([g.target.x, g.target.y, g.target.z]);
                }
                Ok((pos, quat, spread, target))
            })
            .map_err(value_error)?;
        let n = rows.len();
        Ok((
            Array2::from_shape_vec((n, 3), out.0)
                .map_err(value_error)?
                .into_pyarray(py),
            Array2::from_shape_vec((n, 4), out.1)
                .map_err(value_error)?
                .into_pyarray(py),
            Array1::from_vec(out.2).into_pyarray(py),
            Array2::from_shape_vec((n, 3), out.3)
                .map_err(value_error)?
                .into_pyarray(py),
        ))
    }

    /// Points of [0, 1)^k from the counter-based stream of (seed, object, index), one row per index.
    #[pyfunction]
    fn stream_points<'py>(
        py: Python<'py>,
        run_seed: u64,
        object: &str,
        indices: PyReadonlyArray1<'py, u64>,
        k: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let id = object_id(object);
        let idx: Vec<u64> = indices.as_array().iter().copied().collect();
        let values = py.detach(|| {
            let mut out = Vec::with_capacity(idx.len() * k);
            for &i in &idx {
                let mut s = Stream::new(run_seed, id, i);
                out.extend((0..k).map(|_| s.next_f64()));
            }
            out
        });
        Ok(Array2::from_shape_vec((idx.len(), k), values)
            .map_err(value_error)?
            .into_pyarray(py))
    }
}

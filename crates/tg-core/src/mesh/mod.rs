//! Triangle meshes: loading (OFF, OBJ, STL, PLY), validation, repair and scaling.
//!
//! Every parser produces a [`PolygonSoup`]; [`Mesh::from_soup`] then triangulates,
//! welds, drops degenerate faces, finds shells and orients them outward, and
//! reports what it did.

mod obj;
mod off;
mod ply;
mod repair;
mod stl;
mod triangulate;

use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};

pub use obj::write_obj;
pub use off::write_off;
pub use repair::RepairReport;

/// Where in a file a parse error happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// A 1-based line number of a text file.
    Line(usize),
    /// A 0-based byte offset into a binary file.
    Byte(u64),
    /// The file as a whole (e.g. an empty mesh).
    File,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(n) => write!(f, "line {n}"),
            Location::Byte(b) => write!(f, "byte {b}"),
            Location::File => write!(f, "file"),
        }
    }
}

/// A parse failure inside one file, before the path is known.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// Where the problem is.
    pub location: Location,
    /// What is wrong, in words a user can act on.
    pub message: String,
}

impl ParseError {
    /// A parse error at `location`.
    pub fn new(location: Location, message: impl Into<String>) -> Self {
        Self {
            location,
            message: message.into(),
        }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.location, self.message)
    }
}

impl std::error::Error for ParseError {}

/// The mesh file formats we read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// Object File Format (the Princeton Shape Benchmark's).
    Off,
    /// Wavefront OBJ.
    Obj,
    /// STL, ASCII or binary.
    Stl,
    /// Stanford PLY, ASCII or binary (either endianness).
    Ply,
}

impl Format {
    /// The format a file name's extension names, if any (case-insensitive).
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "off" => Some(Self::Off),
            "obj" => Some(Self::Obj),
            "stl" => Some(Self::Stl),
            "ply" => Some(Self::Ply),
            _ => None,
        }
    }

    /// Parses `bytes` in this format.
    pub fn parse(self, bytes: &[u8]) -> Result<PolygonSoup, ParseError> {
        match self {
            Self::Off => off::parse(bytes),
            Self::Obj => obj::parse(bytes),
            Self::Stl => stl::parse(bytes),
            Self::Ply => ply::parse(bytes),
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Off => "OFF",
            Self::Obj => "OBJ",
            Self::Stl => "STL",
            Self::Ply => "PLY",
        })
    }
}

/// Polygons as read from a file: positions in file units, faces of any size.
///
/// Faces are stored flat: face `k` has the corners
/// `indices[face_ends[k-1]..face_ends[k]]` (with `face_ends[-1] = 0`).
/// Parsers guarantee every index is `< positions.len()` and every coordinate is finite.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PolygonSoup {
    /// Vertex positions, in the file's units.
    pub positions: Vec<[f64; 3]>,
    /// All face corners, concatenated.
    pub indices: Vec<u32>,
    /// The exclusive end of each face in `indices`.
    pub face_ends: Vec<u32>,
}

impl PolygonSoup {
    /// Number of faces.
    pub fn face_count(&self) -> usize {
        self.face_ends.len()
    }

    /// Appends one face (its corner indices).
    pub fn push_face(&mut self, corners: &[u32]) {
        self.indices.extend_from_slice(corners);
        // A u32 end caps a soup at 4 billion corners; parsers check sizes first.
        self.face_ends.push(self.indices.len() as u32);
    }

    /// The corners of every face, in order.
    pub fn faces(&self) -> impl Iterator<Item = &[u32]> + '_ {
        let mut start = 0usize;
        self.face_ends.iter().map(move |&end| {
            let end = end as usize;
            let face = self.indices.get(start..end).unwrap_or(&[]);
            start = end;
            face
        })
    }
}

/// An indexed triangle mesh in metres (or in file units before scaling).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// The three corners of triangle `t`.
    ///
    /// Indices are valid by construction (every constructor checks them).
    pub fn corners(&self, t: usize) -> [Point3<f64>; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// The (unnormalised) normal of triangle `t`: twice its area times its unit normal.
    pub fn area_normal(&self, t: usize) -> Vector3<f64> {
        let [a, b, c] = self.corners(t);
        (b - a).cross(&(c - a))
    }

    /// The axis-aligned bounding box, or `None` for a mesh with no vertices.
    pub fn bbox(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let first = *self.vertices.first()?;
        Some(
            self.vertices
                .iter()
                .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))),
        )
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| 0.5 * self.area_normal(t).norm())
            .sum()
    }
}

/// How to bring a mesh from file units to metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// Multiply every coordinate by this factor.
    Factor(f64),
    /// Scale uniformly so the longest bounding-box side is this many metres.
    LongestSideM(f64),
}

impl Default for Scale {
    fn default() -> Self {
        Self::Factor(1.0)
    }
}

/// A mesh failure: which file, where in it, and what.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read.
    #[error("cannot read mesh {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The extension names no format we read.
    #[error("unknown mesh format for {path} (expected .off, .obj, .stl or .ply)")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// The file's content is malformed.
    #[error("invalid {format} mesh {path}: {error}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// Its format.
        format: Format,
        /// Where and what.
        error: ParseError,
    },
    /// The mesh has nothing usable left (no faces, or only degenerate ones).
    #[error("mesh {name} is empty: {reason}")]
    Empty {
        /// The file or object name.
        name: String,
        /// Why nothing is left.
        reason: String,
    },
    /// A scale that cannot give a physical mesh.
    #[error("mesh {name}: invalid scale: {reason}")]
    InvalidScale {
        /// The file or object name.
        name: String,
        /// Why.
        reason: String,
    },
}

/// A validated, repaired triangle mesh in metres, with the report of what was done.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// File name or object name, for messages.
    pub name: String,
    /// The repaired mesh in metres: welded, no degenerate faces, shells wound outward.
    pub tri: TriMesh,
    /// The factor that took file units to metres.
    pub scale_factor: f64,
    /// What loading and repair found and changed.
    pub report: RepairReport,
}

impl Mesh {
    /// Loads a mesh file (format from the extension), repairs it and scales it to metres.
    pub fn load(path: &Path, scale: Scale) -> Result<Self, MeshError> {
        let format = Format::from_path(path).ok_or_else(|| MeshError::UnknownFormat {
            path: path.to_path_buf(),
        })?;
        let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let soup = format.parse(&bytes).map_err(|error| MeshError::Parse {
            path: path.to_path_buf(),
            format,
            error,
        })?;
        Self::from_soup(&path.display().to_string(), &soup, scale)
    }

    /// Triangulates, repairs and scales a polygon soup.
    pub fn from_soup(name: &str, soup: &PolygonSoup, scale: Scale) -> Result<Self, MeshError> {
        let (tri, triangulation_failures) = triangulate::triangulate(soup);
        let (tri, mut report) = repair::repair(name, tri)?;
        report.polygons_in = soup.face_count();
        report.polygons_not_triangulated = triangulation_failures;
        let factor = scale_factor(name, &tri, scale)?;
        let tri = TriMesh {
            vertices: tri.vertices.iter().map(|p| p * factor).collect(),
            triangles: tri.triangles,
        };
        Ok(Self {
            name: name.to_string(),
            tri,
            scale_factor: factor,
            report,
        })
    }
}

impl Mesh {
    /// Repairs an in-memory mesh already in metres (e.g. a built-in object).
    pub fn from_trimesh(name: &str, tri: TriMesh) -> Result<Self, MeshError> {
        let polygons = tri.triangles.len();
        let (tri, mut report) = repair::repair(name, tri)?;
        report.polygons_in = polygons;
        Ok(Self {
            name: name.to_string(),
            tri,
            scale_factor: 1.0,
            report,
        })
    }
}

/// The factor that realises `scale` on `tri` (in file units).
fn scale_factor(name: &str, tri: &TriMesh, scale: Scale) -> Result<f64, MeshError> {
    let invalid = |reason: String| MeshError::InvalidScale {
        name: name.to_string(),
        reason,
    };
    let factor = match scale {
        Scale::Factor(f) => f,
        Scale::LongestSideM(target) => {
            if !(target.is_finite() && target > 0.0) {
                return Err(invalid(format!(
                    "longest side {target} m is not a positive length"
                )));
            }
            let (lo, hi) = tri
                .bbox()
                .ok_or_else(|| invalid("mesh has no vertices".into()))?;
            let longest = (hi - lo).max();
            if longest <= 0.0 {
                return Err(invalid("mesh has zero extent".into()));
            }
            target / longest
        }
    };
    if !(factor.is_finite() && factor > 0.0) {
        return Err(invalid(format!(
            "factor {factor} is not a positive finite number"
        )));
    }
    Ok(factor)
}

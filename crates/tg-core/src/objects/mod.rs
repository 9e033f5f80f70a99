//! The built-in procedural object set: 20 watertight, metric kitchen objects
//! like the thesis' test objects (thesis figures 6.3-6.6), with a suggested
//! train / validation / test split over disjoint objects (thesis 6.3).
//!
//! Every mesh is in metres, in its own object frame, with its bounding box
//! centred at the origin. Frame convention, the same for all objects:
//! - +x is the main axis: the symmetry axis of revolved objects pointing up
//!   (bottles, glass, mug, pawn, cone tip at -x), or the handle-to-working-end
//!   axis of tools (knives and swords toward the tip, hammers and axes toward
//!   the head, spoons toward the bowl);
//! - flat things lie in the xy-plane: blades and spatula faces face +-z, single
//!   cutting edges point to -y, hammer and axe heads extend along y (the axe's
//!   bit toward +y), the mug's handle is on +y.
//!
//! Every object is one closed, consistently wound (counter-clockwise seen from
//! outside) 2-manifold shell with no duplicate vertices and no internal faces:
//! its surface is exactly the boundary of the solid. All are of sphere
//! topology but the mug (genus 1: its handle is a tube joined to the wall at
//! both ends). Objects designed as several parts (handle and head, blade and
//! handle, body and handle) are modelled as parts that touch over a patch and
//! share no volume, then fused: the faces of the contact region, which would
//! lie inside the solid, are removed, the rest of each contact face is
//! re-triangulated and the two outlines are stitched where they meet (see
//! `Builder::fuse`). The fused mesh encloses exactly the union of the parts.
//! All geometry is computed from fixed parameters: building is deterministic.

mod blades;
mod build;
mod misc;
mod planar;
mod tools;
mod utensils;
mod vessels;

#[cfg(test)]
mod tests;

pub use build::Built;

use nalgebra::Point3;

use crate::mesh::TriMesh;

/// Which learning set an object is suggested for (disjoint objects, thesis 6.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training set.
    Train,
    /// Validation set.
    Val,
    /// Test set.
    Test,
}

/// One built-in object of the catalogue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct ObjectSpec {
    /// Unique name, also the file stem (`kitchen_knife`).
    pub name: &'static str,
    /// Coarse category shared across splits (`blade`, `tool`, `container`, `utensil`, `other`).
    pub category: &'static str,
    /// Suggested learning set.
    pub split: Split,
    /// What it is, its main dimensions and how many shells it has.
    pub description: &'static str,
}

const fn spec(
    name: &'static str,
    category: &'static str,
    split: Split,
    description: &'static str,
) -> ObjectSpec {
    ObjectSpec {
        name,
        category,
        split,
        description,
    }
}

use Split::{Test, Train, Val};

// The split follows the spirit of thesis 6.3: ten training objects of varied
// geometry; validation and test objects are different objects of the same
// categories (every category appears in every split), the test set holding a
// common bottle, an axe that resembles no training object, and a spatula.
static CATALOGUE: [ObjectSpec; 20] = [
    spec(
        "meat_cleaver",
        "blade",
        Train,
        "meat cleaver, 180 x 90 mm rectangular blade, 4 mm spine, 24 deg edge, 120 mm handle; 1 shell (blade and handle fused at the heel plane)",
    ),
    spec(
        "dagger",
        "blade",
        Train,
        "dagger, 180 mm double-edged diamond-section blade, 24 deg edges, guard, grip, pommel; 1 shell",
    ),
    spec(
        "sword",
        "blade",
        Train,
        "arming sword, 750 mm double-edged diamond-section blade, 20 deg edges, cross guard, grip, pommel, 0.95 m overall; 1 shell",
    ),
    spec(
        "hammer",
        "tool",
        Train,
        "cross-peen hammer, 285 mm handle, 108 mm head with chamfered face and peen; 1 shell (handle and head fused at the head's underside)",
    ),
    spec(
        "screwdriver",
        "tool",
        Train,
        "flat screwdriver, 100 mm fluted handle, 6 mm shaft, 6.2 mm flattened tip, 220 mm overall; 1 shell",
    ),
    spec(
        "wine_bottle",
        "container",
        Train,
        "0.75 l wine bottle, 295 mm tall, 75 mm across, punted bottom, closed (solid); 1 shell",
    ),
    spec(
        "wine_glass",
        "container",
        Train,
        "wine glass, 205 mm tall, hollow 84 mm bowl with 1.2 mm walls, stem and foot; 1 shell",
    ),
    spec(
        "mug",
        "container",
        Train,
        "mug, 95 mm tall, 82 mm across, hollow with a 7.5 mm floor, D handle; 1 shell of genus 1 (the handle's ends run into the wall)",
    ),
    spec(
        "spoon",
        "utensil",
        Train,
        "table spoon, 190 mm, 42 x 62 mm bowl 8.5 mm deep, 1.6 mm thick; 1 shell",
    ),
    spec(
        "ice_cream_cone",
        "other",
        Train,
        "ice-cream cone, 115 mm waffle cone with one 64 mm scoop, 169 mm tall; 1 shell",
    ),
    spec(
        "kitchen_knife",
        "blade",
        Val,
        "chef's knife, 200 mm blade, 46 mm high, 2 mm spine, 20 deg edge, 125 mm handle; 1 shell (blade and handle fused at the heel plane)",
    ),
    spec(
        "mallet",
        "tool",
        Val,
        "club hammer, 260 mm handle, 100 x 45 x 45 mm block head; 1 shell (handle and head fused at the head's underside)",
    ),
    spec(
        "beer_bottle",
        "container",
        Val,
        "0.33 l long-neck beer bottle, 222 mm tall, 61 mm across, crown lip, closed (solid); 1 shell",
    ),
    spec(
        "wooden_spoon",
        "utensil",
        Val,
        "wooden spoon, 300 mm, 14 x 8 mm handle, 48 x 70 mm shallow bowl; 1 shell",
    ),
    spec(
        "chess_pawn",
        "other",
        Val,
        "Staunton chess pawn, 53 mm tall, 32 mm base; 1 shell",
    ),
    spec(
        "paring_knife",
        "blade",
        Test,
        "paring knife, 90 mm blade, 22 mm high, 1.6 mm spine, 18 deg edge, 100 mm handle; 1 shell (blade and handle fused at the heel plane)",
    ),
    spec(
        "axe",
        "tool",
        Test,
        "hatchet, 360 mm handle, 130 mm head with flared bit and a curved 24 deg edge; 1 shell (handle and head fused at the head's underside)",
    ),
    spec(
        "water_bottle",
        "container",
        Test,
        "0.5 l water bottle, 208 mm tall, 65 mm across, grip grooves, screw cap, closed (solid); 1 shell",
    ),
    spec(
        "spatula",
        "utensil",
        Test,
        "spatula (turner), 300 mm, 130 mm handle, cranked shank, 76 x 125 mm blade 2.2 mm thick; 1 shell",
    ),
    spec(
        "ice_cream_double",
        "other",
        Test,
        "ice-cream cone with two scoops (60 and 54 mm), 204 mm tall; 1 shell",
    ),
];

/// All built-in objects, in a fixed order.
pub fn catalogue() -> &'static [ObjectSpec] {
    &CATALOGUE
}

/// The catalogue entry named `name`, if any.
pub fn spec_of(name: &str) -> Option<&'static ObjectSpec> {
    CATALOGUE.iter().find(|s| s.name == name)
}

/// Builds the built-in object `name` (metres, object frame); `None` for an unknown name.
pub fn build(name: &str) -> Option<TriMesh> {
    build_detailed(name).map(|b| b.mesh)
}

/// Builds `name` with its shells and cutting edges; `None` for an unknown name.
pub fn build_detailed(name: &str) -> Option<Built> {
    build_as(name, true)
}

/// Builds `name` fused (`true`, as published) or, for objects made of parts,
/// as its touching parts in separate shells (`false`).
fn build_as(name: &str, fuse: bool) -> Option<Built> {
    match name {
        "kitchen_knife" => blades::kitchen_knife(fuse),
        "paring_knife" => blades::paring_knife(fuse),
        "meat_cleaver" => blades::meat_cleaver(fuse),
        "dagger" => blades::dagger(),
        "sword" => blades::sword(),
        "hammer" => tools::hammer(fuse),
        "mallet" => tools::mallet(fuse),
        "screwdriver" => tools::screwdriver(),
        "axe" => tools::axe(fuse),
        "wine_bottle" => vessels::wine_bottle(),
        "beer_bottle" => vessels::beer_bottle(),
        "water_bottle" => vessels::water_bottle(),
        "wine_glass" => vessels::wine_glass(),
        "mug" => vessels::mug(fuse),
        "spoon" => utensils::spoon(),
        "wooden_spoon" => utensils::wooden_spoon(),
        "spatula" => utensils::spatula(),
        "chess_pawn" => misc::chess_pawn(),
        "ice_cream_cone" => misc::ice_cream_cone(),
        "ice_cream_double" => misc::ice_cream_double(),
        _ => None,
    }
}

/// A closed UV sphere (metres), wound outward: an analytic shape for tests and benchmarks.
///
/// `rings` latitude bands (at least 2; even puts a vertex ring on the equator) and
/// `segments` azimuth steps (at least 3, a vertex at azimuth 0); the poles are single
/// vertices, the north pole first and the south pole last. It has
/// `2 * segments * (rings - 1)` triangles.
pub fn uv_sphere(centre: Point3<f64>, radius: f64, segments: u32, rings: u32) -> TriMesh {
    use std::f64::consts::PI;
    let (naz, nlat) = (segments.max(3), rings.max(2));
    let c = centre;
    let mut vertices = vec![Point3::new(c.x, c.y, c.z + radius)];
    for i in 1..nlat {
        let th = PI * f64::from(i) / f64::from(nlat);
        for k in 0..naz {
            let ph = 2.0 * PI * f64::from(k) / f64::from(naz);
            vertices.push(Point3::new(
                c.x + radius * th.sin() * ph.cos(),
                c.y + radius * th.sin() * ph.sin(),
                c.z + radius * th.cos(),
            ));
        }
    }
    vertices.push(Point3::new(c.x, c.y, c.z - radius));
    let south = vertices.len() as u32 - 1;
    let ring = |i: u32, k: u32| 1 + (i - 1) * naz + (k % naz);
    let mut triangles = Vec::with_capacity(2 * (naz * (nlat - 1)) as usize);
    for k in 0..naz {
        triangles.push([0, ring(1, k), ring(1, k + 1)]);
        triangles.push([south, ring(nlat - 1, k + 1), ring(nlat - 1, k)]);
    }
    for i in 1..nlat - 1 {
        for k in 0..naz {
            let (a, b, c2, d) = (
                ring(i, k),
                ring(i, k + 1),
                ring(i + 1, k),
                ring(i + 1, k + 1),
            );
            triangles.push([a, c2, d]);
            triangles.push([a, d, b]);
        }
    }
    TriMesh {
        vertices,
        triangles,
    }
}

//! Polygon triangulation: ear clipping in the polygon's best-fit plane.
//!
//! Files hold convex and non-convex polygons alike (the PSB has both); a fan over
//! a non-convex polygon would add area outside it, so every polygon with more
//! than three corners is ear-clipped in 2-D after projecting it onto the plane of
//! its Newell normal.

use nalgebra::{Point3, Vector2, Vector3};

use super::{PolygonSoup, TriMesh};

/// Triangulates every face of `soup`; returns the mesh (file units) and the number
/// of polygons that were not simple in their plane and fell back to a fan.
pub(crate) fn triangulate(soup: &PolygonSoup) -> (TriMesh, usize) {
    let vertices: Vec<Point3<f64>> = soup
        .positions
        .iter()
        .map(|&[x, y, z]| Point3::new(x, y, z))
        .collect();
    let mut triangles =
        Vec::with_capacity(soup.indices.len().saturating_sub(2 * soup.face_count()));
    let mut fallbacks = 0;
    let mut scratch = EarScratch::default();
    for face in soup.faces() {
        match face {
            [] | [_] | [_, _] => {}
            &[a, b, c] => triangles.push([a, b, c]),
            corners => {
                if !scratch.clip(&vertices, corners, &mut triangles) {
                    fallbacks += 1;
                }
            }
        }
    }
    (
        TriMesh {
            vertices,
            triangles,
        },
        fallbacks,
    )
}

/// Reused buffers of the ear clipper.
#[derive(Default)]
struct EarScratch {
    points: Vec<Vector2<f64>>,
    ring: Vec<usize>,
}

impl EarScratch {
    /// Ear-clips one polygon into `out`; returns false if it had to fall back to a fan.
    fn clip(&mut self, vertices: &[Point3<f64>], corners: &[u32], out: &mut Vec<[u32; 3]>) -> bool {
        let position = |i: u32| {
            vertices
                .get(i as usize)
                .copied()
                .unwrap_or_else(Point3::origin)
        };
        // Newell's normal is robust for non-planar and non-convex polygons.
        let mut normal = Vector3::zeros();
        for (k, &i) in corners.iter().enumerate() {
            let p = position(i);
            let q = position(corners[(k + 1) % corners.len()]);
            normal += Vector3::new(
                (p.y - q.y) * (p.z + q.z),
                (p.z - q.z) * (p.x + q.x),
                (p.x - q.x) * (p.y + q.y),
            );
        }
        let Some(n) = normal.try_normalize(0.0) else {
            fan(corners, out);
            return false;
        };
        let helper = if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let u = n.cross(&helper).normalize();
        let v = n.cross(&u);
        let origin = position(corners[0]);
        self.points.clear();
        self.points.extend(corners.iter().map(|&i| {
            let d = position(i) - origin;
            Vector2::new(d.dot(&u), d.dot(&v))
        }));
        self.ring.clear();
        self.ring.extend(0..corners.len());

        // The Newell normal makes the projected polygon counter-clockwise.
        let mut guard = 0usize;
        while self.ring.len() > 3 {
            let m = self.ring.len();
            let mut clipped = false;
            for k in 0..m {
                let (ia, ib, ic) = (
                    self.ring[(k + m - 1) % m],
                    self.ring[k],
                    self.ring[(k + 1) % m],
                );
                if self.is_ear(ia, ib, ic) {
                    out.push([corners[ia], corners[ib], corners[ic]]);
                    self.ring.remove(k);
                    clipped = true;
                    break;
                }
            }
            guard += 1;
            if !clipped || guard > corners.len() {
                // Not simple in its plane (self-overlapping or collinear): fan what is left.
                let rest: Vec<u32> = self.ring.iter().map(|&k| corners[k]).collect();
                fan(&rest, out);
                return false;
            }
        }
        if let [a, b, c] = self.ring[..] {
            out.push([corners[a], corners[b], corners[c]]);
        }
        true
    }

    /// Whether corner `b` (between `a` and `c`) is a convex ear with no other corner inside.
    fn is_ear(&self, a: usize, b: usize, c: usize) -> bool {
        let (pa, pb, pc) = (self.points[a], self.points[b], self.points[c]);
        let cross = |o: Vector2<f64>, p: Vector2<f64>, q: Vector2<f64>| {
            (p.x - o.x) * (q.y - o.y) - (p.y - o.y) * (q.x - o.x)
        };
        if cross(pa, pb, pc) <= 0.0 {
            return false;
        }
        self.ring.iter().all(|&k| {
            if k == a || k == b || k == c {
                return true;
            }
            let p = self.points[k];
            // Strictly inside blocks the ear; corners on its border (duplicates) do not.
            !(cross(pa, pb, p) > 0.0 && cross(pb, pc, p) > 0.0 && cross(pc, pa, p) > 0.0)
        })
    }
}

/// A triangle fan from the first corner.
fn fan(corners: &[u32], out: &mut Vec<[u32; 3]>) {
    for w in 1..corners.len().saturating_sub(1) {
        out.push([corners[0], corners[w], corners[w + 1]]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn soup(positions: &[[f64; 3]], faces: &[&[u32]]) -> PolygonSoup {
        let mut s = PolygonSoup {
            positions: positions.to_vec(),
            ..Default::default()
        };
        for f in faces {
            s.push_face(f);
        }
        s
    }

    fn area(tri: &TriMesh) -> f64 {
        tri.area()
    }

    #[test]
    fn quad_becomes_two_triangles_with_its_area() {
        let s = soup(
            &[[0., 0., 0.], [2., 0., 0.], [2., 1., 0.], [0., 1., 0.]],
            &[&[0, 1, 2, 3]],
        );
        let (tri, fallbacks) = triangulate(&s);
        assert_eq!(fallbacks, 0);
        assert_eq!(tri.triangles.len(), 2);
        assert!((area(&tri) - 2.0).abs() < 1e-12);
        // Orientation follows the polygon: normals point +z.
        for t in 0..2 {
            assert!(tri.area_normal(t).z > 0.0);
        }
    }

    #[test]
    fn non_convex_polygon_keeps_its_area() {
        // An L shape of area 3: a fan from corner 0 would cover area outside it.
        let s = soup(
            &[
                [0., 0., 0.],
                [2., 0., 0.],
                [2., 1., 0.],
                [1., 1., 0.],
                [1., 2., 0.],
                [0., 2., 0.],
            ],
            &[&[3, 4, 5, 0, 1, 2]],
        );
        let (tri, fallbacks) = triangulate(&s);
        assert_eq!(fallbacks, 0);
        assert_eq!(tri.triangles.len(), 4);
        assert!((area(&tri) - 3.0).abs() < 1e-12, "area {}", area(&tri));
        for t in 0..4 {
            assert!(tri.area_normal(t).z > 0.0);
        }
    }

    #[test]
    fn clockwise_polygon_keeps_its_orientation() {
        let s = soup(
            &[
                [0., 0., 0.],
                [0., 1., 0.],
                [1., 1., 0.],
                [1., 0., 0.],
                [0.5, 0.2, 0.],
            ],
            &[&[0, 1, 2, 3, 4]],
        );
        let (tri, _) = triangulate(&s);
        for t in 0..tri.triangles.len() {
            assert!(tri.area_normal(t).z < 0.0);
        }
    }

    #[test]
    fn degenerate_polygon_falls_back_without_panicking() {
        let s = soup(
            &[[0., 0., 0.], [1., 0., 0.], [2., 0., 0.], [3., 0., 0.]],
            &[&[0, 1, 2, 3], &[0, 1]],
        );
        let (tri, fallbacks) = triangulate(&s);
        assert_eq!(fallbacks, 1);
        assert_eq!(tri.triangles.len(), 2);
    }
}

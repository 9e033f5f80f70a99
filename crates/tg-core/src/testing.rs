//! Helpers shared by the unit tests of several modules.

use nalgebra::Vector3;

/// A box for [`box_axis_gap`]: centre, unit axes and half extents along them.
pub(crate) type TestBox = (Vector3<f64>, [Vector3<f64>; 3], [f64; 3]);

/// The separating-axis gap between two boxes, written out with normalised axes as a
/// reference: the largest, over the six face normals and the cross products of edge
/// directions whose length (the sine of their angle) is at least `min_sine`, of the gap
/// between the two projections; negative when no axis separates them.
pub(crate) fn box_axis_gap(a: &TestBox, b: &TestBox, min_sine: f64) -> f64 {
    let ((ca, ua, ha), (cb, ub, hb)) = (a, b);
    let mut axes: Vec<Vector3<f64>> = ua.iter().chain(ub).copied().collect();
    for x in ua {
        for y in ub {
            let w = x.cross(y);
            if w.norm_squared() >= min_sine * min_sine {
                axes.push(w.normalize());
            }
        }
    }
    let reach = |u: &[Vector3<f64>; 3], h: &[f64; 3], ax: &Vector3<f64>| -> f64 {
        (0..3).map(|i| h[i] * u[i].dot(ax).abs()).sum()
    };
    axes.iter()
        .map(|ax| (cb - ca).dot(ax).abs() - reach(ua, ha, ax) - reach(ub, hb, ax))
        .fold(f64::NEG_INFINITY, f64::max)
}

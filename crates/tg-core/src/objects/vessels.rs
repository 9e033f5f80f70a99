//! Vessels: wine, beer and water bottles (solid, i.e. full and closed), a wine
//! glass with a hollow bowl and a mug with a real cavity and a handle.
//!
//! Frame: the symmetry axis is +x, pointing up (the bottom of the vessel is
//! at -x); all are surfaces of revolution. The mug's handle is on +y, a tube
//! whose two ends are stitched into holes in the body's outer wall: the mug
//! is one closed shell of genus 1.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Point3, Vector3};

use super::build::{
    Builder, Built, Cap, Chart, Loft, P2, Profile, ellipse, lerp, place, smoothstep,
};

/// Segments around the axis.
const AROUND: usize = 48;

/// A bottom with a punt (a dome pushed up into the bottle) of height `punt`
/// over radius `r_punt`, a standing ring at radius `r_stand`, and a fillet of
/// radius `fillet` up into the wall of radius `r_wall`.
fn punted_bottom(punt: f64, r_punt: f64, r_stand: f64, fillet: f64, r_wall: f64) -> Profile {
    let lift = 0.15 * punt;
    Profile::start([lift + punt, 0.0])
        .points((1..=8).map(|k| {
            let r = r_punt * k as f64 / 8.0;
            [lift + punt * (1.0 - (r / r_punt).powi(2)), r]
        }))
        .line([0.0, r_stand], 2)
        .line([0.0, r_wall - fillet], 1)
        .arc([fillet, r_wall - fillet], fillet, PI, FRAC_PI_2, 5)
}

/// A shoulder from `(x0, r0)` to `(x1, r1)` along a smoothstep.
fn shoulder(p: Profile, x0: f64, r0: f64, x1: f64, r1: f64, n: usize) -> Profile {
    p.curve(x1, n, |x| lerp(r0, r1, smoothstep((x - x0) / (x1 - x0))))
}

fn revolved(profile: &[P2]) -> Option<Built> {
    let mut b = Builder::new();
    b.revolve(profile, AROUND, 0.0)?;
    b.finish()
}

/// 0.75 l wine bottle: 295 mm tall, 75 mm across, with a punt; solid.
pub(super) fn wine_bottle() -> Option<Built> {
    let p = punted_bottom(0.010, 0.026, 0.0285, 0.0065, 0.0375).line([0.20, 0.0375], 16);
    let p = shoulder(p, 0.20, 0.0375, 0.245, 0.0145, 12)
        .line([0.2835, 0.0145], 5)
        .line([0.2840, 0.0163], 1)
        .line([0.2925, 0.0163], 3)
        .arc([0.2925, 0.0143], 0.002, FRAC_PI_2, 0.0, 3)
        .line([0.2945, 0.0], 3);
    revolved(&p.pts)
}

/// 0.33 l long-neck beer bottle: 222 mm tall, 61 mm across, crown lip; solid.
pub(super) fn beer_bottle() -> Option<Built> {
    let p = punted_bottom(0.0035, 0.02, 0.0235, 0.005, 0.0305).line([0.125, 0.0305], 12);
    let p = shoulder(p, 0.125, 0.0305, 0.168, 0.0115, 10)
        .line([0.212, 0.0112], 5)
        .line([0.213, 0.0135], 1)
        .line([0.221, 0.0135], 2)
        .arc([0.221, 0.012], 0.0015, FRAC_PI_2, 0.0, 3)
        .line([0.2225, 0.0], 3);
    revolved(&p.pts)
}

/// 0.5 l water bottle: 208 mm tall, 65 mm across, six grip grooves, neck ring
/// and screw cap; solid.
pub(super) fn water_bottle() -> Option<Built> {
    let (r, x0, x1, period) = (0.0325, 0.03, 0.126, 0.016);
    let groove = |x: f64| r - 0.0012 * 0.5 * (1.0 - (TAU * (x - x0) / period).cos());
    let p = punted_bottom(0.003, 0.02, 0.025, 0.0055, r)
        .line([x0, r], 4)
        .curve(x1, 48, groove)
        .line([x1 + 0.019, r], 3);
    let p = shoulder(p, x1 + 0.019, r, 0.185, 0.0135, 12)
        .line([0.1862, 0.0165], 1)
        .line([0.1878, 0.0165], 1)
        .line([0.1885, 0.0140], 1)
        .line([0.1890, 0.0155], 1)
        .line([0.2070, 0.0155], 6)
        .arc([0.2070, 0.0140], 0.0015, FRAC_PI_2, 0.0, 3)
        .line([0.2085, 0.0], 4);
    revolved(&p.pts)
}

/// Wine glass: 205 mm tall, 84 mm bowl with 1.2 mm walls, 4.2 mm stem, 75 mm foot.
pub(super) fn wine_glass() -> Option<Built> {
    let (stem, hb, hm, top, rm, rr, wall, floor) =
        (0.0042, 0.090, 0.150, 0.205, 0.042, 0.036, 0.0012, 0.004);
    let outer = |x: f64| rm - (rm - rr) * ((x - hm) / (top - hm)).powi(2);
    let p = Profile::start([0.0, 0.0])
        .line([0.0, 0.036], 6)
        .arc([0.0012, 0.036], 0.0012, PI, 0.0, 6)
        .line([0.006, 0.012], 6)
        .curve(0.016, 6, |x| {
            lerp(0.012, stem, smoothstep((x - 0.006) / 0.010))
        })
        .line([hb - 0.002, stem], 8)
        // Outer bowl: a quarter ellipse from the stem to the widest point,
        // blended into the stem radius.
        .points((0..=16).map(|k| {
            let a = FRAC_PI_2 * k as f64 / 16.0;
            [
                hm - (hm - hb) * a.cos(),
                (rm * a.sin()).hypot(stem * a.cos()),
            ]
        }))
        .curve(top, 12, outer)
        .arc([top, rr - 0.5 * wall], 0.5 * wall, FRAC_PI_2, -FRAC_PI_2, 4)
        .curve(hm, 12, |x| outer(x) - wall)
        // Inner bowl: the outer ellipse shrunk by the wall and the floor.
        .points((1..=16).map(|k| {
            let a = FRAC_PI_2 * (1.0 - k as f64 / 16.0);
            [hm - (hm - hb - floor) * a.cos(), (rm - wall) * a.sin()]
        }));
    revolved(&p.pts)
}

/// Mug: 95 mm tall, 82 mm across, 4.5 mm walls, 7.5 mm floor, with a D-shaped
/// handle, as one shell: the handle, a swept elliptic tube, runs into the
/// outer wall, its end rings lying on the wall's cylinder and shared with the
/// triangulated wall patches around them.
///
/// With `fuse == false` it is the two shells the handle was first made of: the
/// body and a handle with flat end faces in the plane of the body's outermost
/// +y facet (touching it; up to ~0.5 mm gap toward the ends' sides, where the
/// round wall falls away).
pub(super) fn mug(fuse: bool) -> Option<Built> {
    let (r_out, r_in, height, floor) = (0.041, 0.0365, 0.095, 0.0075);
    let (fillet, wall_segs) = (0.0045, 14);
    let lip = 0.5 * (r_out - r_in);
    let p = Profile::start([0.0, 0.0])
        .line([0.0, r_out - fillet], 6)
        .arc([fillet, r_out - fillet], fillet, PI, FRAC_PI_2, 5)
        .line([height, r_out], wall_segs)
        .arc([height, r_in + lip], lip, FRAC_PI_2, -FRAC_PI_2, 4)
        .line([floor + 0.004, r_in], 14)
        .arc([floor + 0.004, r_in - 0.004], 0.004, FRAC_PI_2, PI, 4)
        .line([floor, 0.0], 6);
    let mut b = Builder::new();
    // A half-step phase puts a facet, not a vertex, at +y: its plane is y = y0.
    let body = b.revolve(&p.pts, AROUND, PI / AROUND as f64)?;
    let y0 = r_out * (PI / AROUND as f64).cos();
    let h = MugHandle {
        xc: 0.052,
        a: 0.029,
        reach: 0.030,
        half: [0.0045, 0.0065],
        rings: 36,
    };
    let handle = h.build(&mut b, y0, fuse.then_some(r_out))?;
    if fuse {
        let wall = Chart::CylinderX { r: r_out };
        // Wall cells around each end: a ring spacing and a facet beyond the
        // end's extent, so that the hole lies strictly inside the patch.
        let (dx, dth) = ((height - fillet) / wall_segs as f64, TAU / AROUND as f64);
        let th = (h.half[1] / r_out).asin() + dth;
        for (cap, x_end) in [
            (&handle.start_cap, h.xc - h.a),
            (&handle.end_cap, h.xc + h.a),
        ] {
            let reach_x = h.half[0] + dx;
            let patch = b.select(body.triangles.clone(), |p| {
                (p.y.hypot(p.z) - r_out).abs() < 1e-9
                    && p.z.atan2(p.y).abs() <= th
                    && (p.x - x_end).abs() <= reach_x
            });
            let end: Vec<usize> = cap.clone().collect();
            b.fuse(&wall, &patch, &end)?;
        }
    }
    b.finish()
}

/// The mug handle: an elliptic tube along half an ellipse in the xy-plane, from
/// `(xc - a, y0)` out to `(xc, y0 + reach)` and back to `(xc + a, y0)`.
struct MugHandle {
    /// Height of the handle's middle (m).
    xc: f64,
    /// Half the distance between the ends (m).
    a: f64,
    /// How far the middle stands off the wall (m).
    reach: f64,
    /// Half-axes of the tube's section: in the sweep plane, across it (m).
    half: [f64; 2],
    /// Rings along the sweep, less one.
    rings: usize,
}

impl MugHandle {
    /// Lofts the tube; with `onto == Some(r)` its end rings are moved along
    /// the sweep direction (+-y there) onto the cylinder of radius `r` about
    /// the x axis, else they stay flat in the plane `y = y0`.
    fn build(&self, b: &mut Builder, y0: f64, onto: Option<f64>) -> Option<Loft> {
        let (xc, a, reach, k) = (self.xc, self.a, self.reach, self.rings);
        let section = ellipse(self.half[0], self.half[1], 20);
        let rings: Vec<_> = (0..=k)
            .map(|i| {
                let phi = -FRAC_PI_2 + PI * i as f64 / k as f64;
                // Exact ends, so the end faces lie in the plane y = y0.
                let (s, c) = match i {
                    0 => (-1.0, 0.0),
                    _ if i == k => (1.0, 0.0),
                    _ => phi.sin_cos(),
                };
                let centre = Point3::new(xc + a * s, y0 + reach * c, 0.0);
                let t = Vector3::new(a * c, -reach * s, 0.0).normalize();
                // (u, v) = (z x t, z): u x v = t, the sweep direction.
                let n = Vector3::new(-t.y, t.x, 0.0);
                let ring = place(&section, centre, n, Vector3::z());
                match onto {
                    Some(r) if i == 0 || i == k => ring
                        .into_iter()
                        .map(|p| Point3::new(p.x, (r * r - p.z * p.z).max(0.0).sqrt(), p.z))
                        .collect(),
                    _ => ring,
                }
            })
            .collect();
        b.loft(&rings, Cap::Flat, Cap::Flat)
    }
}

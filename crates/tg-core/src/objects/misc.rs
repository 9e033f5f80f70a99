//! Round objects: a Staunton chess pawn and two ice-cream cones (one and two
//! scoops). All are single surfaces of revolution about +x (bottom or cone
//! tip at -x).

use std::f64::consts::{FRAC_PI_2, PI};

use super::build::{Builder, Built, P2, Profile};

/// Segments around the axis.
const AROUND: usize = 48;

fn revolved(profile: &[P2]) -> Option<Built> {
    let mut b = Builder::new();
    b.revolve(profile, AROUND, 0.0)?;
    b.finish()
}

/// Staunton pawn: 53 mm tall, 32 mm base; base moulding, bead, tapered body,
/// collar and ball head.
pub(super) fn chess_pawn() -> Option<Built> {
    // Drawn in millimetres at 48 mm height, scaled to 53 mm.
    let head_c: f64 = 40.5;
    let head_r: f64 = 7.5;
    let neck_r: f64 = 5.2;
    let a_neck = PI - (neck_r / head_r).asin();
    let p = Profile::start([0.0, 0.0])
        .line([0.0, 14.5], 7)
        .line([3.0, 14.5], 2)
        .arc([3.0, 12.5], 2.0, FRAC_PI_2, 0.0, 4)
        .arc([7.0, 12.5], 2.0, PI, 1.5 * PI, 4)
        .arc([8.5, 10.5], 1.5, PI, 0.0, 6)
        .curve(30.0, 14, |x| 5.0 + 5.5 * (1.0 - (x - 10.0) / 20.0).powi(2))
        .line([31.0, 8.0], 2)
        .arc([32.0, 8.0], 1.0, PI, 0.0, 6)
        .line([head_c + head_r * a_neck.cos(), neck_r], 2)
        .arc([head_c, 0.0], head_r, a_neck, 0.0, 16)
        .scaled(0.001 * 53.0 / 48.0);
    revolved(&p.pts)
}

/// The profile of a waffle cone from its tip up to the rim, at `(h, r_rim)`.
fn cone(h: f64, r_rim: f64) -> Profile {
    Profile::start([0.0, 0.0])
        .line([h, r_rim], 14)
        .line([h + 0.002, r_rim + 0.001], 1)
}

/// Adds the arc of a scoop (a sphere of radius `rad` centred on the axis at
/// `c`) from axial position `x0` (on its lower half) to angle `a_end`.
fn scoop(p: Profile, c: f64, rad: f64, x0: f64, a_end: f64, n: usize) -> Profile {
    let a0 = ((x0 - c) / rad).clamp(-1.0, 1.0).acos();
    p.arc([c, 0.0], rad, a0, a_end, n)
}

/// Ice-cream cone: 115 mm waffle cone with one 64 mm scoop; 169 mm tall.
pub(super) fn ice_cream_cone() -> Option<Built> {
    let p = cone(0.115, 0.024);
    let p = scoop(p, 0.137, 0.032, 0.118, 0.0, 24);
    revolved(&p.pts)
}

/// Ice-cream cone with two stacked scoops (60 and 54 mm); 204 mm tall.
pub(super) fn ice_cream_double() -> Option<Built> {
    let (c1, r1, c2, r2): (f64, f64, f64, f64) = (0.135, 0.030, 0.177, 0.027);
    // Where the two spheres meet: the crease between the scoops.
    let xi = (r1 * r1 - r2 * r2 + c2 * c2 - c1 * c1) / (2.0 * (c2 - c1));
    let a1 = ((xi - c1) / r1).acos();
    let a2 = ((xi - c2) / r2).acos();
    let p = cone(0.113, 0.023);
    let p = scoop(p, c1, r1, 0.116, a1, 14);
    let p = p.arc([c2, 0.0], r2, a2, 0.0, 18);
    revolved(&p.pts)
}

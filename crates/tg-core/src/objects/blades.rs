//! Bladed objects: single-edged knives (kitchen knife, paring knife, meat
//! cleaver) and double-edged blades (dagger, sword).
//!
//! Frame: the blade runs along +x from the handle to the tip, the flat sides
//! face +-z, single edges point to -y. Blades are lofts of polygonal cross
//! sections in planes `x = const`: the cutting edge is one ring vertex, where
//! two flat bevel faces meet at the edge angle, so the edge is a true wedge.
//! A knife's handle is lofted separately, its flat front face against the
//! blade's flat heel face (in the plane x = 0, no shared volume); the two are
//! then fused into one shell: the part of the contact plane covered by both
//! gets no faces, the handle's front face keeps only its part outside the
//! blade and the heel face its part outside the handle, and the outlines are
//! joined at their crossing points. A dagger or sword is one loft.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Point3, Vector3};

use super::build::{
    Builder, Built, Cap, Chart, Loft, P2, lerp, ring_x, rounded_rect, smoothstep,
    subdivided_polygon,
};

/// A single-edged blade with a handle.
struct Knife {
    /// Blade length from the handle to the tip (m).
    len: f64,
    /// Blade height at the heel, edge to spine (m).
    heel_h: f64,
    /// Height of the tip above the edge line; `None` for a square front (cleaver).
    tip_y: Option<f64>,
    /// Fraction of the length along which the edge is straight.
    edge_flat: f64,
    /// Fraction of the length along which the spine is straight.
    spine_flat: f64,
    /// Depth of a convex edge belly of a square-fronted blade (m).
    belly: f64,
    /// Half the thickness at the spine, at the heel (m).
    spine_half: f64,
    /// Half the thickness where the flat faces meet the edge bevel, at the heel (m).
    shoulder_half: f64,
    /// Included angle of the edge bevel (rad).
    edge_angle: f64,
    /// Segments of each flat face across the blade height.
    flat_segs: usize,
    /// Ring spacing along the blade (m).
    dx: f64,
    /// Handle length (m).
    handle_len: f64,
    /// Handle centre height `y` (m).
    handle_y: f64,
    /// Handle half-height (along y) and half-thickness (along z) (m).
    handle_half: [f64; 2],
}

impl Knife {
    fn edge_y(&self, x: f64) -> f64 {
        match self.tip_y {
            Some(tip) => {
                let x0 = self.edge_flat * self.len;
                if x <= x0 {
                    0.0
                } else {
                    tip * ((x - x0) / (self.len - x0)).powi(2)
                }
            }
            None => {
                let u = 2.0 * x / self.len - 1.0;
                self.belly * (u * u - 1.0)
            }
        }
    }

    fn spine_y(&self, x: f64) -> f64 {
        match self.tip_y {
            Some(tip) => {
                let x0 = self.spine_flat * self.len;
                if x <= x0 {
                    self.heel_h
                } else {
                    self.heel_h - (self.heel_h - tip) * ((x - x0) / (self.len - x0)).powf(1.5)
                }
            }
            None => self.heel_h,
        }
    }

    /// The blade section at `x` in `(y, z)`, counter-clockwise, the edge at index 0.
    ///
    /// The section scales with the local blade height, so the edge angle is the
    /// same everywhere and the blade tapers in thickness toward the tip.
    fn section(&self, x: f64) -> Vec<P2> {
        let (ye, ys) = (self.edge_y(x), self.spine_y(x));
        let s = (ys - ye) / self.heel_h;
        let (ts, tb) = (s * self.spine_half, s * self.shoulder_half);
        let bevel = tb / (0.5 * self.edge_angle).tan();
        let corners = [
            [ye, 0.0],
            [ye + bevel, -tb],
            [ys, -ts],
            [ys, ts],
            [ye + bevel, tb],
        ];
        subdivided_polygon(&corners, &[2, self.flat_segs, 2, self.flat_segs, 2])
    }

    fn ring_xs(&self) -> Vec<f64> {
        let n = (self.len / self.dx).round().max(2.0) as usize;
        match self.tip_y {
            // Square front: even rings up to the front face.
            None => (0..=n).map(|k| self.len * k as f64 / n as f64).collect(),
            // Pointed: even rings, then a few closing in on the tip (the apex
            // itself is the pole of the loft).
            Some(_) => {
                let mut xs: Vec<f64> = (0..n.saturating_sub(2))
                    .map(|k| self.len * k as f64 / n as f64)
                    .collect();
                xs.extend([2.0, 1.3, 0.8, 0.45].map(|f| self.len - f * self.dx));
                xs
            }
        }
    }

    /// The knife as one fused shell, or (`fuse == false`) as the two touching
    /// parts it is the union of.
    fn build(&self, fuse: bool) -> Option<Built> {
        let mut b = Builder::new();
        let xs = self.ring_xs();
        let rings: Vec<_> = xs
            .iter()
            .map(|&x| ring_x(&self.section(x), x, 0.0, 0.0))
            .collect();
        let end = match self.tip_y {
            Some(tip) => Cap::Pole(Point3::new(self.len, tip, 0.0)),
            None => Cap::Flat,
        };
        let loft = b.loft(&rings, Cap::Flat, end)?;
        let mut edge: Vec<u32> = loft.ring_base.clone();
        if self.tip_y.is_some() {
            edge.extend(loft.end.first().copied());
        }
        b.cutting_edge(edge);
        let handle = handle(
            &mut b,
            -self.handle_len,
            0.0,
            self.handle_y,
            self.handle_half,
        )?;
        if fuse {
            // The handle's front face looks along +x = y x z, the heel face back.
            let heel = Chart::Plane {
                origin: Point3::origin(),
                e1: Vector3::y(),
                e2: Vector3::z(),
            };
            let front: Vec<usize> = handle.end_cap.collect();
            let back: Vec<usize> = loft.start_cap.collect();
            b.fuse(&heel, &front, &back)?;
        }
        b.finish()
    }
}

/// A knife handle: a rounded-rectangle loft from `x0` to `x1` (front face flat at
/// `x1`, where it touches the blade), with a rounded butt and a slight belly.
fn handle(b: &mut Builder, x0: f64, x1: f64, yc: f64, half: [f64; 2]) -> Option<Loft> {
    let len = x1 - x0;
    let butt = [
        (0.0, 0.72),
        (0.012, 0.86),
        (0.03, 0.94),
        (0.055, 0.98),
        (0.08, 1.0),
    ];
    let mut ts: Vec<(f64, f64)> = butt.to_vec();
    let n = 10;
    ts.extend((1..=n).map(|k| (0.08 + 0.92 * k as f64 / n as f64, 1.0)));
    let rings: Vec<_> = ts
        .iter()
        .map(|&(t, butt_scale)| {
            let s = butt_scale * (1.0 + 0.06 * (std::f64::consts::PI * t).sin());
            let (a, h) = (half[0] * s, half[1] * s);
            ring_x(
                &rounded_rect(a, h, 0.75 * h, 4, 2, 4),
                x0 + t * len,
                yc,
                0.0,
            )
        })
        .collect();
    b.loft(&rings, Cap::Flat, Cap::Flat)
}

/// Chef's knife, 200 mm blade (20 degree edge, 2 mm spine) on a 125 mm handle.
pub(super) fn kitchen_knife(fuse: bool) -> Option<Built> {
    Knife {
        len: 0.20,
        heel_h: 0.046,
        tip_y: Some(0.012),
        edge_flat: 0.45,
        spine_flat: 0.6,
        belly: 0.0,
        spine_half: 0.001,
        shoulder_half: 0.0008,
        edge_angle: 20f64.to_radians(),
        flat_segs: 8,
        dx: 0.005,
        handle_len: 0.125,
        handle_y: 0.034,
        handle_half: [0.0125, 0.0095],
    }
    .build(fuse)
}

/// Paring knife, 90 mm blade (18 degree edge, 1.6 mm spine) on a 100 mm handle.
pub(super) fn paring_knife(fuse: bool) -> Option<Built> {
    Knife {
        len: 0.09,
        heel_h: 0.022,
        tip_y: Some(0.008),
        edge_flat: 0.35,
        spine_flat: 0.45,
        belly: 0.0,
        spine_half: 0.0008,
        shoulder_half: 0.0006,
        edge_angle: 18f64.to_radians(),
        flat_segs: 5,
        dx: 0.003,
        handle_len: 0.10,
        handle_y: 0.014,
        handle_half: [0.0105, 0.008],
    }
    .build(fuse)
}

/// Meat cleaver, 180 x 90 mm rectangular blade (24 degree edge, 4 mm spine),
/// square front, 120 mm handle.
pub(super) fn meat_cleaver(fuse: bool) -> Option<Built> {
    Knife {
        len: 0.18,
        heel_h: 0.09,
        tip_y: None,
        edge_flat: 1.0,
        spine_flat: 1.0,
        belly: 0.003,
        spine_half: 0.002,
        shoulder_half: 0.0012,
        edge_angle: 24f64.to_radians(),
        flat_segs: 12,
        dx: 0.006,
        handle_len: 0.12,
        handle_y: 0.074,
        handle_half: [0.0135, 0.011],
    }
    .build(fuse)
}

/// A double-edged, diamond-section blade with guard, grip and pommel.
struct DoubleEdged {
    /// Blade length (m).
    len: f64,
    /// Blade width at the guard (m).
    base_w: f64,
    /// Width at `taper_end` as a fraction of `base_w`.
    taper: f64,
    /// Fraction of the length where the straight taper ends and the point begins.
    taper_end: f64,
    /// Included edge angle (rad); the diamond's thickness follows from it.
    edge_angle: f64,
    /// Ring spacing (m).
    dx: f64,
    /// Guard length along x, half-width (y) and half-thickness (z) (m).
    guard: [f64; 3],
    /// Grip length, half-width (y), half-thickness (z) (m).
    grip: [f64; 3],
    /// Pommel length and radius (m).
    pommel: [f64; 2],
}

impl DoubleEdged {
    fn width(&self, x: f64) -> f64 {
        let xk = self.taper_end * self.len;
        if x <= xk {
            self.base_w * lerp(1.0, self.taper, x / xk)
        } else {
            let t = (x - xk) / (self.len - xk);
            self.base_w * self.taper * (1.0 - t * t)
        }
    }

    /// The blade's diamond section at `x`: half-width and half-thickness.
    fn diamond(&self, x: f64) -> (f64, f64) {
        let h = 0.5 * self.width(x);
        (h, h * (0.5 * self.edge_angle).tan())
    }

    /// One shell, lofted along +x through star-shaped rings that all sample the
    /// same `AROUND` ray directions about the x axis: pommel knob, grip, guard
    /// and blade. Where the outline steps (grip to guard, guard to blade) two
    /// rings share a plane and the strip between them is a flat annulus.
    fn build(&self) -> Option<Built> {
        let [gl, gy, gz] = self.guard;
        let [pl, py, pz] = self.grip;
        let [ml, mr] = self.pommel;
        let (x1, x0) = (-gl, -gl - pl);
        let back = x0 - ml;
        let grip_r = |t: f64, th: f64| ellipse_r(py, pz, th) * (1.0 + 0.08 * (PI * t).sin());
        let mut rings: Vec<Vec<Point3<f64>>> = Vec::new();
        // Pommel: a dome from the pole, then a neck blending into the grip.
        let dome = 0.55 * ml;
        for k in 1..=8 {
            let a = FRAC_PI_2 * k as f64 / 8.0;
            rings.push(polar_ring(back + dome * (1.0 - a.cos()), |_| mr * a.sin()));
        }
        for k in 1..=5 {
            let t = k as f64 / 5.0;
            let x = lerp(back + dome, x0, t);
            rings.push(polar_ring(x, |th| lerp(mr, grip_r(0.0, th), smoothstep(t))));
        }
        for k in 1..=12 {
            let t = k as f64 / 12.0;
            rings.push(polar_ring(lerp(x0, x1, t), |th| grip_r(t, th)));
        }
        // Guard: a rounded bar, flat front and back faces.
        let guard = |th: f64| rounded_rect_r(gy, gz, 0.4 * gz, th);
        // The steps must be nested, or the annuli would fold over.
        let (h0, t0) = self.diamond(0.0);
        let nested = (0..AROUND).all(|j| {
            let th = TAU * j as f64 / AROUND as f64;
            let g = guard(th);
            g > 1.02 * grip_r(1.0, th) && g > 1.02 * diamond_r(h0, t0, th)
        });
        if !nested {
            return None;
        }
        rings.push(polar_ring(x1, guard));
        rings.push(polar_ring(0.5 * x1, guard));
        rings.push(polar_ring(0.0, guard));
        // Blade: diamond sections to the point.
        let n = (self.len / self.dx).round().max(4.0) as usize;
        let mut xs: Vec<f64> = (0..n - 2).map(|k| self.len * k as f64 / n as f64).collect();
        xs.extend([2.0, 1.3, 0.8, 0.45].map(|f| self.len - f * self.dx));
        let first_blade = rings.len();
        for &x in &xs {
            let (h, t) = self.diamond(x);
            rings.push(polar_ring(x, |th| diamond_r(h, t, th)));
        }
        let mut b = Builder::new();
        let loft = b.loft(
            &rings,
            Cap::Pole(Point3::new(back, 0.0, 0.0)),
            Cap::Pole(Point3::new(self.len, 0.0, 0.0)),
        )?;
        let tip = loft.end.first().copied();
        // Ray 0 points to +y, ray AROUND / 2 to -y: the two cutting edges.
        for offset in [0, AROUND as u32 / 2] {
            let mut chain: Vec<u32> = loft
                .ring_base
                .get(first_blade..)?
                .iter()
                .map(|&r| r + offset)
                .collect();
            chain.extend(tip);
            b.cutting_edge(chain);
        }
        b.finish()
    }
}

/// Rays per ring of a double-edged weapon (a multiple of 4, so that the
/// diamond's four corners are rays).
const AROUND: usize = 40;

/// The ring at `x` whose vertex `j` lies at distance `r(theta_j)` from the x
/// axis along the ray `theta_j = 2 pi j / AROUND` (from +y toward +z).
fn polar_ring(x: f64, r: impl Fn(f64) -> f64) -> Vec<Point3<f64>> {
    (0..AROUND)
        .map(|j| {
            let th = TAU * j as f64 / AROUND as f64;
            let rad = r(th);
            Point3::new(x, rad * th.cos(), rad * th.sin())
        })
        .collect()
}

/// Distance from the centre to an ellipse with half-axes `a` (y), `b` (z) along ray `th`.
fn ellipse_r(a: f64, b: f64, th: f64) -> f64 {
    1.0 / ((th.cos() / a).powi(2) + (th.sin() / b).powi(2)).sqrt()
}

/// Distance from the centre to a diamond with half-diagonals `h` (y), `t` (z) along ray `th`.
fn diamond_r(h: f64, t: f64, th: f64) -> f64 {
    1.0 / (th.cos().abs() / h + th.sin().abs() / t)
}

/// Distance from the centre to a rounded rectangle (half-extents `a` along y,
/// `b` along z, corner radius `rc`) along ray `th`.
fn rounded_rect_r(a: f64, b: f64, rc: f64, th: f64) -> f64 {
    let (c, s) = (th.cos().abs(), th.sin().abs());
    // The flat sides first; a hit beyond a side's straight part is on a corner.
    if c > 0.0 && (a / c) * s <= b - rc {
        return a / c;
    }
    if s > 0.0 && (b / s) * c <= a - rc {
        return b / s;
    }
    // Corner arc centred at (a - rc, b - rc): the far root of |r d - m| = rc.
    let (mx, my) = (a - rc, b - rc);
    let dm = c * mx + s * my;
    dm + (dm * dm - (mx * mx + my * my) + rc * rc).max(0.0).sqrt()
}

/// Dagger: 180 mm double-edged blade (24 degree edges), guard, grip, pommel.
pub(super) fn dagger() -> Option<Built> {
    DoubleEdged {
        len: 0.18,
        base_w: 0.032,
        taper: 0.7,
        taper_end: 0.8,
        edge_angle: 24f64.to_radians(),
        dx: 0.006,
        guard: [0.012, 0.040, 0.012],
        grip: [0.095, 0.0125, 0.0105],
        pommel: [0.026, 0.017],
    }
    .build()
}

/// Arming sword: 750 mm double-edged blade (20 degree edges), cross guard,
/// grip, pommel; about 0.95 m long.
pub(super) fn sword() -> Option<Built> {
    DoubleEdged {
        len: 0.75,
        base_w: 0.046,
        taper: 0.65,
        taper_end: 0.8,
        edge_angle: 20f64.to_radians(),
        dx: 0.015,
        guard: [0.022, 0.100, 0.012],
        grip: [0.125, 0.014, 0.0105],
        pommel: [0.045, 0.024],
    }
    .build()
}

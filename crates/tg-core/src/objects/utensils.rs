//! Kitchen utensils: table spoon, wooden spoon, spatula (turner). Each is one
//! shell, a loft along +x (handle end at -x, working end at +x) whose cross
//! sections change shape from the handle to the bowl or blade.
//!
//! Spoon sections are curved bands: a parabolic centre line of depth `d` and
//! half-width `w` (the bowl opens toward +z), offset by half the thickness on
//! both sides and closed by half-circles at the rims.

use nalgebra::Point3;

use super::build::{Builder, Built, Cap, P2, lerp, ring_x, rounded_rect, smoothstep};

/// Points per band surface (top and bottom) and per rim half-circle.
const BAND_M: usize = 13;
const BAND_K: usize = 3;

/// A curved band section in `(y, z)`, counter-clockwise: bottom surface left to
/// right, right rim, top surface right to left, left rim.
fn band(w: f64, d: f64, t: f64) -> Vec<P2> {
    let centre = |u: f64| [w * u, d * (u * u - 1.0)];
    let tangent = |u: f64| {
        let (a, b) = (w, 2.0 * d * u);
        let n = a.hypot(b);
        [a / n, b / n]
    };
    let us: Vec<f64> = (0..BAND_M)
        .map(|i| (std::f64::consts::FRAC_PI_2 * (2.0 * i as f64 / (BAND_M - 1) as f64 - 1.0)).sin())
        .collect();
    let h = 0.5 * t;
    let at = |u: f64, side: f64| {
        let (c, tg) = (centre(u), tangent(u));
        [c[0] - side * h * tg[1], c[1] + side * h * tg[0]]
    };
    let rim = |u: f64, outward: f64, from_top: bool| -> Vec<P2> {
        let (c, tg) = (centre(u), tangent(u));
        let nrm = [-tg[1], tg[0]];
        (1..=BAND_K)
            .map(|k| {
                let b = std::f64::consts::PI * k as f64 / (BAND_K + 1) as f64;
                let s = if from_top { 1.0 } else { -1.0 };
                let (cn, st) = (s * b.cos(), outward * b.sin());
                [
                    c[0] + h * (nrm[0] * cn + tg[0] * st),
                    c[1] + h * (nrm[1] * cn + tg[1] * st),
                ]
            })
            .collect()
    };
    let mut out = Vec::with_capacity(2 * BAND_M + 2 * BAND_K);
    out.extend(us.iter().map(|&u| at(u, -1.0)));
    out.extend(rim(1.0, 1.0, false));
    out.extend(us.iter().rev().map(|&u| at(u, 1.0)));
    out.extend(rim(-1.0, -1.0, true));
    out
}

/// A spoon, parametrised by its outline along x.
struct Spoon {
    /// Handle: length, half-width at the butt, half-width at the neck start, thickness.
    handle: [f64; 4],
    /// Neck: length, half-width, thickness.
    neck: [f64; 3],
    /// Bowl: back half-length, front half-length, half-width, depth, thickness.
    bowl: [f64; 5],
    /// How far the handle end rises above the bowl rim (m).
    rise: f64,
    /// Ring spacing (m).
    dx: f64,
}

impl Spoon {
    fn bowl_centre(&self) -> f64 {
        let [hl, ..] = self.handle;
        let [nl, ..] = self.neck;
        hl + nl + 0.6 * self.bowl[0]
    }

    /// Half-width, depth, thickness and centre-line height at `x`.
    fn at(&self, x: f64) -> [f64; 4] {
        let [hl, w_butt, w_neck0, t_h] = self.handle;
        let [nl, w_neck, t_n] = self.neck;
        let [lb, lf, wb, depth, t_b] = self.bowl;
        let xc = self.bowl_centre();
        // The handle and neck outline, with a round butt of radius w_butt.
        let butt = if x < w_butt {
            (1.0 - ((w_butt - x) / w_butt).powi(2)).max(0.0).sqrt()
        } else {
            1.0
        };
        let w_stem = if x <= hl {
            lerp(w_butt, w_neck0, x / hl)
        } else {
            lerp(w_neck0, w_neck, smoothstep((x - hl) / nl))
        } * butt;
        let l = if x < xc { lb } else { lf };
        let e = ((x - xc) / l).clamp(-1.0, 1.0);
        let w_bowl = wb * (1.0 - e * e).max(0.0).sqrt();
        // A soft maximum keeps the neck-to-bowl transition smooth.
        let w = (w_stem.powi(4) + w_bowl.powi(4)).powf(0.25);
        let bowl_weight = smoothstep((x - (hl + 0.5 * nl)) / (0.5 * nl + 0.4 * lb));
        let t = if x <= hl {
            t_h
        } else {
            lerp(t_h, t_n, smoothstep((x - hl) / (0.5 * nl)))
        };
        let t = lerp(t, t_b, bowl_weight);
        let d = depth * (w_bowl / wb).powi(2);
        let z = self.rise * (1.0 - smoothstep(x / (0.8 * hl)));
        [w, d, t, z]
    }

    fn build(&self) -> Option<Built> {
        let [_, w_butt, ..] = self.handle;
        let [_, lf, wb, ..] = self.bowl;
        let xc = self.bowl_centre();
        let mut xs: Vec<f64> = (1..=4)
            .map(|k| w_butt * (k as f64 / 4.0).powi(2) * 0.999)
            .collect();
        let n = ((xc - w_butt) / self.dx).round().max(2.0) as usize;
        xs.extend((1..=n).map(|k| lerp(w_butt, xc, k as f64 / n as f64)));
        // The bowl front by angle, stopping where it is 3 mm across.
        let g_max = (0.0015 / wb).acos();
        xs.extend((1..=12).map(|k| xc + lf * (g_max * k as f64 / 12.0).sin()));
        let rings: Vec<_> = xs
            .iter()
            .map(|&x| {
                let [w, d, t, z] = self.at(x);
                ring_x(&band(w.max(0.0015), d, t), x, 0.0, z)
            })
            .collect();
        let back = self.at(0.0);
        let tip = xs.last().copied()? + 0.0015;
        let mut b = Builder::new();
        b.loft(
            &rings,
            Cap::Pole(Point3::new(-0.0008, 0.0, back[3] - back[1])),
            Cap::Pole(Point3::new(tip, 0.0, -0.0004)),
        )?;
        b.finish()
    }
}

/// Table spoon: 190 mm, 42 x 62 mm bowl, 8.5 mm deep, 1.6 mm thick.
pub(super) fn spoon() -> Option<Built> {
    Spoon {
        handle: [0.112, 0.0065, 0.0052, 0.0022],
        neck: [0.022, 0.0032, 0.003],
        bowl: [0.034, 0.027, 0.0205, 0.0085, 0.0016],
        rise: 0.010,
        dx: 0.0025,
    }
    .build()
}

/// Wooden spoon: 300 mm, thick 14 x 8 mm handle, 48 x 70 mm shallow bowl.
pub(super) fn wooden_spoon() -> Option<Built> {
    Spoon {
        handle: [0.205, 0.0035, 0.003, 0.008],
        neck: [0.03, 0.004, 0.0065],
        bowl: [0.038, 0.032, 0.022, 0.006, 0.0045],
        rise: 0.0,
        dx: 0.004,
    }
    .build()
}

/// Spatula (turner): 300 mm; 130 mm handle, cranked shank, 76 x 125 mm blade
/// 2.2 mm thick, thinning to 1.2 mm at the front. One shell of rounded-rectangle
/// sections.
pub(super) fn spatula() -> Option<Built> {
    // (x, half-width y, half-thickness z, centre z)
    let mut sec: Vec<[f64; 4]> = [(0.0, 0.74), (0.004, 0.88), (0.01, 0.96), (0.018, 1.0)]
        .iter()
        .map(|&(x, s)| [x, 0.0125 * s, 0.0085 * s, 0.0])
        .collect();
    sec.extend((1..=10).map(|k| {
        let x = lerp(0.018, 0.13, k as f64 / 10.0);
        let swell = 1.0 + 0.05 * (std::f64::consts::PI * x / 0.13).sin();
        [x, 0.0125 * swell, 0.0085 * swell, 0.0]
    }));
    sec.extend((1..=10).map(|k| {
        let t = k as f64 / 10.0;
        let x = lerp(0.13, 0.18, t);
        let s = smoothstep(t);
        [
            x,
            lerp(0.0125, 0.007, s),
            lerp(0.0085, 0.0022, smoothstep(2.0 * t)),
            -0.014 * s,
        ]
    }));
    let (front, corner, half_w) = (0.30, 0.012, 0.038);
    sec.extend((1..=24).map(|k| {
        let x = lerp(0.18, front - 0.0005, k as f64 / 24.0);
        let grow = smoothstep((x - 0.18) / 0.03);
        let c = (x - (front - corner)).max(0.0);
        let round = corner - (corner * corner - c * c).max(0.0).sqrt();
        let thin = lerp(0.0011, 0.0006, smoothstep((x - 0.26) / 0.04));
        [x, lerp(0.007, half_w, grow) - round, thin, -0.014]
    }));
    let rings: Vec<_> = sec
        .iter()
        .map(|&[x, a, h, z]| ring_x(&rounded_rect(a, h, 0.8 * h, 8, 1, 3), x, 0.0, z))
        .collect();
    let mut b = Builder::new();
    b.loft(&rings, Cap::Flat, Cap::Flat)?;
    b.finish()
}

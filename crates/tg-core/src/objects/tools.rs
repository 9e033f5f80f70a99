//! Hand tools: cross-peen hammer, club hammer (mallet), screwdriver, axe.
//!
//! Frame: the handle runs along +x toward the working end; heads lie along y.
//! A head and its handle are lofted separately, the handle's flat top face
//! against the flat underside of the head (no shared volume), then fused into
//! one shell: the underside gets a hole exactly the handle's top outline,
//! stitched to the handle's top ring, and neither face survives inside the
//! solid. The screwdriver is one loft.

use nalgebra::{Point3, Vector3};

use super::build::{
    Builder, Built, Cap, Chart, Loft, ellipse, lerp, place, ring_x, rounded_rect, smoothstep,
};

/// An elliptic handle along +x from 0 to `len`; `half(t)` gives the half-axes
/// (y, z) at `t = x / len`. The butt at x = 0 is rounded, the top face is flat.
fn straight_handle(b: &mut Builder, len: f64, half: impl Fn(f64) -> [f64; 2]) -> Option<Loft> {
    let butt = [(0.0, 0.82), (0.004, 0.93), (0.01, 0.98), (0.018, 1.0)];
    let mut xs: Vec<(f64, f64)> = butt.to_vec();
    let n = ((len - 0.018) / 0.012).round().max(2.0) as usize;
    xs.extend((1..=n).map(|k| (lerp(0.018, len, k as f64 / n as f64), 1.0)));
    let rings: Vec<_> = xs
        .iter()
        .map(|&(x, s)| {
            let [a, c] = half(x / len);
            ring_x(&ellipse(a * s, c * s, 32), x, 0.0, 0.0)
        })
        .collect();
    b.loft(&rings, Cap::Flat, Cap::Flat)
}

/// Fuses a handle's top face (in the plane `x = top`) into the flat face of
/// `head` that it touches: the head's triangles in that plane facing -x.
fn fuse_head(b: &mut Builder, handle: &Loft, head: &Loft, top: f64) -> Option<()> {
    // Head stations are placed by adding and subtracting half-sizes: the
    // underside is at `top` to rounding, far below a micrometre.
    let underside: Vec<usize> = b
        .select(head.triangles.clone(), |p| (p.x - top).abs() < 1e-9)
        .into_iter()
        .filter(|&t| b.area_normal(t).is_some_and(|n| n.x < 0.0))
        .collect();
    // The handle's top face looks along +x = y x z, the underside back.
    let plane = Chart::Plane {
        origin: Point3::new(top, 0.0, 0.0),
        e1: Vector3::y(),
        e2: Vector3::z(),
    };
    let top_face: Vec<usize> = handle.end_cap.clone().collect();
    b.fuse(&plane, &top_face, &underside)
}

/// A head lofted along +y: `(y, half-z, half-x, corner radius)` sections, each a
/// rounded rectangle centred at `(x_c, y, 0)`. Both ends are flat faces.
fn head_along_y(b: &mut Builder, x_c: f64, sections: &[[f64; 4]]) -> Option<Loft> {
    let rings: Vec<_> = sections
        .iter()
        .map(|&[y, hz, hx, rc]| {
            // (u, v) = (z, x): z x x = +y, the loft direction.
            place(
                &rounded_rect(hz, hx, rc, 4, 4, 3),
                Point3::new(x_c, y, 0.0),
                Vector3::z(),
                Vector3::x(),
            )
        })
        .collect();
    b.loft(&rings, Cap::Flat, Cap::Flat)
}

/// Cross-peen hammer: 285 mm wooden handle, 108 mm steel-like head (25 mm
/// square, chamfered striking face, peen tapering to a 3.6 mm blunt edge).
pub(super) fn hammer(fuse: bool) -> Option<Built> {
    let mut b = Builder::new();
    let len = 0.285;
    let handle = straight_handle(&mut b, len, |t| {
        // Full at the butt, a waist, a slight swell under the head.
        let w = 1.0 - 0.16 * (std::f64::consts::PI * t.min(0.9) / 0.9).sin();
        [0.0145 * w + 0.0005 * t, 0.009 * w]
    })?;
    let (h, rc) = (0.0125, 0.003);
    let mut s = vec![[-0.045, 0.0105, 0.0105, rc], [-0.0437, 0.0121, 0.0121, rc]];
    // No station at y = 0 or at the handle's half-width, so that no head vertex
    // lands on or next to the handle's top outline (fusing needs general position).
    s.extend([-0.042, -0.031, -0.019, -0.006, 0.007, 0.018].map(|y| [y, h, h, rc]));
    s.extend((1..=9).map(|k| {
        let t = k as f64 / 9.0;
        let hx = lerp(h, 0.0018, t);
        [
            lerp(0.018, 0.063, t),
            lerp(h, 0.0115, t),
            hx,
            rc.min(0.7 * hx),
        ]
    }));
    let head = head_along_y(&mut b, len + h, &s)?;
    if fuse {
        fuse_head(&mut b, &handle, &head, len)?;
    }
    b.finish()
}

/// Club hammer (mallet): 260 mm handle, 100 x 45 x 45 mm block head with
/// chamfered faces at both ends.
pub(super) fn mallet(fuse: bool) -> Option<Built> {
    let mut b = Builder::new();
    let len = 0.26;
    let handle = straight_handle(&mut b, len, |t| {
        let w = 1.0 - 0.1 * (std::f64::consts::PI * t).sin();
        [0.0165 * w, 0.012 * w]
    })?;
    let (h, rc) = (0.0225, 0.004);
    let s: Vec<[f64; 4]> = [
        (-0.05, 0.019),
        (-0.0485, 0.0215),
        (-0.046, h),
        (-0.03, h),
        (-0.01, h),
        (0.01, h),
        (0.03, h),
        (0.046, h),
        (0.0485, 0.0215),
        (0.05, 0.019),
    ]
    .iter()
    .map(|&(y, e)| [y, e, e, rc])
    .collect();
    let head = head_along_y(&mut b, len + h, &s)?;
    if fuse {
        fuse_head(&mut b, &handle, &head, len)?;
    }
    b.finish()
}

/// Flat screwdriver: 100 mm fluted handle, 6 mm shaft, flattened 6.2 x 0.8 mm
/// tip; 220 mm long, one shell.
pub(super) fn screwdriver() -> Option<Built> {
    use std::f64::consts::{FRAC_PI_2, PI, TAU};
    // (x, half-axis y, half-axis z, flute depth)
    let mut sec: Vec<[f64; 4]> = (1..=6)
        .map(|k| {
            let a = FRAC_PI_2 * k as f64 / 6.0;
            [
                0.012 * (1.0 - a.cos()),
                0.0155 * a.sin(),
                0.0155 * a.sin(),
                0.0,
            ]
        })
        .collect();
    sec.extend((1..=14).map(|k| {
        let x = lerp(0.012, 0.085, k as f64 / 14.0);
        let r = 0.0155 + 0.0015 * (PI * (x - 0.012) / 0.073).sin();
        let flute = 0.06 * smoothstep((x - 0.012) / 0.01) * (1.0 - smoothstep((x - 0.075) / 0.01));
        [x, r, r, flute]
    }));
    sec.extend((1..=5).map(|k| {
        let t = k as f64 / 5.0;
        let r = lerp(0.0155, 0.0065, smoothstep(t));
        [lerp(0.085, 0.1, t), r, r, 0.0]
    }));
    // The ferrule step: an annulus in the plane x = 0.1 down to the shaft.
    sec.extend((0..=10).map(|k| [lerp(0.1, 0.205, k as f64 / 10.0), 0.003, 0.003, 0.0]));
    sec.extend((1..=5).map(|k| {
        let t = smoothstep(k as f64 / 5.0);
        [
            lerp(0.205, 0.22, k as f64 / 5.0),
            lerp(0.003, 0.0031, t),
            lerp(0.003, 0.0004, t),
            0.0,
        ]
    }));
    let n = 48;
    let rings: Vec<_> = sec
        .iter()
        .map(|&[x, ry, rz, f]| {
            let ring: Vec<[f64; 2]> = (0..n)
                .map(|j| {
                    let t = TAU * j as f64 / n as f64;
                    let m = 1.0 + f * (6.0 * t).cos();
                    [ry * m * t.cos(), rz * m * t.sin()]
                })
                .collect();
            ring_x(&ring, x, 0.0, 0.0)
        })
        .collect();
    let mut b = Builder::new();
    b.loft(&rings, Cap::Pole(Point3::origin()), Cap::Flat)?;
    b.finish()
}

/// Hatchet: 360 mm handle with a knob, 130 mm head (poll, eye block, flared
/// bit) whose bit ends in a curved 24 degree cutting edge (a ridge cap).
pub(super) fn axe(fuse: bool) -> Option<Built> {
    let mut b = Builder::new();
    let len = 0.36;
    let handle = straight_handle(&mut b, len, |t| {
        let knob = 0.25 * (-((t - 0.03) / 0.035).powi(2)).exp();
        [
            0.0165 * (1.0 + knob),
            (0.0108 - 0.0013 * t) * (1.0 + 0.5 * knob),
        ]
    })?;
    let xb = len;
    let (su, sv, sc) = (2usize, 10usize, 3usize);
    // (y, half-thickness z, x_lo, x_hi, edge-curvature weight)
    let mut sec: Vec<[f64; 5]> = vec![[-0.030, 0.0125, xb + 0.0015, xb + 0.0485, 0.0]];
    sec.extend([-0.028, -0.015, 0.003, 0.012, 0.02].map(|y| [y, 0.014, xb, xb + 0.05, 0.0]));
    sec.extend((1..=8).map(|k| {
        let t = k as f64 / 8.0;
        let flare = smoothstep(t);
        [
            lerp(0.02, 0.086, t),
            lerp(0.014, 0.003, t),
            xb - 0.022 * flare,
            xb + 0.05 + 0.018 * flare,
            t,
        ]
    }));
    let (e_lo, e_hi, y_edge, drop) = (xb - 0.024, xb + 0.07, 0.10, 0.006);
    let x_mid = 0.5 * (e_lo + e_hi);
    let kappa = drop / (0.5 * (e_hi - e_lo)).powi(2);
    let rings: Vec<_> = sec
        .iter()
        .map(|&[y, tz, lo, hi, w]| {
            let ring = rounded_rect(tz, 0.5 * (hi - lo), 0.004f64.min(0.6 * tz), su, sv, sc);
            place(
                &ring,
                Point3::new(0.5 * (lo + hi), y, 0.0),
                Vector3::z(),
                Vector3::x(),
            )
            .into_iter()
            .map(|p| p - Vector3::y() * (w * kappa * (p.x - x_mid).powi(2)))
            .collect()
        })
        .collect();
    let m = sv; // index of the last edge point
    let mut map = Vec::with_capacity(2 * su + 2 * sv + 4 * sc);
    map.extend(std::iter::repeat_n(0, su + sc));
    map.extend(0..sv);
    map.extend(std::iter::repeat_n(m, sc + su + sc));
    map.extend((0..sv).map(|k| m - k));
    map.extend(std::iter::repeat_n(0, sc));
    let edge: Vec<Point3<f64>> = (0..=m)
        .map(|k| {
            let x = lerp(e_lo, e_hi, k as f64 / m as f64);
            Point3::new(x, y_edge - kappa * (x - x_mid).powi(2), 0.0)
        })
        .collect();
    let head = b.loft(&rings, Cap::Flat, Cap::Ridge { edge, map })?;
    b.cutting_edge(head.end.clone());
    if fuse {
        fuse_head(&mut b, &handle, &head, xb)?;
    }
    b.finish()
}

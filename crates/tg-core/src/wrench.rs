//! Friction cones and contact wrenches (thesis 5.3.3, Figure 5.5; GraspIt!'s
//! conventions for epsilon).
//!
//! A contact is a hard point contact with Coulomb friction (thesis 5.3.3, "hard
//! contact assumption"). Its friction cone is either the thesis' 8-sided pyramid
//! inscribed in the circular cone (Figure 5.5: 8 directions equally spaced on the
//! unit circle) or the exact circular cone, a second-order cone.
//!
//! Wrenches are 6-vectors `[force; torque]` in the object frame, torques taken about
//! the object's centre of mass. For epsilon (GraspIt!'s `Contact::wrenchFromFrictionEdge`)
//! each edge carries a unit normal force, `f = n + mu (cos t_j u + sin t_j v)`, and its
//! torque is divided by the object's max radius, which is returned with the wrenches.

use nalgebra::{Point3, Vector3, Vector6};

/// Number of edges of the thesis' friction pyramid (thesis 5.3.3.2, Figure 5.5).
pub const PYRAMID_EDGES: usize = 8;

/// A 6-D wrench `[fx, fy, fz, tx, ty, tz]` in the object frame.
pub type Wrench = Vector6<f64>;

/// One hard point contact with friction, as the wrench and LP code needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// Contact point on the object surface, object frame (m).
    pub point: Point3<f64>,
    /// Contact normal pointing into the object (any non-zero length; normalised on use).
    pub normal_in: Vector3<f64>,
    /// Static friction coefficient (dimensionless, >= 0).
    pub mu: f64,
}

/// Which friction cone the contacts get.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionModel {
    /// The thesis' 8-edge pyramid inscribed in the friction cone (thesis 5.3.3.2).
    #[default]
    #[serde(rename = "pyramid8")]
    Pyramid8,
    /// The exact circular cone `|f_t| <= mu f_n` (second-order cone; LP metrics only).
    Cone,
}

impl FrictionModel {
    /// The stable name written to configs and records: `"pyramid8"` or `"cone"`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Pyramid8 => "pyramid8",
            Self::Cone => "cone",
        }
    }
}

/// A contact or parameter that cannot give a wrench.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WrenchError {
    /// A coordinate of a contact point or normal is NaN or infinite.
    #[error("contact {index}: point or normal is not finite")]
    NonFinite {
        /// Index of the contact.
        index: usize,
    },
    /// A contact normal has (almost) zero length.
    #[error("contact {index}: normal has zero length")]
    ZeroNormal {
        /// Index of the contact.
        index: usize,
    },
    /// A friction coefficient is negative, NaN or infinite.
    #[error("contact {index}: friction coefficient {mu} is not a finite number >= 0")]
    BadFriction {
        /// Index of the contact.
        index: usize,
        /// The offending value.
        mu: f64,
    },
    /// The centre of mass is not finite.
    #[error("centre of mass is not finite")]
    BadCentre,
    /// The torque normaliser (max radius) is not a positive finite number.
    #[error("torque normaliser {0} m is not a positive finite number")]
    BadRadius(f64),
}

/// A contact after validation: unit inward normal and an orthonormal tangent basis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactFrame {
    /// Contact point, object frame (m).
    pub point: Point3<f64>,
    /// Unit inward normal.
    pub normal: Vector3<f64>,
    /// First unit tangent (the 0-degree direction of the pyramid).
    pub u: Vector3<f64>,
    /// Second unit tangent, `normal x u`.
    pub v: Vector3<f64>,
    /// Static friction coefficient.
    pub mu: f64,
}

impl ContactFrame {
    /// Validates a contact and builds its frame; `index` only names it in errors.
    pub fn new(contact: &ContactPoint, index: usize) -> Result<Self, WrenchError> {
        let finite = contact.point.coords.iter().all(|c| c.is_finite())
            && contact.normal_in.iter().all(|c| c.is_finite());
        if !finite {
            return Err(WrenchError::NonFinite { index });
        }
        if !(contact.mu.is_finite() && contact.mu >= 0.0) {
            return Err(WrenchError::BadFriction {
                index,
                mu: contact.mu,
            });
        }
        let len = contact.normal_in.norm();
        if !len.is_finite() || len <= 1e-12 {
            return Err(WrenchError::ZeroNormal { index });
        }
        let normal = contact.normal_in / len;
        let (u, v) = tangent_basis(&normal);
        Ok(Self {
            point: contact.point,
            normal,
            u,
            v,
            mu: contact.mu,
        })
    }

    /// Unit tangent direction `j` of the pyramid: `cos(j 45deg) u + sin(j 45deg) v`.
    pub fn edge_direction(&self, j: usize) -> Vector3<f64> {
        let theta = j as f64 * std::f64::consts::TAU / PYRAMID_EDGES as f64;
        self.u * theta.cos() + self.v * theta.sin()
    }

    /// Force of pyramid edge `j` for a unit normal force: `n + mu d_j` (GraspIt!'s edge,
    /// not renormalised, so its length is `sqrt(1 + mu^2)`).
    pub fn edge_force(&self, j: usize) -> Vector3<f64> {
        self.normal + self.edge_direction(j) * self.mu
    }
}

/// Validates every contact; the error names the first bad one.
pub fn contact_frames(contacts: &[ContactPoint]) -> Result<Vec<ContactFrame>, WrenchError> {
    contacts
        .iter()
        .enumerate()
        .map(|(i, c)| ContactFrame::new(c, i))
        .collect()
}

/// A deterministic orthonormal tangent basis `(u, v)` of a unit normal, `v = n x u`.
///
/// `u` is the coordinate axis least aligned with `n`, projected onto the tangent plane:
/// the same normal always gives the same pyramid orientation.
pub fn tangent_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = n.map(f64::abs);
    let axis = if a.x <= a.y && a.x <= a.z {
        Vector3::x()
    } else if a.y <= a.z {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let u = (axis - n * n.dot(&axis)).normalize();
    let v = n.cross(&u);
    (u, v)
}

/// The wrench of a force applied at a point: `[f; (p - com) x f / torque_scale]`.
pub fn wrench_at(
    point: &Point3<f64>,
    force: &Vector3<f64>,
    com: &Point3<f64>,
    torque_scale: f64,
) -> Wrench {
    let torque = (point - com).cross(force) / torque_scale;
    Wrench::new(force.x, force.y, force.z, torque.x, torque.y, torque.z)
}

/// A pure force through the centre of mass (zero torque): `[f; 0]`.
pub fn force_wrench(force: &Vector3<f64>) -> Wrench {
    Wrench::new(force.x, force.y, force.z, 0.0, 0.0, 0.0)
}

/// A pure torque (a couple, the same about every point): `[0; t]`.
pub fn torque_wrench(torque: &Vector3<f64>) -> Wrench {
    Wrench::new(0.0, 0.0, 0.0, torque.x, torque.y, torque.z)
}

/// The edge wrenches of a grasp with the torque normaliser they were made with.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeWrenches {
    /// One wrench per pyramid edge per contact, contact-major (`8 i + j`).
    pub wrenches: Vec<Wrench>,
    /// The length the torques were divided by (m): the object's max radius.
    pub torque_normaliser_m: f64,
}

/// The 8 pyramid edge wrenches of every contact, about `com`, torques divided by
/// `max_radius_m` (GraspIt!'s L1 grasp wrench space generators; fact sheet section 6).
pub fn edge_wrenches(
    contacts: &[ContactPoint],
    com: &Point3<f64>,
    max_radius_m: f64,
) -> Result<EdgeWrenches, WrenchError> {
    if !com.coords.iter().all(|c| c.is_finite()) {
        return Err(WrenchError::BadCentre);
    }
    if !(max_radius_m.is_finite() && max_radius_m > 0.0) {
        return Err(WrenchError::BadRadius(max_radius_m));
    }
    let frames = contact_frames(contacts)?;
    let wrenches = frames
        .iter()
        .flat_map(|f| {
            (0..PYRAMID_EDGES)
                .map(move |j| wrench_at(&f.point, &f.edge_force(j), com, max_radius_m))
        })
        .collect();
    Ok(EdgeWrenches {
        wrenches,
        torque_normaliser_m: max_radius_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn contact(p: [f64; 3], n: [f64; 3], mu: f64) -> ContactPoint {
        ContactPoint {
            point: Point3::from(p),
            normal_in: Vector3::from(n),
            mu,
        }
    }

    #[test]
    fn edges_lie_on_the_cone_boundary_and_span_the_octagon() {
        let c = contact([0.0, 0.0, 0.1], [0.3, -0.2, -1.0], 0.5);
        let f = ContactFrame::new(&c, 0).unwrap();
        assert!((f.normal.norm() - 1.0).abs() < 1e-15);
        for j in 0..PYRAMID_EDGES {
            let e = f.edge_force(j);
            let normal_part = e.dot(&f.normal);
            let tangential = (e - f.normal * normal_part).norm();
            assert!((normal_part - 1.0).abs() < 1e-14);
            assert!((tangential - 0.5).abs() < 1e-14);
        }
        // Opposite edges cancel their tangential parts: the octagon is centred.
        let sum: Vector3<f64> = (0..PYRAMID_EDGES).map(|j| f.edge_direction(j)).sum();
        assert!(sum.norm() < 1e-14);
        // Consecutive edges are 45 degrees apart.
        let cos = f.edge_direction(0).dot(&f.edge_direction(1));
        assert!((cos - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-14);
    }

    #[test]
    fn edge_wrench_torque_is_divided_by_the_radius() {
        let c = contact([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.0);
        let com = Point3::new(0.0, 0.0, 0.0);
        let w = edge_wrenches(&[c], &com, 0.1).unwrap();
        assert_eq!(w.wrenches.len(), 8);
        assert_eq!(w.torque_normaliser_m, 0.1);
        // A frictionless push through the centre has no torque.
        for x in &w.wrenches {
            assert!((x - Wrench::new(-1.0, 0.0, 0.0, 0.0, 0.0, 0.0)).norm() < 1e-15);
        }
        // An off-centre force: r = (0, 0.05, 0), f = (-1, 0, 0), r x f = (0, 0, 0.05).
        let c = contact([0.0, 0.05, 0.0], [-1.0, 0.0, 0.0], 0.0);
        let w = edge_wrenches(&[c], &com, 0.1).unwrap();
        let first = w.wrenches.first().unwrap();
        assert!((first[5] - 0.5).abs() < 1e-15);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let com = Point3::origin();
        let nan = contact([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], 0.2);
        assert_eq!(
            edge_wrenches(&[nan], &com, 1.0),
            Err(WrenchError::NonFinite { index: 0 })
        );
        let zero = contact([0.0; 3], [0.0; 3], 0.2);
        let ok = contact([0.0; 3], [0.0, 0.0, 1.0], 0.2);
        assert_eq!(
            edge_wrenches(&[ok, zero], &com, 1.0),
            Err(WrenchError::ZeroNormal { index: 1 })
        );
        let neg = contact([0.0; 3], [0.0, 0.0, 1.0], -0.1);
        assert!(matches!(
            edge_wrenches(&[neg], &com, 1.0),
            Err(WrenchError::BadFriction { index: 0, .. })
        ));
        assert_eq!(
            edge_wrenches(&[ok], &com, 0.0),
            Err(WrenchError::BadRadius(0.0))
        );
        assert_eq!(
            edge_wrenches(&[ok], &Point3::new(f64::INFINITY, 0.0, 0.0), 1.0),
            Err(WrenchError::BadCentre)
        );
        assert_eq!(edge_wrenches(&[], &com, 1.0).unwrap().wrenches.len(), 0);
    }

    #[test]
    fn friction_model_names() {
        // The material table lives in `grasp::FrictionTable`; here only the cone model.
        let json = serde_json::to_string(&FrictionModel::Pyramid8).unwrap();
        assert_eq!(json, "\"pyramid8\"");
        let back: FrictionModel = serde_json::from_str("\"cone\"").unwrap();
        assert_eq!(back, FrictionModel::Cone);
    }

    proptest! {
        #[test]
        fn tangent_basis_is_orthonormal(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0) {
            let n = Vector3::new(x, y, z);
            prop_assume!(n.norm() > 1e-3);
            let n = n.normalize();
            let (u, v) = tangent_basis(&n);
            prop_assert!((u.norm() - 1.0).abs() < 1e-12);
            prop_assert!((v.norm() - 1.0).abs() < 1e-12);
            prop_assert!(u.dot(&n).abs() < 1e-12);
            prop_assert!(v.dot(&n).abs() < 1e-12);
            prop_assert!(u.dot(&v).abs() < 1e-12);
            prop_assert!((u.cross(&v) - n).norm() < 1e-12);
        }
    }
}

//! Static friction coefficients between contact materials.
//!
//! The default table is GraspIt!'s (`World::setDefaults`, reference sheet section 5):
//! seven materials, symmetric. Objects are hard plastic by default (thesis 5.3.3); the
//! built-in Barrett's links are rubber as in GraspIt!'s BH8-280 file (mu = 1.0 on
//! plastic), and metal fingers as the thesis' prose assumes give mu = 0.2.

use super::GraspError;

/// The material names of GraspIt!'s table, in its order.
pub const GRASPIT_MATERIALS: [&str; 7] = [
    "frictionless",
    "glass",
    "metal",
    "plastic",
    "wood",
    "rubber",
    "stone",
];

/// GraspIt!'s static coefficients, row/column order of [`GRASPIT_MATERIALS`] (sheet 5).
const GRASPIT_MU: [[f64; 7]; 7] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.2, 0.2, 0.2, 0.3, 1.0, 0.3],
    [0.0, 0.2, 0.2, 0.2, 0.3, 1.0, 0.4],
    [0.0, 0.2, 0.2, 0.3, 0.4, 1.0, 0.4],
    [0.0, 0.3, 0.3, 0.4, 0.4, 1.0, 0.6],
    [0.0, 1.0, 1.0, 1.0, 1.0, 2.0, 1.5],
    [0.0, 0.3, 0.4, 0.4, 0.6, 1.5, 0.7],
];

/// A symmetric table of static friction coefficients between named materials.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionTable {
    names: Vec<String>,
    /// Row-major `names.len()` squared, symmetric.
    mu: Vec<f64>,
}

impl Default for FrictionTable {
    fn default() -> Self {
        Self::graspit()
    }
}

impl FrictionTable {
    /// GraspIt!'s static table (frictionless, glass, metal, plastic, wood, rubber, stone).
    pub fn graspit() -> Self {
        Self {
            names: GRASPIT_MATERIALS.iter().map(|s| s.to_string()).collect(),
            mu: GRASPIT_MU.iter().flatten().copied().collect(),
        }
    }

    /// The material names known to the table.
    pub fn materials(&self) -> &[String] {
        &self.names
    }

    /// The coefficient between materials `a` and `b`, if both are known.
    pub fn mu(&self, a: &str, b: &str) -> Option<f64> {
        let i = self.names.iter().position(|n| n == a)?;
        let j = self.names.iter().position(|n| n == b)?;
        self.mu
            .get(i * self.names.len() + j)
            .copied()
            .filter(|m| !m.is_nan())
    }

    /// Sets the coefficient of the pair (both orders), adding unknown materials with
    /// no coefficients against the others yet (a lookup of such a pair gives `None`).
    pub fn set(&mut self, a: &str, b: &str, mu: f64) -> Result<(), GraspError> {
        if !(mu.is_finite() && mu >= 0.0) {
            return Err(GraspError::InvalidConfig {
                name: "friction coefficient",
                value: mu,
                reason: "must be finite and non-negative",
            });
        }
        if a.is_empty() || b.is_empty() {
            return Err(GraspError::UnknownMaterial {
                name: String::new(),
            });
        }
        let i = self.index_or_add(a);
        let j = self.index_or_add(b);
        let n = self.names.len();
        for (r, c) in [(i, j), (j, i)] {
            if let Some(slot) = self.mu.get_mut(r * n + c) {
                *slot = mu;
            }
        }
        Ok(())
    }

    /// The index of `name`, growing the table (with NaN = unknown entries) if new.
    fn index_or_add(&mut self, name: &str) -> usize {
        if let Some(i) = self.names.iter().position(|n| n == name) {
            return i;
        }
        let n = self.names.len();
        let mut grown = vec![f64::NAN; (n + 1) * (n + 1)];
        for r in 0..n {
            for c in 0..n {
                if let (Some(dst), Some(src)) =
                    (grown.get_mut(r * (n + 1) + c), self.mu.get(r * n + c))
                {
                    *dst = *src;
                }
            }
        }
        self.mu = grown;
        self.names.push(name.to_string());
        n
    }

    /// The coefficient between `a` and `b`, or an error naming the unknown material or pair.
    pub(super) fn lookup(&self, a: &str, b: &str) -> Result<f64, GraspError> {
        for name in [a, b] {
            if !self.names.iter().any(|n| n == name) {
                return Err(GraspError::UnknownMaterial {
                    name: name.to_string(),
                });
            }
        }
        match self.mu(a, b) {
            Some(mu) => Ok(mu),
            None => Err(GraspError::UnknownMaterial {
                name: format!("{a}/{b} (no coefficient for this pair)"),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn graspit_table_is_symmetric_and_has_the_thesis_default() {
        let t = FrictionTable::graspit();
        for a in GRASPIT_MATERIALS {
            for b in GRASPIT_MATERIALS {
                assert_eq!(t.mu(a, b), t.mu(b, a), "{a}/{b}");
            }
        }
        // Thesis 5.3.3: metal fingers on hard plastic.
        assert_eq!(t.mu("metal", "plastic"), Some(0.2));
        assert_eq!(t.mu("rubber", "rubber"), Some(2.0));
        assert_eq!(t.mu("wood", "stone"), Some(0.6));
        assert_eq!(t.mu("frictionless", "rubber"), Some(0.0));
        assert_eq!(t.mu("metal", "unobtainium"), None);
    }

    #[test]
    fn set_adds_materials_and_unknown_pairs_are_errors() {
        let mut t = FrictionTable::graspit();
        t.set("silicone", "metal", 0.9).unwrap();
        assert_eq!(t.lookup("metal", "silicone").unwrap(), 0.9);
        assert_eq!(t.lookup("metal", "plastic").unwrap(), 0.2);
        assert!(matches!(
            t.lookup("silicone", "wood"),
            Err(GraspError::UnknownMaterial { .. })
        ));
        assert!(matches!(
            t.lookup("felt", "wood"),
            Err(GraspError::UnknownMaterial { name }) if name == "felt"
        ));
        assert!(t.set("metal", "wood", -1.0).is_err());
        assert!(t.set("metal", "wood", f64::NAN).is_err());
        t.set("metal", "wood", 0.35).unwrap();
        assert_eq!(t.mu("wood", "metal"), Some(0.35));
    }
}

//! Deliberately wrong models: the controllers of the paper run on masses
//! known only to +-50 % (eq. 60). Scaling a link scales its mass and its
//! rotational inertia by the same factor, which keeps it physical.

use super::{ModelError, RobotModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How to perturb the link masses of a model.
#[derive(Debug, Clone, PartialEq)]
pub enum MassPerturbation {
    /// Multiply the mass and inertia of the named links (all links if the
    /// list is empty) by `factor` (> 0).
    Scale {
        /// Factor, > 0.
        factor: f64,
        /// Links to scale; empty means every link.
        links: Vec<String>,
    },
    /// Multiply each named link's mass and inertia (every link if empty) by
    /// an independent `1 + u`, `u` uniform in `[-fraction, +fraction]`,
    /// drawn from a ChaCha8 generator seeded with `seed`, in URDF link order.
    Random {
        /// Bound on the relative error, in [0, 1).
        fraction: f64,
        /// Seed of the generator.
        seed: u64,
        /// Links to perturb; empty means every link.
        links: Vec<String>,
    },
}

impl RobotModel {
    /// A copy of this model with perturbed link masses; the lumped body
    /// inertias are rebuilt. Returns the factor applied to each link (URDF
    /// order) with the model.
    pub fn perturbed(
        &self,
        perturbation: &MassPerturbation,
    ) -> Result<(RobotModel, Vec<f64>), ModelError> {
        let bad = |message: String| ModelError::BadPerturbation {
            file: self.urdf_path.clone(),
            message,
        };
        let names = match perturbation {
            MassPerturbation::Scale { links, .. } | MassPerturbation::Random { links, .. } => links,
        };
        for name in names {
            if self.link_index(name).is_none() {
                return Err(bad(format!("no link named '{name}'")));
            }
        }
        let selected =
            |i: usize| names.is_empty() || names.iter().any(|n| *n == self.links[i].name);
        let mut factors = vec![1.0; self.links.len()];
        match *perturbation {
            MassPerturbation::Scale { factor, .. } => {
                if !(factor.is_finite() && factor > 0.0) {
                    return Err(bad(format!("scale factor must be > 0, got {factor}")));
                }
                for (i, f) in factors.iter_mut().enumerate() {
                    if selected(i) {
                        *f = factor;
                    }
                }
            }
            MassPerturbation::Random { fraction, seed, .. } => {
                if !(0.0..1.0).contains(&fraction) {
                    return Err(bad(format!(
                        "random fraction must be in [0, 1) so masses stay positive, got {fraction}"
                    )));
                }
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                for (i, f) in factors.iter_mut().enumerate() {
                    // Draw for every link so a link's factor does not depend
                    // on which others are selected.
                    let u: f64 = rng.random_range(-1.0..=1.0);
                    if selected(i) && fraction > 0.0 {
                        *f = 1.0 + fraction * u;
                    }
                }
            }
        }
        let mut model = self.clone();
        for (link, f) in model.links.iter_mut().zip(&factors) {
            link.inertia.mass *= f;
            link.inertia.inertia_com *= *f;
        }
        model.relump_bodies();
        Ok((model, factors))
    }
}

//! The filter of the line search (Wächter & Biegler 2006): the (θ, φ)
//! pairs a trial step must improve on, and the constants of its
//! acceptance tests.

/// Filter line search constants (Wächter & Biegler 2006, IPOPT's values).
pub(super) const GAMMA_THETA: f64 = 1e-5;
pub(super) const GAMMA_PHI: f64 = 1e-8;
pub(super) const DELTA_SWITCH: f64 = 1.0;
pub(super) const S_THETA: f64 = 1.1;
pub(super) const S_PHI: f64 = 2.3;
pub(super) const ETA_PHI: f64 = 1e-8;

/// The filter: (θ, φ) pairs a trial must not be dominated by, and the
/// bounds on θ.
#[derive(Debug, Clone)]
pub(super) struct Filter {
    pub(super) entries: Vec<(f64, f64)>,
    pub(super) theta_max: f64,
    pub(super) theta_min: f64,
}

impl Filter {
    pub(super) fn new(theta0: f64) -> Self {
        Filter {
            entries: Vec::new(),
            theta_max: 1e4 * theta0.max(1.0),
            theta_min: 1e-4 * theta0.max(1.0),
        }
    }

    pub(super) fn admits(&self, theta: f64, phi: f64) -> bool {
        self.entries.iter().all(|(t, p)| theta < *t || phi < *p)
    }

    pub(super) fn add(&mut self, theta: f64, phi: f64) {
        self.entries.retain(|(t, p)| !(theta <= *t && phi <= *p));
        self.entries.push((theta, phi));
    }
}

//! Force tracking of a teleoperation run while the sponge touches a fixed
//! object: what the operator feels against what the slaves meet.

use super::Summary;

/// Force tracking of a teleoperation run while the sponge touches an
/// object: F_h against the environment's force on the locked system F_L
/// (transparent: F_h = -F_L, the operator feels what the slaves meet).
#[derive(Debug, Clone, Default)]
pub struct ForceTracking {
    steps: u64,
    error_sq_sum: f64,
    ratio_sum: f64,
    ratio_steps: u64,
}

impl ForceTracking {
    /// One step: the operator's force F_h and the environment's force on
    /// the locked system F_L, N per task axis.
    pub fn update(&mut self, f_h: &[f64], f_l: &[f64]) {
        let err_sq: f64 = f_h.iter().zip(f_l).map(|(h, l)| (h + l) * (h + l)).sum();
        self.error_sq_sum += err_sq;
        self.steps += 1;
        let h = f_h.iter().map(|x| x * x).sum::<f64>().sqrt();
        let l = f_l.iter().map(|x| x * x).sum::<f64>().sqrt();
        // A ratio needs a push to compare with.
        if h > 1e-3 {
            self.ratio_sum += l / h;
            self.ratio_steps += 1;
        }
    }

    /// Writes `contact_steps`, `force_tracking_rms_n`, `force_ratio_mean`.
    pub fn write(&self, s: &mut Summary) {
        s.contact_steps = self.steps;
        s.force_tracking_rms_n =
            (self.steps > 0).then(|| (self.error_sq_sum / self.steps as f64).sqrt());
        s.force_ratio_mean =
            (self.ratio_steps > 0).then(|| self.ratio_sum / self.ratio_steps as f64);
    }
}

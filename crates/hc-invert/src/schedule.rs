//! Learning-rate ramp and latent-noise annealing of the stylegan2-ada projector.

use serde::{Deserialize, Serialize};

/// The projector's schedules over the fraction `t = step / steps` of the run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// Peak learning rate (projector: 0.1).
    pub learning_rate: f64,
    /// Fraction of the run over which the rate ramps up linearly (0.05).
    pub lr_rampup: f64,
    /// Fraction at the end over which it falls to 0 along a half cosine (0.25).
    pub lr_rampdown: f64,
    /// Latent noise at `t = 0`, as a fraction of the W standard deviation (0.05).
    pub initial_noise_factor: f64,
    /// Fraction of the run over which the latent noise decays quadratically to 0 (0.75).
    pub noise_ramp: f64,
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule {
            learning_rate: 0.1,
            lr_rampup: 0.05,
            lr_rampdown: 0.25,
            initial_noise_factor: 0.05,
            noise_ramp: 0.75,
        }
    }
}

impl Schedule {
    /// A constant learning rate and no latent noise (the peer benchmark's plain Adam).
    pub fn constant(learning_rate: f64) -> Self {
        Schedule {
            learning_rate,
            lr_rampup: 0.0,
            lr_rampdown: 0.0,
            initial_noise_factor: 0.0,
            noise_ramp: 1.0,
        }
    }

    /// `lr(t) = lr₀ · (½ − ½ cos(π · min(1, (1 − t)/rampdown))) · min(1, t/rampup)`;
    /// a zero ramp length switches that ramp off.
    pub fn learning_rate_at(&self, t: f64) -> f64 {
        let down = if self.lr_rampdown > 0.0 {
            let r = ((1.0 - t) / self.lr_rampdown).min(1.0);
            0.5 - 0.5 * (r * std::f64::consts::PI).cos()
        } else {
            1.0
        };
        let up = if self.lr_rampup > 0.0 {
            (t / self.lr_rampup).min(1.0)
        } else {
            1.0
        };
        self.learning_rate * down * up
    }

    /// Latent noise scale `σ_w · factor · max(0, 1 − t/ramp)²` for W spread `w_std`.
    pub fn latent_noise_at(&self, t: f64, w_std: f64) -> f64 {
        if self.noise_ramp <= 0.0 {
            return 0.0;
        }
        w_std * self.initial_noise_factor * (1.0 - t / self.noise_ramp).max(0.0).powi(2)
    }
}

//! Exploration noise for continuous actions: DDPG's Ornstein-Uhlenbeck process and TD3's
//! independent Gaussian, both drawn from the run's own seeded generator.

use rand::RngExt;
use rand::rngs::Xoshiro256PlusPlus;

/// One standard normal draw (Box-Muller on two uniform draws).
pub fn standard_normal(rng: &mut Xoshiro256PlusPlus) -> f32 {
    // 1 - U(0, 1) is in (0, 1]: the logarithm stays finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// How exploratory actions are perturbed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Exploration {
    /// `x += theta (0 - x) + sigma N(0, 1)` per step, reset at every episode's start
    /// (Lillicrap et al.: theta 0.15, sigma 0.2), temporally correlated as momentum-driven
    /// bodies need.
    OrnsteinUhlenbeck {
        /// Pull back to zero.
        theta: f32,
        /// Step noise.
        sigma: f32,
    },
    /// Independent `N(0, sigma^2)` per step (Fujimoto et al.: 0.1).
    Gaussian {
        /// Standard deviation.
        sigma: f32,
    },
}

/// The running state of an [`Exploration`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Noise {
    kind: Exploration,
    state: Vec<f32>,
}

impl Noise {
    /// Noise for `width` action entries, at rest.
    pub fn new(kind: Exploration, width: usize) -> Self {
        Noise {
            kind,
            state: vec![0.0; width],
        }
    }

    /// A new episode: the process restarts at zero.
    pub fn reset(&mut self) {
        self.state.fill(0.0);
    }

    /// This step's noise, one entry per action.
    pub fn sample(&mut self, rng: &mut Xoshiro256PlusPlus) -> &[f32] {
        for x in &mut self.state {
            let n = standard_normal(rng);
            *x = match self.kind {
                Exploration::OrnsteinUhlenbeck { theta, sigma } => *x - theta * *x + sigma * n,
                Exploration::Gaussian { sigma } => sigma * n,
            };
        }
        &self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn moments(kind: Exploration) -> (f64, f64, f64) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let mut noise = Noise::new(kind, 1);
        let xs: Vec<f64> = (0..200_000)
            .map(|_| f64::from(noise.sample(&mut rng)[0]))
            .collect();
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let lag1 = xs
            .windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>()
            / n
            / var;
        (mean, var, lag1)
    }

    /// Gaussian: mean 0, variance sigma^2, no correlation. OU: stationary variance
    /// sigma^2 / (1 - (1 - theta)^2) and lag-one correlation 1 - theta.
    #[test]
    fn noise_has_its_stated_moments() {
        let (m, v, c) = moments(Exploration::Gaussian { sigma: 0.1 });
        assert!(
            m.abs() < 1e-3 && (v - 0.01).abs() < 3e-4 && c.abs() < 0.01,
            "{m} {v} {c}"
        );
        let (theta, sigma) = (0.15f64, 0.2f64);
        let (m, v, c) = moments(Exploration::OrnsteinUhlenbeck {
            theta: theta as f32,
            sigma: sigma as f32,
        });
        let want = sigma * sigma / (1.0 - (1.0 - theta).powi(2));
        assert!(m.abs() < 0.02, "{m}");
        assert!((v - want).abs() < 0.05 * want, "{v} vs {want}");
        assert!((c - (1.0 - theta)).abs() < 0.01, "{c}");
    }
}

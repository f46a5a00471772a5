//! The self-generated phase of the paper's Hopper and Walker experiments: a height-band phase
//! estimator a device runs on its own observation, with the thresholds the trainer stored in
//! the policy file. The trainer labels its training data with this same code.
//!
//! With `n` phases and thresholds `d_low < d_high`: at or below `d_low` the band phase is 0, at
//! or above `d_high` it is `pi`, and between them the height range is split into `n / 2` equal
//! bands, band `i` giving `2pi i / n`. While the vertical velocity is positive (rising) the
//! phase is the band phase; while it is negative (falling) it is `2pi` minus the band phase
//! (0 stays 0), so one hop runs once around the cycle. At a velocity of exactly zero (the
//! apex, or standing still) the estimator keeps the phase it gave last: that memory is its
//! only state. The paper reads the centre of mass; phaserl reads the observation entries the
//! policy names (by default the torso height and vertical velocity, which a device can measure).

use phaserl_export::EstimatorSpec;

use crate::network::Observation;
use crate::phase::CYCLE;
use crate::{Error, Result};

/// A running phase estimator: its parameters and the phase it gave last.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseEstimator {
    spec: EstimatorSpec,
    previous: f32,
}

impl PhaseEstimator {
    /// An estimator with `spec`'s parameters (checked as the file reader checks them), at
    /// phase 0.
    pub fn new(spec: EstimatorSpec) -> Result<Self> {
        spec.validate().map_err(|_| Error::Estimator)?;
        Ok(PhaseEstimator {
            spec,
            previous: 0.0,
        })
    }

    /// Its parameters.
    pub fn spec(&self) -> &EstimatorSpec {
        &self.spec
    }

    /// Back to phase 0, as at an episode's start.
    pub fn reset(&mut self) {
        self.previous = 0.0;
    }

    /// The phase it gave last: its whole running state, which a training checkpoint keeps.
    pub fn last_phase(&self) -> f32 {
        self.previous
    }

    /// Goes on as if it had last given `phase` (restoring [`last_phase`](Self::last_phase)).
    pub fn resume_at(&mut self, phase: f32) {
        self.previous = phase;
    }

    /// The band phase of `height`, in `[0, pi]`.
    pub fn band_phase(&self, height: f32) -> f32 {
        let s = &self.spec;
        let half = s.phases / 2;
        let band = if height <= s.low {
            0
        } else if height >= s.high {
            half
        } else {
            let f = (height - s.low) / (s.high - s.low) * half as f32;
            // `f` is in [0, half); the `min` keeps a rounding at the top edge in the last band.
            (libm::floorf(f) as u32).min(half - 1)
        };
        CYCLE * band as f32 / s.phases as f32
    }

    /// The phase for this step's observation, remembered for the next.
    pub fn phase(&mut self, obs: &[f32]) -> Result<f32> {
        self.observe(Observation::Values(obs))
    }

    /// [`phase`](Self::phase) for an observation given either way (values, or little-endian
    /// bytes as a log holds them).
    pub fn observe(&mut self, obs: Observation<'_>) -> Result<f32> {
        let read = |i: u32| -> Result<f32> {
            let index = i as usize;
            if index >= obs.len() {
                return Err(Error::ObservationLength {
                    expected: index + 1,
                    got: obs.len(),
                });
            }
            let v = obs.get(index);
            if v.is_finite() {
                Ok(v)
            } else {
                Err(Error::NonFiniteObservation { index })
            }
        };
        let (height, velocity) = (
            read(self.spec.height_index)?,
            read(self.spec.velocity_index)?,
        );
        Ok(self.update(height, velocity))
    }

    /// The phase for a (finite) height and vertical velocity, remembered for the next step.
    fn update(&mut self, height: f32, velocity: f32) -> f32 {
        let band = self.band_phase(height);
        let phase = if velocity > 0.0 {
            band
        } else if velocity < 0.0 {
            if band == 0.0 { 0.0 } else { CYCLE - band }
        } else {
            self.previous
        };
        self.previous = phase;
        phase
    }
}

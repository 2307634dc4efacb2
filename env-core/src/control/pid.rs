//! The discrete PID of the paper's eq. 32,
//! u(k) = Kp e(k) + Ki Σ_{j=0..k} e(j) + Kd (e(k) − e(k−1)).
//!
//! The paper prints continuous-time gains of Kp + Ki/s + Kd s: its closed-loop
//! transfer functions (eq. 33) are exactly that PID around its plant (see
//! `paper.md`). At sample time T, eq. 32 therefore uses Kp, Ki·T and Kd/T.

use serde::{Deserialize, Serialize};

/// Continuous-time PID gains of Kp + Ki/s + Kd s, in the units of the loop
/// they close (output unit per error unit, per error unit·second, and per
/// error unit/second).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidGains {
    /// Proportional gain Kp.
    pub kp: f64,
    /// Integral gain Ki (per second).
    pub ki: f64,
    /// Derivative gain Kd (seconds).
    pub kd: f64,
}

impl PidGains {
    /// The paper's right-tensioner gains (section 3.2).
    pub const PAPER_RIGHT: PidGains = PidGains {
        kp: 9.945e-2,
        ki: 1.247e-4,
        kd: 1.967e-4,
    };
    /// The paper's left-tensioner gains (section 3.2).
    pub const PAPER_LEFT: PidGains = PidGains {
        kp: 8.327e-2,
        ki: 6.901e-5,
        kd: 8.712e-3,
    };
}

/// Eq. 32 at a fixed sample time, with e(−1) = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiscretePid {
    gains: PidGains,
    /// Sample time T (s).
    sample_time: f64,
    /// Σ e(j) so far.
    error_sum: f64,
    /// e(k − 1).
    previous_error: f64,
}

impl DiscretePid {
    /// A PID with zero history. `sample_time` is T (s).
    pub fn new(gains: PidGains, sample_time: f64) -> Self {
        Self {
            gains,
            sample_time,
            error_sum: 0.0,
            previous_error: 0.0,
        }
    }

    /// The gains.
    pub fn gains(&self) -> PidGains {
        self.gains
    }

    /// The history, [Σ e(j), e(k − 1)], for snapshots.
    pub fn state(&self) -> [f64; 2] {
        [self.error_sum, self.previous_error]
    }

    /// Restores [`DiscretePid::state`].
    pub fn set_state(&mut self, state: [f64; 2]) {
        [self.error_sum, self.previous_error] = state;
    }

    /// u(k) for the error e(k) (eq. 32).
    pub fn update(&mut self, error: f64) -> f64 {
        let PidGains { kp, ki, kd } = self.gains;
        let t = self.sample_time;
        self.error_sum += error;
        let u = kp * error + ki * t * self.error_sum + kd / t * (error - self.previous_error);
        self.previous_error = error;
        u
    }
}

impl DiscretePid {
    /// Eq. 32 driving an actuator of range ±`limit`: the output is
    /// `offset + sign · u(k)`, clipped to ±`limit`; while clipped in the
    /// direction the error pushes, this sample's error is taken back out of
    /// the sum (anti-windup by conditional integration). `sign` is the
    /// plant's sign (±1).
    pub fn update_limited(&mut self, error: f64, offset: f64, sign: f64, limit: f64) -> f64 {
        let sum = self.error_sum;
        let raw = offset + sign * self.update(error);
        let out = raw.clamp(-limit, limit);
        if out != raw && (raw - out).signum() == (sign * error).signum() {
            self.error_sum = sum;
        }
        out
    }
}

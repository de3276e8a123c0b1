//! The PID controller as a value: gains in, state (the integral) carried by the value, no clock.

use serde::{Deserialize, Serialize};

/// Proportional, integral and derivative gains of one loop. Units depend on the loop: the position
/// loops map m → m/s² (kp, 1/s²), the attitude loops map rad → rad/s² (kp, 1/s²); ki has one more
/// 1/s, kd one less.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

impl PidGains {
    pub const fn new(kp: f64, ki: f64, kd: f64) -> Self {
        PidGains { kp, ki, kd }
    }

    /// The gains as `[kp, ki, kd]` (the PSO's coordinates).
    pub fn to_array(self) -> [f64; 3] {
        [self.kp, self.ki, self.kd]
    }

    pub fn from_array(values: [f64; 3]) -> Self {
        PidGains { kp: values[0], ki: values[1], kd: values[2] }
    }
}

/// Which way the output must not be pushed further by the integrator, because the actuator
/// downstream is saturated in that direction (conditional integration anti-windup).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Block {
    /// Integrate freely.
    #[default]
    None,
    /// The output is already too high for the actuators: do not integrate upward.
    Increase,
    /// The output is already too low for the actuators: do not integrate downward.
    Decrease,
}

impl Block {
    /// The block for an output `demand` that the actuators could not deliver in full.
    pub fn toward(demand: f64) -> Self {
        if demand > 0.0 {
            Block::Increase
        } else if demand < 0.0 {
            Block::Decrease
        } else {
            Block::None
        }
    }
}

/// One PID loop: `u = kp·e + ki·∫e dt + kd·ė`, where the caller passes the error rate `ė` (so the
/// derivative acts on a measured rate, without a derivative kick). The integral term `ki·∫e` is
/// clamped to `±integral_limit` and is not advanced in a blocked direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    pub gains: PidGains,
    /// Bound on the integral term's contribution to the output (output units).
    pub integral_limit: f64,
    /// The integral term `ki·∫e dt` (output units). Storing the term rather than `∫e` keeps the
    /// output continuous when `ki` changes live.
    integral_term: f64,
}

impl Pid {
    pub fn new(gains: PidGains, integral_limit: f64) -> Self {
        Pid { gains, integral_limit, integral_term: 0.0 }
    }

    /// The integral term's current contribution to the output.
    pub fn integral_term(&self) -> f64 {
        self.integral_term
    }

    pub fn reset(&mut self) {
        self.integral_term = 0.0;
    }

    /// The output for error `error` and error rate `error_rate`, advancing the integral by `dt_s`
    /// unless `block` forbids that direction. A non-finite input leaves the integral unchanged.
    pub fn update(&mut self, error: f64, error_rate: f64, dt_s: f64, block: Block) -> f64 {
        let delta = self.gains.ki * error * dt_s;
        let blocked = match block {
            Block::None => false,
            Block::Increase => delta > 0.0,
            Block::Decrease => delta < 0.0,
        };
        if delta.is_finite() && dt_s > 0.0 && !blocked {
            self.integral_term = (self.integral_term + delta).clamp(-self.integral_limit, self.integral_limit);
        }
        self.gains.kp * error + self.integral_term + self.gains.kd * error_rate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proportional_and_derivative_terms() {
        let mut pid = Pid::new(PidGains::new(2.0, 0.0, 0.5), 1.0);
        assert_eq!(pid.update(1.0, -2.0, 0.01, Block::None), 2.0 - 1.0);
    }

    #[test]
    fn integral_accumulates_and_is_clamped() {
        let mut pid = Pid::new(PidGains::new(0.0, 1.0, 0.0), 0.5);
        for _ in 0..10 {
            pid.update(1.0, 0.0, 0.01, Block::None);
        }
        assert!((pid.integral_term() - 0.1).abs() < 1e-12);
        for _ in 0..1000 {
            pid.update(1.0, 0.0, 0.01, Block::None);
        }
        assert_eq!(pid.integral_term(), 0.5);
    }

    #[test]
    fn blocked_direction_does_not_wind_up_but_unwinds() {
        let mut pid = Pid::new(PidGains::new(0.0, 1.0, 0.0), 10.0);
        for _ in 0..100 {
            pid.update(1.0, 0.0, 0.01, Block::Increase);
        }
        assert_eq!(pid.integral_term(), 0.0);
        pid.update(-1.0, 0.0, 0.01, Block::Increase);
        assert!(pid.integral_term() < 0.0, "unwinding is always allowed");
    }

    #[test]
    fn non_finite_error_leaves_integral_alone() {
        let mut pid = Pid::new(PidGains::new(1.0, 1.0, 0.0), 10.0);
        pid.update(1.0, 0.0, 0.1, Block::None);
        let before = pid.integral_term();
        pid.update(f64::NAN, 0.0, 0.1, Block::None);
        assert_eq!(pid.integral_term(), before);
    }
}

//! PURE cascade autopilot (paper Section 4.1, Figure 4): six PID loops (position x, y, z outside;
//! roll, pitch, yaw inside) and an allocation for any rotor layout. No clocks, sockets, files or
//! global RNG: time comes in as `dt_s`, the estimate and the setpoint as values.
//!
//! - `pid`: the PID loop as a value, with clamped, conditionally integrated integral.
//! - `config`: gains and limits (the airframe's `[autopilot]` table, or a gains file).
//! - `allocation`: effectiveness matrix of the airframe geometry, pseudo-inverse, prioritised
//!   desaturation.
//! - `cascade`: the reference generator, the position and attitude loops, the thrust vector.
//! - `land`: the land detector (PX4's three stages) from the estimate and the throttle.
//! - `rotor_monitor`: rotor-failure detection from ESC speed telemetry against the commands; the
//!   allocation then leaves a failed rotor out (as PX4's control allocator does).

pub mod allocation;
pub mod cascade;
pub mod config;
pub mod land;
pub mod pid;
pub mod rotor_monitor;

pub use allocation::{Airmode, Allocation, Allocator, Demand};
pub use cascade::{
    manual::AltitudeSetpoint, AttitudeSetpoint, Cascade, Diagnostics, FailureMode, Reference, RotorFailureHandling,
};
pub use config::{AutopilotConfig, ConfigError, ConfigViolation, Gains, Limits};
pub use land::{LandDetector, LandInput, LandLimits, LandState};
pub use pid::{Block, Pid, PidGains};
pub use rotor_monitor::{FailureDetection, RotorMonitor};

use crate::math::{quat_from_rpy, yaw_rad, Quat, Vec3};
use crate::physics::sensors::Reading;
use crate::physics::State;

/// What the autopilot knows about the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub t_s: f64,
    /// Position, NED, m.
    pub p_n_m: Vec3,
    /// Velocity, NED, m/s.
    pub v_n_mps: Vec3,
    /// Attitude (body → NED).
    pub q_nb: Quat,
    /// Body rates, rad/s.
    pub w_b_radps: Vec3,
}

impl Estimate {
    /// The true state (ideal estimation).
    pub fn from_state(s: &State) -> Self {
        Estimate { t_s: s.t_s, p_n_m: s.p_n_m, v_n_mps: s.v_n_mps(), q_nb: s.q_nb, w_b_radps: s.w_b_radps }
    }

    /// From one sensor reading: GPS position and velocity, the attitude estimate, the gyro.
    pub fn from_reading(r: &Reading) -> Self {
        Estimate {
            t_s: r.t_s,
            p_n_m: r.gps_p_n_m,
            v_n_mps: r.gps_v_n_mps,
            q_nb: quat_from_rpy(r.rpy_rad.x, r.rpy_rad.y, r.rpy_rad.z),
            w_b_radps: r.gyro_b_radps,
        }
    }

    /// Yaw (heading), rad.
    pub fn yaw_rad(&self) -> f64 {
        yaw_rad(&self.q_nb)
    }

    pub fn is_finite(&self) -> bool {
        use crate::math::all_finite;
        self.t_s.is_finite()
            && all_finite(&self.p_n_m)
            && all_finite(&self.v_n_mps)
            && self.q_nb.coords.iter().all(|c| c.is_finite())
            && all_finite(&self.w_b_radps)
    }
}

/// Yaw: hold a heading or turn at a rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YawSetpoint {
    /// Heading, rad (NED: 0 north, π/2 east).
    Angle(f64),
    /// Yaw rate, rad/s.
    Rate(f64),
}

/// Where to go. Position only: hold/track it; velocity only: track it; both: position with
/// velocity feed-forward; neither: brake and hold where the reference stops. A vector with a
/// non-finite component counts as absent (MAVLink's "ignore this field").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    pub position_n_m: Option<Vec3>,
    pub velocity_n_mps: Option<Vec3>,
    pub yaw: YawSetpoint,
}

impl Setpoint {
    /// Hold `p_n_m` at heading `yaw_rad`.
    pub fn hold(p_n_m: Vec3, yaw_rad: f64) -> Self {
        Setpoint { position_n_m: Some(p_n_m), velocity_n_mps: None, yaw: YawSetpoint::Angle(yaw_rad) }
    }
}

#[cfg(test)]
mod tests;

//! The modes flown from MANUAL_CONTROL (QGC's virtual joystick, MAVSDK's manual control).
//! Position mode, as PX4's POSCTL: deflected sticks command horizontal velocity in the heading
//! frame (up to MPC_XY_VEL_MAX), climb rate and yaw rate (up to MPC_MAN_Y_MAX); released, the
//! vehicle holds where it is. Altitude mode, as PX4's ALTCTL: the roll and pitch sticks set the
//! tilt (up to MPC_MAN_TILT_MAX), the throttle stick the climb rate (centred: the altitude holds),
//! the yaw stick the yaw rate; nothing holds the horizontal position.

use super::{Commander, Now, Target, View};
use crate::autopilot::{AltitudeSetpoint, YawSetpoint};
use crate::link::codec::Sticks as StickInput;
use crate::link::FlightMode;
use crate::math::Vec3;
use crate::vehicle::params::Param;

/// Deflections below this count as centred.
const DEAD_BAND: f64 = 0.05;
/// Sticks older than this, s, count as released.
const STICK_TIMEOUT_S: f64 = 1.0;

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Sticks {
    /// The latest MANUAL_CONTROL and when (sim s) it came.
    pub latest: Option<(f64, StickInput)>,
    /// The sticks are flying the vehicle (a release holds where it is then).
    flying: bool,
}

impl Commander {
    /// The sticks' target: in Altitude mode always, in Position mode while they are deflected;
    /// None otherwise.
    pub(super) fn stick_target(&mut self, now: Now, view: &View) -> Option<Target> {
        match self.mode {
            FlightMode::Position => self.position_sticks(now, view),
            FlightMode::Altitude => Some(self.altitude_sticks(now)),
            _ => None,
        }
    }

    /// The sticks as (forward, right, up, yaw), centred within the dead band; all centred when
    /// none came within STICK_TIMEOUT_S.
    fn stick_deflections(&self, now: Now) -> (f64, f64, f64, f64) {
        let centred = |v: f64| if v.abs() < DEAD_BAND { 0.0 } else { v };
        match self.sticks.latest {
            Some((t, s)) if now.sim_s - t <= STICK_TIMEOUT_S => {
                (centred(s.forward), centred(s.right), centred(s.up), centred(s.yaw))
            }
            _ => (0.0, 0.0, 0.0, 0.0),
        }
    }

    /// A pilot's sticks came within STICK_TIMEOUT_S.
    pub(super) fn sticks_fresh(&self, now: Now) -> bool {
        self.sticks.latest.is_some_and(|(t, _)| now.sim_s - t <= STICK_TIMEOUT_S)
    }

    /// Yaw rate at full yaw stick, rad/s.
    fn stick_yaw_rate_max(&self) -> f64 {
        self.p(Param::MPC_MAN_Y_MAX).to_radians()
    }

    /// Altitude mode: tilt from the sticks, climb rate from the throttle stick, yaw rate; a
    /// landed vehicle idles until the throttle stick asks for a climb.
    fn altitude_sticks(&mut self, now: Now) -> Target {
        let (forward, right, up, yaw) = self.stick_deflections(now);
        if self.landing.landed && up <= 0.0 {
            return Target::Idle;
        }
        let tilt = self.p(Param::MPC_MAN_TILT_MAX).to_radians();
        let climb = if up > 0.0 { up * self.p(Param::MPC_Z_VEL_MAX_UP) } else { up * self.p(Param::MPC_Z_VEL_MAX_DN) };
        Target::Altitude(AltitudeSetpoint {
            climb_mps: climb,
            roll_rad: right * tilt,
            pitch_rad: -forward * tilt,
            yaw_rate_radps: yaw * self.stick_yaw_rate_max(),
        })
    }

    /// Position mode: velocity, climb rate and yaw rate from deflected sticks.
    fn position_sticks(&mut self, now: Now, view: &View) -> Option<Target> {
        let (t, s) = self.sticks.latest?;
        let centred = |v: f64| if v.abs() < DEAD_BAND { 0.0 } else { v };
        let (forward, right, up, yaw) = (centred(s.forward), centred(s.right), centred(s.up), centred(s.yaw));
        let released = [forward, right, up, yaw].iter().all(|v| *v == 0.0);
        if now.sim_s - t > STICK_TIMEOUT_S || released || (self.landing.landed && up <= 0.0) {
            if std::mem::take(&mut self.sticks.flying) {
                self.hold_here(view); // released: hold where it is now
            }
            return None;
        }
        self.sticks.flying = true;
        let (sin, cos) = view.yaw_rad.sin_cos();
        let xy_max = self.p(Param::MPC_XY_VEL_MAX);
        let (f, r) = (forward * xy_max, right * xy_max);
        let vz = if up > 0.0 { -up * self.p(Param::MPC_Z_VEL_MAX_UP) } else { -up * self.p(Param::MPC_Z_VEL_MAX_DN) };
        let v = Vec3::new(cos * f - sin * r, sin * f + cos * r, vz);
        Some(Target::Fly { p_n_m: None, v_n_mps: Some(v), yaw: YawSetpoint::Rate(yaw * self.stick_yaw_rate_max()) })
    }
}

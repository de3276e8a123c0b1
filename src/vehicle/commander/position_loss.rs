//! Loss of the horizontal position estimate (a GPS failure), as PX4's failsafe state machine
//! falls back when a mode can no longer run: Position mode with a pilot on the sticks goes to
//! Altitude mode; every other mode that needs a position (Hold, Mission, Return, Takeoff, Land,
//! Offboard, Follow Me) descends (PX4's Descend: level, at the land speed, holding no position,
//! reported as AUTO.LAND) until it lands. When the position comes back in the air, the mode that
//! was flown starts again from where the vehicle is (PX4 returns to the mode the user chose).
//! Modes that need a position are refused while there is none.

use super::navigation::Nav;
use super::{text, Commander, Now, Reply, Target, View};
use crate::autopilot::AltitudeSetpoint;
use crate::link::FlightMode;
use crate::math::Vec3;
use mavlink::dialects::common::MavSeverity;

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PositionLoss {
    /// The horizontal estimate was lost (and the loss told).
    lost: bool,
    /// Descending without a position: the mode flown before, to go back to.
    descending_from: Option<FlightMode>,
}

/// The mode needs a horizontal position to run.
pub(super) fn needs_position(mode: FlightMode) -> bool {
    !matches!(mode, FlightMode::Altitude)
}

impl Commander {
    /// Every tick while armed: the fallback when the horizontal estimate goes, and back when it
    /// comes again.
    pub(super) fn position_loss_tick(&mut self, now: Now, view: &View, out: &mut Vec<Reply>) {
        let ok = view.estimate.horizontal_ok;
        let was_ok = !self.position_loss.lost;
        if ok == was_ok {
            return;
        }
        self.position_loss.lost = !ok;
        let critical = MavSeverity::MAV_SEVERITY_CRITICAL;
        if !ok {
            out.push(text(critical, "Horizontal position estimate lost"));
            if self.landing.landed || !needs_position(self.mode) {
                return;
            }
            if self.mode == FlightMode::Position && self.sticks_fresh(now) {
                out.push(text(critical, "Failsafe: no position, switching to Altitude"));
                self.failsafe_to(now, FlightMode::Altitude, view, out);
                return;
            }
            out.push(text(critical, "Failsafe: no position, switching to Descend"));
            self.position_loss.descending_from = Some(self.mode);
            self.failsafe.active = true;
            self.switch_to(FlightMode::Land);
            // The descent manoeuvre, for the landed state and the land detector; its target is
            // not flown (`position_loss_target`).
            self.start_descent(view, Vec3::new(view.p_n_m.x, view.p_n_m.y, 0.0));
        } else {
            out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Horizontal position estimate regained"));
            if let Some(mode) = self.position_loss.descending_from.take() {
                if !self.landing.landed && self.mode == FlightMode::Land {
                    out.push(text(
                        MavSeverity::MAV_SEVERITY_INFO,
                        &format!("Failsafe cleared: back to {}", mode.name()),
                    ));
                    self.failsafe_to(now, mode, view, out);
                    self.failsafe.active = false;
                }
            }
        }
    }

    /// While descending without a position: level, at the land speed, no position held.
    pub(super) fn position_loss_target(&mut self, view: &View) -> Option<Target> {
        self.position_loss.descending_from?;
        if self.mode != FlightMode::Land || self.landing.landed || !matches!(self.nav, Nav::Descend { .. }) {
            // Landed, or a client chose another mode: the descent is over.
            self.position_loss.descending_from = None;
            return None;
        }
        let climb_mps = -self.land_speed(self.home_n_m.z - view.p_n_m.z);
        Some(Target::Altitude(AltitudeSetpoint { climb_mps, roll_rad: 0.0, pitch_rad: 0.0, yaw_rate_radps: 0.0 }))
    }

    /// A mode change is refused without a horizontal position when the mode needs one.
    pub(super) fn position_allows(&self, mode: FlightMode, view: &View) -> bool {
        view.estimate.horizontal_ok || !needs_position(mode)
    }

    /// Disarmed: the next flight starts without a fallback.
    pub(super) fn position_loss_reset(&mut self, view: &View) {
        self.position_loss = PositionLoss { lost: !view.estimate.horizontal_ok, descending_from: None };
    }
}

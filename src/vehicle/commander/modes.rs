//! Mode changes: a client's request (with PX4's checks), and what entering a mode starts.

use super::navigation::Nav;
use super::{text, Commander, Now, Reply, View};
use crate::link::codec::CommandResult;
use crate::link::FlightMode;
use crate::math::Vec3;
use mavlink::dialects::common::MavSeverity;

impl Commander {
    /// A mode change from a client: checks, then switches; the result for DO_SET_MODE.
    pub(super) fn request_mode(
        &mut self,
        now: Now,
        mode: FlightMode,
        view: &View,
        out: &mut Vec<Reply>,
    ) -> CommandResult {
        match mode {
            FlightMode::Offboard if !self.offboard_fresh(now) => {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Switching to Offboard denied: no setpoints"));
                CommandResult::TemporarilyRejected
            }
            _ if !self.position_allows(mode, view) => {
                out.push(text(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    &format!("Switching to {} denied: no position", mode.name()),
                ));
                CommandResult::TemporarilyRejected
            }
            FlightMode::Mission if self.mission.items.is_empty() => {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Switching to Mission denied: no mission"));
                CommandResult::Denied
            }
            _ => {
                self.set_mode(now, mode, view, out);
                CommandResult::Accepted
            }
        }
    }

    /// NAV_LAND, NAV_RETURN_TO_LAUNCH, NAV_LOITER_UNLIM: the mode, without checks.
    pub(super) fn command_mode(
        &mut self,
        now: Now,
        mode: FlightMode,
        view: &View,
        out: &mut Vec<Reply>,
    ) -> CommandResult {
        if !self.position_allows(mode, view) {
            out.push(text(
                MavSeverity::MAV_SEVERITY_CRITICAL,
                &format!("Switching to {} denied: no position", mode.name()),
            ));
            return CommandResult::TemporarilyRejected;
        }
        self.set_mode(now, mode, view, out);
        CommandResult::Accepted
    }

    pub(super) fn set_mode(&mut self, now: Now, mode: FlightMode, view: &View, out: &mut Vec<Reply>) {
        if mode == self.mode && self.nav != Nav::None {
            return; // already there: a resend changes nothing
        }
        self.failsafe.active = false; // a client's choice ends a failsafe
        self.switch_to(mode);
        self.enter_mode(now, mode, view, out);
    }

    /// Sets up the manoeuvre of `mode` from the current state.
    pub(super) fn enter_mode(&mut self, now: Now, mode: FlightMode, view: &View, out: &mut Vec<Reply>) {
        if !self.armed {
            self.nav = Nav::None;
            return;
        }
        match mode {
            FlightMode::Hold | FlightMode::Position => self.hold_here(view),
            // The sticks fly (`stick_target`); nothing to hold.
            FlightMode::Altitude => self.nav = Nav::None,
            FlightMode::FollowTarget => self.start_follow(view),
            FlightMode::Takeoff => {
                let goal_z = self.takeoff_z();
                self.start_climb(view, goal_z, view.yaw_rad);
            }
            FlightMode::Land => self.start_descent(view, Vec3::new(view.p_n_m.x, view.p_n_m.y, 0.0)),
            FlightMode::Return => self.start_return(view, out),
            FlightMode::Offboard => self.nav = Nav::Offboard,
            FlightMode::Mission => self.resume_mission(now, view, out),
        }
    }
}

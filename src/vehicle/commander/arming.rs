//! Arming: PX4's pre-arm checks, arm and disarm (with the force magic), and flight termination.

use super::navigation::Nav;
use super::{text, Commander, Event, Now, View};
use crate::link::codec::CommandResult;
use crate::link::FlightMode;
use mavlink::dialects::common::MavSeverity;

impl Commander {
    /// The pre-arm checks PX4 would run here; Err names the failed one.
    pub fn prearm(&self, view: &View) -> Result<(), String> {
        if !view.healthy {
            return Err("state estimate not finite".into());
        }
        // PX4's "ekf2 missing data" and "horizontal position estimate not valid".
        let e = view.estimate;
        if !(e.attitude_ok && e.vertical_ok) {
            return Err("attitude and height estimate not valid".into());
        }
        if !e.horizontal_ok {
            return Err("horizontal position estimate not valid".into());
        }
        if self.terminated {
            return Err("flight terminated".into());
        }
        if !view.on_ground {
            return Err("not landed".into());
        }
        if !view.battery.monitor_ok {
            return Err("battery unhealthy".into());
        }
        self.fence_prearm(view)
    }

    /// Arming; a refusal by the pre-arm checks is TEMPORARILY_REJECTED, as PX4 answers.
    pub(super) fn arm(&mut self, now: Now, view: &View, force: bool, out: &mut Vec<super::Reply>) -> CommandResult {
        if self.armed {
            return CommandResult::Accepted;
        }
        if !force {
            if let Err(why) = self.prearm(view) {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, &format!("Arming denied: {why}")));
                return CommandResult::TemporarilyRejected;
            }
            if self.mode == FlightMode::Mission && self.mission.items.is_empty() {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Arming denied: no valid mission"));
                return CommandResult::TemporarilyRejected;
            }
            if self.mode == FlightMode::Offboard && !self.offboard_fresh(now) {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Arming denied: no offboard signal"));
                return CommandResult::TemporarilyRejected;
            }
        }
        self.armed = true;
        self.terminated = false;
        self.events.push(Event::Armed);
        self.landing_armed(now);
        out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Armed by external command"));
        // Entering the current mode again starts what it means when armed (takeoff, mission).
        self.enter_mode(now, self.mode, view, out);
        CommandResult::Accepted
    }

    pub(super) fn disarm(&mut self, view: &View, force: bool, out: &mut Vec<super::Reply>) -> CommandResult {
        if !self.armed {
            return CommandResult::Accepted;
        }
        if !force && !view.on_ground {
            out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Disarming denied: not landed"));
            return CommandResult::Denied;
        }
        self.disarm_now(out, "Disarmed by external command");
        CommandResult::Accepted
    }

    pub(super) fn disarm_now(&mut self, out: &mut Vec<super::Reply>, why: &str) {
        self.armed = false;
        self.nav = Nav::None;
        self.failsafe.active = false;
        self.events.push(Event::Disarmed);
        out.push(text(MavSeverity::MAV_SEVERITY_INFO, why));
    }

    /// Flight termination: rotors off at once, and no arming without force until then. `reason`
    /// (if any) is told to the clients after "Flight termination active" — the runner terminates
    /// when the physics diverges.
    pub fn terminate(&mut self, reason: Option<&str>, out: &mut Vec<super::Reply>) {
        self.terminated = true;
        if self.armed {
            self.events.push(Event::Disarmed);
        }
        self.armed = false;
        self.nav = Nav::None;
        self.events.push(Event::Terminated);
        out.push(text(MavSeverity::MAV_SEVERITY_EMERGENCY, "Flight termination active"));
        if let Some(reason) = reason {
            out.push(text(MavSeverity::MAV_SEVERITY_EMERGENCY, reason));
        }
    }
}

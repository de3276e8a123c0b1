//! Failure injection as PX4's commander answers it (MAV_CMD_INJECT_FAILURE): only while
//! SYS_FAILURE_EN is 1 (else DENIED, and a critical STATUSTEXT); a unit or type the simulator does
//! not model is UNSUPPORTED. An accepted failure leaves as [`Event::FailureInjected`] for the
//! simulation: nothing in the commander or the autopilot learns of it (they must find out from
//! what they sense, as on the real vehicle).

use super::{text, Commander, Event};
use crate::link::codec::CommandResult;
use crate::physics::MAX_ROTORS;
use crate::simulation::Failure;
use crate::vehicle::params::Param;
use mavlink::dialects::common::MavSeverity;

impl Commander {
    pub(super) fn inject_failure(&mut self, failure: Option<Failure>, out: &mut Vec<super::Reply>) -> CommandResult {
        if self.p(Param::SYS_FAILURE_EN) as i32 != 1 {
            out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Failure injection disabled"));
            return CommandResult::Denied;
        }
        // PX4 accepts any motor up to its ESC count; a motor the airframe lacks fails nothing.
        match failure.filter(|f| f.check(MAX_ROTORS).is_ok()) {
            Some(failure) => {
                self.events.push(Event::FailureInjected(failure));
                CommandResult::Accepted
            }
            None => CommandResult::Unsupported,
        }
    }
}

//! Failsafes: offboard setpoints that stop (COM_OF_LOSS_T, then COM_OBL_RC_ACT) and a ground
//! station that falls silent (COM_DL_LOSS_T, then NAV_DLL_ACT; off by default, as in PX4).

use super::{text, Commander, Now, Reply, View};
use crate::link::FlightMode;
use crate::vehicle::params::Param;
use mavlink::dialects::common::MavSeverity;

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Failsafe {
    /// The last ground-station heartbeat (sim s).
    gcs_seen_s: Option<f64>,
    /// The data-link loss has fired (until a heartbeat comes again).
    gcs_lost: bool,
    /// A failsafe chose the mode (until a client chooses one or the vehicle disarms):
    /// HEARTBEAT's system_status is CRITICAL meanwhile, as PX4's.
    pub active: bool,
}

impl Commander {
    /// A ground station's HEARTBEAT.
    pub(super) fn gcs_heartbeat(&mut self, now: Now, out: &mut Vec<Reply>) {
        if self.failsafe.gcs_lost {
            self.failsafe.gcs_lost = false;
            out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Data link regained"));
        }
        self.failsafe.gcs_seen_s = Some(now.sim_s);
    }

    pub(super) fn failsafes(&mut self, now: Now, view: &View, out: &mut Vec<Reply>) {
        if self.mode == FlightMode::Offboard && !self.offboard_fresh(now) {
            let mode = match self.params.int(Param::COM_OBL_RC_ACT) {
                3 => FlightMode::Return,
                4 => FlightMode::Land,
                _ => FlightMode::Hold,
            };
            out.push(text(
                MavSeverity::MAV_SEVERITY_CRITICAL,
                &format!("Offboard signal lost: switching to {}", mode.name()),
            ));
            self.failsafe_to(now, mode, view, out);
        }
        let Some(seen) = self.failsafe.gcs_seen_s else { return };
        if !self.failsafe.gcs_lost && now.sim_s - seen > self.p(Param::COM_DL_LOSS_T) {
            self.failsafe.gcs_lost = true;
            out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Data link lost"));
            let action = self.params.int(Param::NAV_DLL_ACT);
            if !self.landing.landed && action > 0 {
                let mode = match action {
                    2 => FlightMode::Return,
                    3 => FlightMode::Land,
                    _ => FlightMode::Hold,
                };
                out.push(text(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    &format!("Failsafe: data link lost, {}", mode.name()),
                ));
                self.failsafe_to(now, mode, view, out);
            }
        }
    }

    /// A failsafe's mode, entered at once (no checks: it is the way out).
    pub(super) fn failsafe_to(&mut self, now: Now, mode: FlightMode, view: &View, out: &mut Vec<Reply>) {
        self.failsafe.active = true;
        self.switch_to(mode);
        self.enter_mode(now, mode, view, out);
    }

    /// A failsafe flies the vehicle (HEARTBEAT's system_status CRITICAL).
    pub fn failsafe_active(&self) -> bool {
        self.armed && self.failsafe.active
    }
}

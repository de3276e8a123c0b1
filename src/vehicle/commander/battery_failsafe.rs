//! The battery failsafe, as PX4's battery library and commander failsafe do it: the warning level
//! from the charge left (below BAT_LOW_THR low, BAT_CRIT_THR critical, BAT_EMERGEN_THR
//! emergency), which only gets worse while armed; low warns ("return advised"); critical and
//! emergency act by COM_LOW_BAT_ACT (0 warning, 1 Return, 2 Land, 3 Return at critical and Land
//! at emergency). A level already reached when the vehicle armed only warns. A battery monitor
//! that fails warns.

use super::{text, Commander, Now, Reply, View};
use crate::link::FlightMode;
use crate::vehicle::params::Param;
use mavlink::dialects::common::MavSeverity;

/// PX4's battery warning (BATTERY_STATUS charge_state: OK, LOW, CRITICAL, EMERGENCY).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord)]
pub enum BatteryWarning {
    #[default]
    None,
    Low,
    Critical,
    Emergency,
}

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct BatteryFailsafe {
    warning: BatteryWarning,
    /// The level when the vehicle armed (no action for it, only the warning).
    at_arming: BatteryWarning,
    was_armed: bool,
    /// The monitor's failure was told.
    unhealthy_told: bool,
}

impl Commander {
    /// The warning level of `remaining` (0..1) by the thresholds.
    fn battery_level(&self, remaining: f64) -> BatteryWarning {
        if remaining < self.p(Param::BAT_EMERGEN_THR) {
            BatteryWarning::Emergency
        } else if remaining < self.p(Param::BAT_CRIT_THR) {
            BatteryWarning::Critical
        } else if remaining < self.p(Param::BAT_LOW_THR) {
            BatteryWarning::Low
        } else {
            BatteryWarning::None
        }
    }

    /// The battery warning now (BATTERY_STATUS charge_state).
    pub fn battery_warning(&self) -> BatteryWarning {
        self.battery_failsafe.warning
    }

    /// Every tick: the warning level, and the failsafe when it gets worse in flight.
    pub(super) fn battery_failsafe_tick(&mut self, now: Now, view: &View, out: &mut Vec<Reply>) {
        let level = self.battery_level(view.battery.remaining);
        let fs = &mut self.battery_failsafe;
        if !view.battery.monitor_ok {
            if self.armed && !fs.unhealthy_told {
                fs.unhealthy_told = true;
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Battery unhealthy"));
            }
            return;
        }
        fs.unhealthy_told = false;
        if !self.armed {
            fs.warning = level;
            fs.was_armed = false;
            return;
        }
        if !fs.was_armed {
            fs.was_armed = true;
            fs.at_arming = fs.warning.max(level);
        }
        if level <= fs.warning {
            return; // only worse while armed (PX4's battery library)
        }
        fs.warning = level;
        let action = if level > fs.at_arming { self.params.int(Param::COM_LOW_BAT_ACT) } else { 0 };
        let mode = match (level, action) {
            (BatteryWarning::Critical, 1 | 3) | (BatteryWarning::Emergency, 1) => Some(FlightMode::Return),
            (BatteryWarning::Critical, 2) | (BatteryWarning::Emergency, 2 | 3) => Some(FlightMode::Land),
            _ => None,
        };
        let (severity, cause) = match level {
            BatteryWarning::Low => (MavSeverity::MAV_SEVERITY_WARNING, "Low battery level"),
            BatteryWarning::Critical => (MavSeverity::MAV_SEVERITY_CRITICAL, "Critical battery level"),
            _ => (MavSeverity::MAV_SEVERITY_EMERGENCY, "Emergency battery level"),
        };
        match mode {
            Some(mode) if !self.landing.landed => {
                out.push(text(severity, &format!("{cause}: switching to {}", mode.name())));
                if mode != self.mode {
                    self.failsafe_to(now, mode, view, out);
                }
            }
            _ => {
                let advice = match level {
                    BatteryWarning::Low => "return advised",
                    BatteryWarning::Critical => "land now",
                    _ => "land immediately",
                };
                out.push(text(severity, &format!("{cause}, {advice}")));
            }
        }
    }
}

//! Landing and takeoff detection by PX4's three-stage land detector (`autopilot::land`: low
//! throttle, no movement, a commanded descent; then the throttle at the bottom of its range and no
//! rotation; then landed), in every mode — auto, offboard, the sticks, attitude setpoints — from
//! what the autopilot knows (velocity, rates, its own throttle), never from the physics' contact.
//! Then auto-disarm (COM_DISARM_LAND after a landing, COM_DISARM_PRFLT when armed but never
//! flown) and the landed state EXTENDED_SYS_STATE reports.

use super::navigation::{Nav, LANDED_HOLD_MARGIN_M};
use super::{text, Commander, Event, Now, Reply, Target, View};
use crate::autopilot::{LandDetector, LandInput, LandLimits, LandState};
use crate::link::FlightMode;
use crate::vehicle::params::Param;
use mavlink::dialects::common::{MavLandedState, MavSeverity};

/// A commanded vertical speed above this counts as a descent, m/s.
const DESCENT_MPS: f64 = 0.1;
/// A position setpoint this far below the vehicle counts as a descent, m.
const DESCENT_BELOW_M: f64 = 0.1;

#[derive(Debug, Clone)]
pub(super) struct Landing {
    /// The land detector says landed.
    pub landed: bool,
    /// The detector's stage in the last tick.
    pub stage: LandState,
    detector: LandDetector,
    /// Left the ground since arming.
    took_off: bool,
    armed_at_s: f64,
    /// Landed since (sim s).
    landed_since_s: f64,
}

impl Default for Landing {
    fn default() -> Self {
        Landing {
            landed: true,
            stage: LandState::Landed,
            detector: LandDetector::new(LandLimits::default()),
            took_off: false,
            armed_at_s: 0.0,
            landed_since_s: 0.0,
        }
    }
}

impl Commander {
    /// Arming starts a new flight (on the ground: the pre-arm checks saw to it).
    pub(super) fn landing_armed(&mut self, now: Now) {
        self.landing.detector = LandDetector::new(self.land_limits());
        self.landing.landed = true;
        self.landing.stage = LandState::Landed;
        self.landing.took_off = false;
        self.landing.armed_at_s = now.sim_s;
        self.landing.landed_since_s = now.sim_s;
    }

    /// The detector's thresholds, from LNDMC_*.
    fn land_limits(&self) -> LandLimits {
        LandLimits {
            trigger_s: self.p(Param::LNDMC_TRIG_TIME),
            z_vel_max_mps: self.p(Param::LNDMC_Z_VEL_MAX),
            xy_vel_max_mps: self.p(Param::LNDMC_XY_VEL_MAX),
            rot_max_radps: self.p(Param::LNDMC_ROT_MAX).to_radians(),
        }
    }

    /// (the vertical speed is controlled, a descent is commanded), from the last target.
    fn descent_commanded(&self, view: &View) -> (bool, bool) {
        if matches!(self.nav, Nav::Descend { .. }) {
            // A landing: the descent goes on through its ground-contact stage (level, lowest
            // throttle), whatever the target of that stage.
            return (true, true);
        }
        match self.last_target {
            Target::Off | Target::Idle => (true, true),
            Target::Fly { p_n_m, v_n_mps, .. } => {
                let by_velocity = v_n_mps.is_some_and(|v| v.z > DESCENT_MPS);
                let by_position = p_n_m.is_some_and(|p| p.z > view.p_n_m.z + DESCENT_BELOW_M);
                (true, by_velocity || by_position)
            }
            Target::Altitude(sp) => (true, sp.climb_mps < -DESCENT_MPS),
            Target::Attitude { .. } => (false, false),
        }
    }

    pub(super) fn landing_detection(&mut self, now: Now, dt_s: f64, view: &View, out: &mut Vec<Reply>) {
        let sim_s = now.sim_s;
        let (climb_rate_controlled, descending) = self.descent_commanded(view);
        let min_throttle = if climb_rate_controlled { view.throttle.min } else { self.p(Param::MPC_MANTHR_MIN) };
        let input = LandInput {
            armed: self.armed,
            v_n_mps: view.v_n_mps,
            w_b_radps: view.w_b_radps,
            throttle: view.throttle.now,
            hover_throttle: view.throttle.hover,
            min_throttle,
            climb_rate_controlled,
            descending,
        };
        self.landing.detector.limits = self.land_limits();
        self.landing.stage = self.landing.detector.update(&input, dt_s);
        let landed = self.landing.stage == LandState::Landed;
        if landed && !self.landing.landed {
            self.landing.landed = true;
            self.landing.landed_since_s = sim_s;
            self.events.push(Event::Landed);
            out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Landing detected"));
            if matches!(self.nav, Nav::Descend { .. }) {
                if self.mode == FlightMode::Mission {
                    self.mission_landed(out);
                }
                self.nav = Nav::None;
            }
        } else if !landed && self.landing.landed {
            self.landing.landed = false;
            if !self.landing.took_off {
                self.landing.took_off = true;
                self.events.push(Event::TookOff);
                out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Takeoff detected"));
            }
        }
        if self.landing.landed {
            let (limit, why) = if self.landing.took_off {
                (self.p(Param::COM_DISARM_LAND), "Disarmed after landing")
            } else {
                (self.p(Param::COM_DISARM_PRFLT), "Disarmed: no takeoff")
            };
            let start = if self.landing.took_off {
                self.landing.landed_since_s
            } else {
                self.landing.armed_at_s.max(self.landing.landed_since_s)
            };
            if limit > 0.0 && self.target_is_idle(view) && sim_s - start >= limit {
                self.disarm_now(out, why);
                if matches!(self.mode, FlightMode::Land | FlightMode::Return) {
                    self.switch_to(FlightMode::Hold);
                }
            }
        }
    }

    /// True when the current manoeuvre would leave the vehicle idling on the ground.
    fn target_is_idle(&self, view: &View) -> bool {
        match self.nav {
            Nav::None => true,
            Nav::Hold { approach, .. } => approach.goal_n_m.z >= view.p_n_m.z - LANDED_HOLD_MARGIN_M,
            Nav::Offboard => self.offboard_keeps_it_down(view),
            _ => false,
        }
    }

    /// MAV_LANDED_STATE for EXTENDED_SYS_STATE.
    pub fn landed_state(&self) -> MavLandedState {
        if !self.armed || self.landing.landed {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if matches!(self.nav, Nav::Climb { .. }) && self.mode == FlightMode::Takeoff {
            MavLandedState::MAV_LANDED_STATE_TAKEOFF
        } else if matches!(self.nav, Nav::Descend { .. }) {
            MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        }
    }

    /// The land detector says landed.
    pub fn landed(&self) -> bool {
        self.landing.landed
    }
}

//! Offboard: setpoints streamed by a companion computer or a script (the codec has checked their
//! mask and values) — positions and velocities turned into the local frame and limited to the
//! vehicle's speeds, or an attitude and a collective thrust — flown while they keep coming
//! (COM_OF_LOSS_T). The latest setpoint's kind is what is flown, as PX4's offboard control mode
//! follows the last setpoint message.

use super::{text, Commander, Now, Reply, Target, View};
use crate::autopilot::YawSetpoint;
use crate::link::codec::{AttitudeSetpointIn, OffboardSetpoint, PositionTargetOut};
use crate::math::Vec3;
use crate::vehicle::params::Param;
use mavlink::dialects::common::MavSeverity;

/// A position setpoint this far below the ground, m, is refused.
const UNDERGROUND_M: f64 = 1.0;

/// What the latest setpoint asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Wanted {
    /// Position and/or velocity in the local frame, and a yaw.
    Position { p_n_m: Option<Vec3>, v_n_mps: Option<Vec3>, yaw: Option<YawSetpoint>, type_mask: u16 },
    /// An attitude and a collective thrust.
    Attitude(AttitudeSetpointIn),
}

/// The latest setpoint and when it came.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Setpoint {
    received_s: f64,
    wanted: Wanted,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Offboard {
    latest: Option<Setpoint>,
    /// When the last "setpoint rejected" text went out (at most one a second).
    rejection_text_s: f64,
}

impl Default for Offboard {
    fn default() -> Self {
        Offboard { latest: None, rejection_text_s: f64::NEG_INFINITY }
    }
}

impl Commander {
    /// A setpoint arrived within COM_OF_LOSS_T.
    pub(super) fn offboard_fresh(&self, now: Now) -> bool {
        self.offboard.latest.is_some_and(|o| now.sim_s - o.received_s <= self.p(Param::COM_OF_LOSS_T).max(0.0))
    }

    /// SET_POSITION_TARGET_LOCAL_NED, as the codec read it.
    pub(super) fn offboard_setpoint(
        &mut self,
        now: Now,
        setpoint: Result<OffboardSetpoint, String>,
        view: &View,
        out: &mut Vec<Reply>,
    ) {
        let local = setpoint.and_then(|sp| {
            let (p, v) = sp.local(view.p_n_m, view.yaw_rad);
            match p {
                Some(p) if p.z > UNDERGROUND_M => Err(format!("position z = {:.1} m is underground", p.z)),
                _ => Ok((sp, p, v)),
            }
        });
        match local {
            Ok((sp, p_n_m, v_n_mps)) => {
                let v_n_mps = v_n_mps.map(|v| self.clamp_velocity(v));
                let wanted = Wanted::Position { p_n_m, v_n_mps, yaw: sp.yaw, type_mask: sp.type_mask };
                self.offboard.latest = Some(Setpoint { received_s: now.sim_s, wanted });
            }
            Err(why) => self.offboard_rejected(now, &why, out),
        }
    }

    /// SET_ATTITUDE_TARGET, as the codec read it.
    pub(super) fn offboard_attitude(
        &mut self,
        now: Now,
        setpoint: Result<AttitudeSetpointIn, String>,
        out: &mut Vec<Reply>,
    ) {
        match setpoint {
            Ok(sp) => self.offboard.latest = Some(Setpoint { received_s: now.sim_s, wanted: Wanted::Attitude(sp) }),
            Err(why) => self.offboard_rejected(now, &why, out),
        }
    }

    /// At most one STATUSTEXT per second: a flood of bad setpoints must not become a flood.
    fn offboard_rejected(&mut self, now: Now, why: &str, out: &mut Vec<Reply>) {
        if now.sim_s - self.offboard.rejection_text_s >= 1.0 {
            self.offboard.rejection_text_s = now.sim_s;
            out.push(text(MavSeverity::MAV_SEVERITY_WARNING, &format!("Offboard setpoint rejected: {why}")));
        }
    }

    /// A velocity within MPC_XY_VEL_MAX and the climb and descent limits.
    fn clamp_velocity(&self, v: Vec3) -> Vec3 {
        let xy_max = self.p(Param::MPC_XY_VEL_MAX);
        let n = v.x.hypot(v.y);
        let s = if n > xy_max { xy_max / n } else { 1.0 };
        Vec3::new(v.x * s, v.y * s, v.z.clamp(-self.p(Param::MPC_Z_VEL_MAX_UP), self.p(Param::MPC_Z_VEL_MAX_DN)))
    }

    /// True when the latest setpoint would leave a landed vehicle on the ground: nothing above
    /// it and no climb asked, or a thrust below the one that hovers.
    pub(super) fn offboard_keeps_it_down(&self, view: &View) -> bool {
        self.offboard.latest.is_none_or(|o| match o.wanted {
            Wanted::Position { p_n_m, v_n_mps, .. } => {
                p_n_m.is_none_or(|p| p.z > view.p_n_m.z - 0.05) && v_n_mps.is_none_or(|v| v.z >= 0.0)
            }
            Wanted::Attitude(sp) => sp.thrust < view.throttle.hover,
        })
    }

    pub(super) fn offboard_target(&self, view: &View) -> Target {
        let Some(o) = self.offboard.latest else { return Target::Idle };
        if self.landing.landed && self.offboard_keeps_it_down(view) {
            return Target::Idle;
        }
        match o.wanted {
            Wanted::Position { p_n_m, v_n_mps, yaw, .. } => {
                Target::Fly { p_n_m, v_n_mps, yaw: yaw.unwrap_or(YawSetpoint::Angle(view.yaw_rad)) }
            }
            Wanted::Attitude(sp) => Target::Attitude {
                roll_rad: sp.roll_rad,
                pitch_rad: sp.pitch_rad,
                yaw_rad: sp.yaw_rad,
                throttle: sp.thrust,
            },
        }
    }

    pub(super) fn offboard_target_out(&self) -> Option<PositionTargetOut> {
        self.offboard.latest.and_then(|o| {
            let Wanted::Position { p_n_m, v_n_mps, yaw, type_mask } = o.wanted else { return None };
            let (yaw, rate) = match yaw {
                Some(YawSetpoint::Angle(a)) => (a, f64::NAN),
                Some(YawSetpoint::Rate(r)) => (f64::NAN, r),
                None => (f64::NAN, f64::NAN),
            };
            Some(PositionTargetOut {
                type_mask,
                p_n_m: p_n_m.unwrap_or(Vec3::repeat(f64::NAN)),
                goal_n_m: p_n_m.unwrap_or(Vec3::repeat(f64::NAN)),
                v_n_mps: v_n_mps.unwrap_or(Vec3::repeat(f64::NAN)),
                yaw_rad: yaw,
                yaw_rate_radps: rate,
            })
        })
    }
}

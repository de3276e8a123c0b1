//! Flying the stored mission: item by item, with the implicit takeoff PX4 adds on the ground,
//! acceptance radii, holds and delays, DO_JUMP repeats, a return or a landing at the end; the
//! mission protocol's messages handed to the store; MISSION_CURRENT and MISSION_ITEM_REACHED.

use super::navigation::{Approach, Nav, TAKEOFF_DONE_M};
use super::{text, Commander, Now, Reply, View};
use crate::link::codec::telemetry::stream_payload;
use crate::link::codec::{id, mission, CommandResult, MissionCommand, MissionItem, MissionMessage, MissionResult};
use crate::link::codec::{MissionType, Snapshot};
use crate::link::wire::Payload;
use crate::link::FlightMode;
use crate::math::{wrap_pi, Vec3};
use crate::vehicle::mission::Change;
use crate::vehicle::params::Param;
use crate::vehicle::reply::Client;
use mavlink::dialects::common::{MavSeverity, MissionState};

/// Most DO_JUMP items resolved in one go (a jump onto a jump must not loop for ever).
const MAX_CHAINED_JUMPS: usize = 1000;
/// Smallest acceptance radius of the point above a landing, m.
const LAND_ACCEPT_MIN_M: f64 = 0.5;

/// Where the mission is.
#[derive(Debug, Clone, Default)]
pub(super) struct MissionRun {
    /// Index of the item being flown.
    current: usize,
    /// End of a hold or delay at the current item (sim s), once reached.
    hold_until_s: Option<f64>,
    reached_sent: bool,
    finished: bool,
    /// Repeats left per DO_JUMP item (index = item index; u16::MAX = not started).
    jump_counts: Vec<u16>,
}

impl MissionRun {
    /// Flying item `seq` from its start (the jump counts carry on).
    fn restart_at(&mut self, seq: usize) {
        self.current = seq;
        self.hold_until_s = None;
        self.reached_sent = false;
        self.finished = false;
    }
}

impl Commander {
    /// A mission-protocol message: the store answers it; a replaced mission restarts the run.
    pub(super) fn mission_message(
        &mut self,
        now: Now,
        from: Client,
        message: MissionMessage,
        view: &View,
        out: &mut Vec<Reply>,
    ) {
        let change = match message {
            MissionMessage::Count { count, mission_type, .. } => {
                self.mission.on_count(from, count, mission_type, now.link_s, out)
            }
            MissionMessage::Item(item) => self.mission.on_item(from, item, now.link_s, out),
            MissionMessage::Request { seq, mission_type } => {
                self.mission.on_request(from, seq, mission_type, out);
                Change::None
            }
            MissionMessage::RequestList { mission_type } => {
                self.mission.on_request_list(from, mission_type, out);
                Change::None
            }
            MissionMessage::Ack { .. } => Change::None,
            MissionMessage::ClearAll { mission_type }
                if self.mission.plan(mission_type).is_some() || mission_type == MissionType::All =>
            {
                self.mission.clear(from, mission_type, out)
            }
            MissionMessage::ClearAll { mission_type } => {
                let to = (from.sysid, from.compid);
                out.push(Reply::to(from, mission::mission_ack(MissionResult::Accepted, mission_type, 0, to)));
                Change::None
            }
            MissionMessage::SetCurrent { seq } => {
                if self.set_mission_current(seq) {
                    out.push(Reply::all(self.mission_current_payload()));
                }
                Change::None
            }
        };
        if change == Change::Replaced {
            self.mission_changed(view);
        }
    }

    /// MISSION_START: Mission mode from item `first_item` (or where it was).
    pub(super) fn mission_start(
        &mut self,
        now: Now,
        first_item: Option<u16>,
        view: &View,
        out: &mut Vec<Reply>,
    ) -> CommandResult {
        if self.mission.items.is_empty() {
            out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Mission start denied: no mission"));
            return CommandResult::Denied;
        }
        if let Some(seq) = first_item {
            self.set_mission_current(seq);
        }
        self.request_mode(now, FlightMode::Mission, view, out)
    }

    fn mission_changed(&mut self, view: &View) {
        self.mission_run.restart_at(0);
        if self.mode == FlightMode::Mission && self.armed {
            // PX4 keeps flying the old plan's position; the new one starts on the next mode entry.
            self.hold_here(view);
            self.switch_to(FlightMode::Hold);
        }
    }

    pub(super) fn set_mission_current(&mut self, seq: u16) -> bool {
        if usize::from(seq) >= self.mission.items.len() {
            return false;
        }
        self.mission_run.restart_at(seq.into());
        true
    }

    /// Entering Mission mode: on from the current item (from the start after a finished run).
    pub(super) fn resume_mission(&mut self, now: Now, view: &View, out: &mut Vec<Reply>) {
        if self.mission_run.finished || self.mission_run.current >= self.mission.items.len() {
            self.mission_run.restart_at(0);
        }
        self.mission_run.jump_counts.clear();
        self.start_mission_item(now, view, out);
    }

    /// A climb of the mission is its takeoff (the item, or the implicit one), not a return's leg.
    pub(super) fn mission_taking_off(&self) -> bool {
        self.mode == FlightMode::Mission
            && !matches!(self.current_item().map(|i| i.command()), Some(MissionCommand::ReturnToLaunch))
    }

    fn current_item(&self) -> Option<MissionItem> {
        self.mission.items.get(self.mission_run.current).copied()
    }

    /// The local-frame position of an item (the current position for the parts it leaves out).
    pub(super) fn item_position(&self, item: &MissionItem, here: Vec3) -> Vec3 {
        let position = item.position();
        let mut p = here;
        if let Some(horizontal) = position.horizontal {
            (p.x, p.y) = self.local_ne(horizontal);
        }
        if let Some(altitude) = position.altitude {
            p.z = self.local_z(altitude);
        }
        p
    }

    fn start_mission_item(&mut self, now: Now, view: &View, out: &mut Vec<Reply>) {
        let here = view.p_n_m;
        let Some(item) = self.current_item() else {
            self.finish_mission(view, out);
            return;
        };
        self.mission_run.hold_until_s = None;
        self.mission_run.reached_sent = false;
        let command = item.command();
        // On the ground, a mission starts with a climb (first item a takeoff, or MIS_TAKEOFF_ALT).
        if self.landing.landed && command != MissionCommand::Takeoff {
            self.start_climb(view, self.takeoff_z(), view.yaw_rad);
            return;
        }
        match command {
            MissionCommand::Takeoff => {
                let goal_z = match item.position().altitude {
                    Some(_) => self.item_position(&item, here).z,
                    None => self.takeoff_z(),
                };
                self.start_climb(view, goal_z.min(here.z), view.yaw_rad);
            }
            MissionCommand::Waypoint { yaw_deg, .. }
            | MissionCommand::LoiterUnlimited { yaw_deg }
            | MissionCommand::LoiterTime { yaw_deg, .. } => {
                let goal = self.item_position(&item, here);
                let yaw = yaw_deg.map_or(view.yaw_rad, |y| wrap_pi(y.to_radians()));
                let start = match self.nav {
                    Nav::Hold { approach, .. } | Nav::Climb { approach, .. } => approach.carrot_n_m,
                    _ => here,
                };
                self.nav = Nav::Hold { approach: Approach::new(start, goal, self.cruise()), yaw_rad: yaw };
            }
            MissionCommand::Land { .. } => {
                // First above the point, at the current altitude; the descent starts on arrival.
                let goal = self.item_position(&item, here);
                let above = Vec3::new(goal.x, goal.y, here.z);
                self.nav = Nav::Hold { approach: Approach::new(here, above, self.cruise()), yaw_rad: view.yaw_rad };
            }
            MissionCommand::ReturnToLaunch => self.start_return(view, out),
            MissionCommand::Delay { seconds } => self.mission_run.hold_until_s = Some(now.sim_s + seconds),
            MissionCommand::ChangeSpeed { speed_mps: Some(speed) } => {
                self.cruise_mps = Some(speed.min(self.p(Param::MPC_XY_VEL_MAX)));
            }
            MissionCommand::SetActuators { values } => {
                self.set_actuators(values);
            }
            MissionCommand::ArmDisarm { arm: false, force } => {
                // A disarm item disarms on the ground (or forced); an arm item finds it armed.
                if force || self.landing.landed {
                    self.disarm_now(out, "Disarmed by the mission");
                }
            }
            MissionCommand::ArmDisarm { arm: true, .. }
            | MissionCommand::ChangeSpeed { speed_mps: None }
            | MissionCommand::Jump { .. }
            | MissionCommand::ConditionYaw
            | MissionCommand::Unsupported(_) => {}
        }
        out.push(Reply::all(self.mission_current_payload()));
    }

    fn finish_mission(&mut self, view: &View, out: &mut Vec<Reply>) {
        self.mission_run.finished = true;
        out.push(Reply::all(self.mission_current_payload()));
        out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Mission finished, loitering"));
        if self.armed && !self.landing.landed {
            let at = match self.nav {
                Nav::Hold { approach, .. } => approach.goal_n_m,
                _ => view.p_n_m,
            };
            self.hold_at(at, view.yaw_rad);
        }
        self.switch_to(FlightMode::Hold);
        if self.nav == Nav::None && self.armed {
            self.hold_here(view);
        }
    }

    fn reached(&mut self, out: &mut Vec<Reply>) {
        out.push(Reply::all(mission::mission_item_reached(self.mission_run.current as u16)));
    }

    fn next_mission_item(&mut self, now: Now, view: &View, out: &mut Vec<Reply>) {
        if !self.mission_run.reached_sent {
            self.reached(out);
        }
        self.mission_run.current += 1;
        // DO_JUMP items are resolved here: jump (to the target, so many times) or fall through.
        let items = self.mission.items.len();
        let run = &mut self.mission_run;
        for _ in 0..=MAX_CHAINED_JUMPS {
            let Some(MissionCommand::Jump { target, repeats }) =
                self.mission.items.get(run.current).map(|i| i.command())
            else {
                break;
            };
            if run.jump_counts.len() < items {
                run.jump_counts.resize(items, u16::MAX);
            }
            let left = &mut run.jump_counts[run.current];
            if *left == u16::MAX {
                *left = repeats;
            }
            if *left > 0 && target < items {
                *left -= 1;
                run.current = target;
            } else {
                run.current += 1;
            }
        }
        self.start_mission_item(now, view, out);
    }

    pub(super) fn mission_tick(&mut self, now: Now, view: &View, out: &mut Vec<Reply>) {
        if self.mission_run.finished {
            return;
        }
        let Some(item) = self.current_item() else {
            self.finish_mission(view, out);
            return;
        };
        let command = item.command();
        let here = view.p_n_m;
        let climbs = matches!(command, MissionCommand::Takeoff | MissionCommand::ReturnToLaunch);
        // The implicit takeoff before a mission that does not start with one.
        if let Nav::Climb { approach, .. } = self.nav {
            if !climbs && (here - approach.goal_n_m).norm() < TAKEOFF_DONE_M {
                self.start_mission_item(now, view, out);
                return;
            }
            if !climbs {
                return;
            }
        }
        let nav_acc_rad = self.p(Param::NAV_ACC_RAD);
        let at_goal = |nav: Nav, radius_m: f64| matches!(nav, Nav::Hold { approach, .. } if approach.arrived() && (here - approach.goal_n_m).norm() <= radius_m);
        let (reached, hold_s) = match command {
            MissionCommand::Takeoff => {
                let done = matches!(self.nav, Nav::Climb { approach, .. } if (here.z - approach.goal_n_m.z).abs() < TAKEOFF_DONE_M);
                (done, 0.0)
            }
            MissionCommand::Waypoint { hold_s, accept_radius_m, .. }
            | MissionCommand::LoiterTime { hold_s, accept_radius_m, .. } => {
                (at_goal(self.nav, accept_radius_m.unwrap_or(nav_acc_rad)), hold_s)
            }
            MissionCommand::LoiterUnlimited { .. } => (false, 0.0),
            MissionCommand::Land { accept_radius_m } => {
                if let Nav::Hold { approach, .. } = self.nav {
                    if at_goal(self.nav, accept_radius_m.unwrap_or(nav_acc_rad).max(LAND_ACCEPT_MIN_M)) {
                        self.start_descent(view, approach.goal_n_m);
                    }
                }
                (false, 0.0) // finishes with the landing (landing detection)
            }
            MissionCommand::ReturnToLaunch => (false, 0.0), // the return lands; the mission ends on disarm
            MissionCommand::Delay { .. }
            | MissionCommand::ChangeSpeed { .. }
            | MissionCommand::ConditionYaw
            | MissionCommand::Jump { .. }
            | MissionCommand::SetActuators { .. }
            | MissionCommand::ArmDisarm { .. }
            | MissionCommand::Unsupported(_) => (true, 0.0),
        };
        if !reached {
            return;
        }
        if !self.mission_run.reached_sent {
            self.reached(out);
            self.mission_run.reached_sent = true;
            if hold_s > 0.0 {
                self.mission_run.hold_until_s = Some(now.sim_s + hold_s);
            }
        }
        if self.mission_run.hold_until_s.is_some_and(|t| now.sim_s < t) {
            return;
        }
        self.next_mission_item(now, view, out);
    }

    /// A climb of the mission arrived: the return's next leg, or the takeoff item done.
    pub(super) fn mission_climb_done(&mut self, now: Now, view: &View, approach: Approach, out: &mut Vec<Reply>) {
        match self.current_item().map(|i| i.command()) {
            Some(MissionCommand::ReturnToLaunch) => self.return_next(now, view, approach),
            Some(MissionCommand::Takeoff) => {
                self.mission_tick(now, view, out);
            }
            _ => {}
        }
    }

    /// The mission's landing touched down: the item is reached and the mission complete.
    /// The items right after it that act on the ground — a COMPONENT_ARM_DISARM disarm (PX4's
    /// way of ending a mission disarmed), DO_SET_ACTUATOR, DO_CHANGE_SPEED — run now, in order.
    pub(super) fn mission_landed(&mut self, out: &mut Vec<Reply>) {
        if !self.mission_run.reached_sent {
            self.mission_run.reached_sent = true;
            self.reached(out);
        }
        while let Some(next) = self.mission.items.get(self.mission_run.current + 1).map(|i| i.command()) {
            match next {
                MissionCommand::ArmDisarm { arm: false, .. } => {
                    if self.armed {
                        self.disarm_now(out, "Disarmed by the mission");
                    }
                }
                MissionCommand::ArmDisarm { arm: true, .. } => {}
                MissionCommand::SetActuators { values } => {
                    self.set_actuators(values);
                }
                MissionCommand::ChangeSpeed { speed_mps } => {
                    self.cruise_mps = speed_mps.map(|s| s.min(self.p(Param::MPC_XY_VEL_MAX)));
                }
                _ => break,
            }
            self.mission_run.current += 1;
            self.reached(out);
        }
        self.mission_run.finished = true;
        out.push(Reply::all(self.mission_current_payload()));
    }

    pub fn mission_current_payload(&self) -> Payload {
        let (mission_seq, mission_total, mission_state) = self.snapshot_mission();
        let snapshot = Snapshot { mission_seq, mission_total, mission_state, ..Default::default() };
        stream_payload(id::MISSION_CURRENT, &snapshot).expect("MISSION_CURRENT is streamable")
    }

    /// (seq, total, state) for MISSION_CURRENT.
    pub fn snapshot_mission(&self) -> (u16, u16, MissionState) {
        let total = self.mission.items.len() as u16;
        let run = &self.mission_run;
        let state = if total == 0 {
            MissionState::MISSION_STATE_NO_MISSION
        } else if run.finished {
            MissionState::MISSION_STATE_COMPLETE
        } else if self.mode == FlightMode::Mission && self.armed {
            MissionState::MISSION_STATE_ACTIVE
        } else if run.current > 0 {
            MissionState::MISSION_STATE_PAUSED
        } else {
            MissionState::MISSION_STATE_NOT_STARTED
        };
        let seq = if run.finished { total.saturating_sub(1) } else { run.current as u16 };
        (seq, total, state)
    }
}

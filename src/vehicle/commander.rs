//! The PX4-like commander: modes, arming with pre-arm checks, auto-disarm, failsafes, takeoff,
//! land, return, go-to, offboard and mission execution — a PURE state machine. Inputs: decoded
//! requests, the vehicle's state and the time (simulated seconds for everything that flies,
//! `link_s` wall seconds only for protocol retries). Output: replies and a [`Target`] for the
//! autopilot.

use super::mission::{Change, MissionStore};
use super::modes::FlightMode;
use super::params::Params;
use super::reply::{Client, Reply};
use crate::link::codec::{self, CommandIn, Inbound, MissionItem, PositionTarget, PositionTargetOut};
use crate::math::{wrap_pi, Vec3};
use mavlink::dialects::common::{MavLandedState, MavSeverity, MissionState};

/// MAV_RESULT values.
pub mod result {
    pub const ACCEPTED: u8 = 0;
    pub const TEMPORARILY_REJECTED: u8 = 1;
    pub const DENIED: u8 = 2;
    pub const UNSUPPORTED: u8 = 3;
    pub const FAILED: u8 = 4;
    pub const UNSUPPORTED_MAV_FRAME: u8 = 9;
}

/// PX4's "force" magic for arm/disarm param 2.
const FORCE_MAGIC: f64 = 21196.0;
/// Largest offboard position accepted, m from the origin, and speed, m/s.
const MAX_SETPOINT_M: f64 = 100_000.0;
const MAX_SETPOINT_MPS: f64 = 100.0;
/// Highest altitude above home a command may ask for, m.
const MAX_ALTITUDE_M: f64 = 1000.0;
/// Distance and speed within which a takeoff counts as complete.
const TAKEOFF_DONE_M: f64 = 0.3;
/// Time on the ground before a landing is confirmed, s.
const LAND_CONFIRM_S: f64 = 0.3;

/// Geodetic origin and flat-earth conversion (exact enough over a few km).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geo {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_amsl_m: f64,
}

const EARTH_RADIUS_M: f64 = 6_371_000.0;

impl Geo {
    /// PX4 SITL's default home (SPEC §9).
    pub const PX4_DEFAULT: Geo = Geo { lat_deg: 47.397742, lon_deg: 8.545594, alt_amsl_m: 488.0 };

    /// `LAT,LON,ALT` of `--home`.
    pub fn parse(text: &str) -> Result<Geo, String> {
        let parts: Vec<&str> = text.split(',').map(str::trim).collect();
        if parts.len() != 3 {
            return Err(format!("--home: expected LAT,LON,ALT, got '{text}'"));
        }
        let num = |i: usize, what: &str| -> Result<f64, String> {
            parts[i]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("--home: {what} '{}' is not a number", parts[i]))
        };
        let (lat, lon, alt) = (num(0, "latitude")?, num(1, "longitude")?, num(2, "altitude")?);
        if lat.abs() > 89.0 || lon.abs() > 180.0 || alt.abs() > 20_000.0 {
            return Err(format!("--home: {lat},{lon},{alt} is outside lat ±89°, lon ±180°, alt ±20 km"));
        }
        Ok(Geo { lat_deg: lat, lon_deg: lon, alt_amsl_m: alt })
    }

    /// NED position (ground at z = 0 = this altitude) of a geodetic point.
    pub fn to_ned(&self, lat_deg: f64, lon_deg: f64, alt_amsl_m: f64) -> Vec3 {
        let north = (lat_deg - self.lat_deg).to_radians() * EARTH_RADIUS_M;
        let east = (lon_deg - self.lon_deg).to_radians() * EARTH_RADIUS_M * self.lat_deg.to_radians().cos();
        Vec3::new(north, east, -(alt_amsl_m - self.alt_amsl_m))
    }

    /// Geodetic point of a NED position.
    pub fn from_ned(&self, p_n_m: &Vec3) -> (f64, f64, f64) {
        let lat = self.lat_deg + (p_n_m.x / EARTH_RADIUS_M).to_degrees();
        let lon = self.lon_deg + (p_n_m.y / (EARTH_RADIUS_M * self.lat_deg.to_radians().cos())).to_degrees();
        (lat, lon, self.alt_amsl_m - p_n_m.z)
    }
}

/// What the commander needs to know about the vehicle each tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub p_n_m: Vec3,
    pub v_n_mps: Vec3,
    pub yaw_rad: f64,
    /// The physics' ground contact.
    pub on_ground: bool,
    /// Every number of the state is finite.
    pub healthy: bool,
}

/// Yaw of a target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Yaw {
    Angle(f64),
    Rate(f64),
}

/// What the autopilot should do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// Disarmed: rotors stopped.
    Off,
    /// Armed on the ground, waiting: rotors at idle.
    Idle,
    /// Fly: position and/or velocity (NED), yaw.
    Fly { p_n_m: Option<Vec3>, v_n_mps: Option<Vec3>, yaw: Yaw },
}

/// Where a mission's or a manoeuvre's position target moves: toward `goal` at bounded speeds.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Approach {
    carrot_n_m: Vec3,
    goal_n_m: Vec3,
    speed_xy_mps: f64,
}

impl Approach {
    fn new(from: Vec3, goal: Vec3, speed_xy_mps: f64) -> Self {
        Approach { carrot_n_m: from, goal_n_m: goal, speed_xy_mps }
    }

    /// Advances the carrot by one step and returns (position, velocity feed-forward).
    fn step(&mut self, dt_s: f64, up_mps: f64, down_mps: f64) -> (Vec3, Vec3) {
        let d = self.goal_n_m - self.carrot_n_m;
        let n_xy = d.x.hypot(d.y);
        let mut v = Vec3::zeros();
        let step_xy = self.speed_xy_mps * dt_s;
        if n_xy <= step_xy {
            // Arrive exactly (the mission logic compares carrot and goal).
            self.carrot_n_m.x = self.goal_n_m.x;
            self.carrot_n_m.y = self.goal_n_m.y;
        } else {
            self.carrot_n_m.x += d.x * step_xy / n_xy;
            self.carrot_n_m.y += d.y * step_xy / n_xy;
            v.x = d.x * self.speed_xy_mps / n_xy;
            v.y = d.y * self.speed_xy_mps / n_xy;
        }
        let vz_max = if d.z < 0.0 { up_mps } else { down_mps };
        if d.z.abs() <= vz_max * dt_s {
            self.carrot_n_m.z = self.goal_n_m.z;
        } else {
            self.carrot_n_m.z += vz_max * dt_s * d.z.signum();
            v.z = vz_max * d.z.signum();
        }
        (self.carrot_n_m, v)
    }
}

/// The active manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Nav {
    /// Hold a point (Hold, Position, after takeoff, go-to).
    Hold { approach: Approach, yaw_rad: f64 },
    /// Climb to `goal` (takeoff).
    Climb { approach: Approach, yaw_rad: f64 },
    /// Descend at the land speed above `xy`.
    Descend { approach: Approach, yaw_rad: f64 },
    /// Follow the latest offboard setpoint.
    Offboard,
    /// Waiting for arming / nothing to do.
    None,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ReturnPhase {
    Climb,
    Cruise,
    Descend,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct MissionRun {
    /// Index of the item being flown.
    current: usize,
    /// Seconds left of a hold/loiter/delay at the current item, once reached.
    hold_until_s: Option<f64>,
    /// Remaining repeats per DO_JUMP item (index = item index), lazily set.
    reached_sent: bool,
    finished: bool,
}

/// The latest offboard setpoint, interpreted.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Offboard {
    received_s: f64,
    p_n_m: Option<Vec3>,
    v_n_mps: Option<Vec3>,
    yaw: Option<Yaw>,
    type_mask: u16,
}

/// The commander's whole state.
#[derive(Debug, Clone)]
pub struct Commander {
    pub params: Params,
    pub mission: MissionStore,
    pub home: Geo,
    /// Home in the local frame.
    pub home_n_m: Vec3,
    pub mode: FlightMode,
    pub armed: bool,
    nav: Nav,
    return_phase: ReturnPhase,
    mission_run: MissionRun,
    jump_counts: Vec<u16>,
    offboard: Option<Offboard>,
    armed_at_s: f64,
    took_off: bool,
    landed: bool,
    ground_since_s: Option<f64>,
    /// Ground-station heartbeats: last one (sim s), and whether the loss action fired.
    gcs_seen_s: Option<f64>,
    gcs_lost: bool,
    cruise_mps: Option<f64>,
    terminated: bool,
    last_command: Option<(Client, CommandIn, u8, f64)>,
    /// True for one tick after arming (the runner resets the autopilot's integrators).
    pub just_armed: bool,
    /// Battery: armed time consumed, s.
    armed_time_s: f64,
    last_tick_s: f64,
    rejection_text_s: f64,
    /// Latest MANUAL_CONTROL: (sim s, [forward, right, up, yaw] in −1..1).
    sticks: Option<(f64, [f64; 4])>,
    sticks_flying: bool,
}

impl Commander {
    pub fn new(params: Params, home: Geo) -> Self {
        Commander {
            params,
            mission: MissionStore::default(),
            home,
            home_n_m: Vec3::zeros(),
            mode: FlightMode::Hold,
            armed: false,
            nav: Nav::None,
            return_phase: ReturnPhase::Climb,
            mission_run: MissionRun { current: 0, hold_until_s: None, reached_sent: false, finished: false },
            jump_counts: Vec::new(),
            offboard: None,
            armed_at_s: 0.0,
            took_off: false,
            landed: true,
            ground_since_s: Some(0.0),
            gcs_seen_s: None,
            gcs_lost: false,
            cruise_mps: None,
            terminated: false,
            last_command: None,
            just_armed: false,
            armed_time_s: 0.0,
            last_tick_s: 0.0,
            rejection_text_s: f64::NEG_INFINITY,
            sticks: None,
            sticks_flying: false,
        }
    }

    fn p(&self, name: &str) -> f64 {
        self.params.get(name)
    }

    fn cruise(&self) -> f64 {
        self.cruise_mps.unwrap_or_else(|| self.p("MPC_XY_CRUISE")).min(self.p("MPC_XY_VEL_MAX"))
    }

    /// The pre-arm checks PX4 would run here; Err names the failed one.
    pub fn prearm(&self, view: &View) -> Result<(), String> {
        if !view.healthy {
            return Err("state estimate not finite".into());
        }
        if self.terminated {
            return Err("flight terminated".into());
        }
        if !view.on_ground {
            return Err("not landed".into());
        }
        Ok(())
    }

    /// A request from a client. `sim_s` is simulated time, `link_s` the wall clock.
    pub fn handle(
        &mut self,
        sim_s: f64,
        link_s: f64,
        from: Client,
        inbound: Inbound,
        view: &View,
        out: &mut Vec<Reply>,
    ) {
        match inbound {
            Inbound::Heartbeat { mav_type } => {
                if mav_type == codec::MAV_TYPE_GCS {
                    if self.gcs_lost {
                        self.gcs_lost = false;
                        out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Data link regained"));
                    }
                    self.gcs_seen_s = Some(sim_s);
                }
            }
            Inbound::Command(cmd) => {
                let res = self.command_with_resend(sim_s, from, &cmd, view, out);
                out.push(Reply::to(from, codec::command_ack(cmd.command, res, from.sysid, from.compid)));
            }
            Inbound::SetMode { base_mode, custom_mode } => {
                if base_mode & 1 == 0 {
                    out.push(text(MavSeverity::MAV_SEVERITY_WARNING, "SET_MODE without custom mode flag ignored"));
                } else {
                    match FlightMode::from_custom_mode(custom_mode) {
                        Some(mode) => {
                            let _ = self.request_mode(sim_s, mode, view, out);
                        }
                        None => out.push(text(MavSeverity::MAV_SEVERITY_WARNING, "Unknown mode requested")),
                    }
                }
            }
            Inbound::ParamRequestList | Inbound::ParamRequestRead { .. } | Inbound::ParamSet { .. } => {
                // Parameters are handled by the runner (it owns the autopilot config they map to).
            }
            Inbound::MissionCount { count, mission_type, .. } => {
                self.mission.on_count(from, count, mission_type, link_s, out);
                if count == 0 && mission_type == 0 {
                    self.mission_changed(view);
                }
            }
            Inbound::MissionItem(item) => {
                if self.mission.on_item(from, item, link_s, out) == Change::Replaced {
                    self.mission_changed(view);
                }
            }
            Inbound::MissionRequest { seq, mission_type } => self.mission.on_request(from, seq, mission_type, out),
            Inbound::MissionRequestList { mission_type } => self.mission.on_request_list(from, mission_type, out),
            Inbound::MissionAck { .. } => {}
            Inbound::MissionClearAll { mission_type } => {
                if mission_type == 0 || mission_type == 255 {
                    self.mission.clear(from, out);
                    self.mission_changed(view);
                } else {
                    out.push(Reply::to(
                        from,
                        codec::mission_ack(codec::mission_result::ACCEPTED, mission_type, 0, (from.sysid, from.compid)),
                    ));
                }
            }
            Inbound::MissionSetCurrent { seq } => {
                if self.set_mission_current(seq) {
                    out.push(Reply::all(self.mission_current_payload()));
                }
            }
            Inbound::PositionTarget(t) => self.offboard_setpoint(sim_s, &t, view, out),
            Inbound::ManualControl { x, y, z, r } => {
                let n = |v: i16| (f64::from(v) / 1000.0).clamp(-1.0, 1.0);
                self.sticks = Some((sim_s, [n(x), n(y), (f64::from(z) - 500.0) / 500.0, n(r)]));
            }
            Inbound::Ping { .. } | Inbound::Timesync { .. } | Inbound::Ftp { .. } | Inbound::Other(_) => {}
        }
    }

    /// Answers a resent command (same sender, same command and params) with the first result
    /// instead of acting twice.
    fn command_with_resend(
        &mut self,
        sim_s: f64,
        from: Client,
        cmd: &CommandIn,
        view: &View,
        out: &mut Vec<Reply>,
    ) -> u8 {
        if let Some((c, last, res, t)) = &self.last_command {
            let same = *c == from
                && last.command == cmd.command
                && last.params.iter().zip(cmd.params).all(|(a, b)| a.to_bits() == b.to_bits());
            if same && cmd.confirmation > last.confirmation && sim_s - t < 5.0 {
                return *res;
            }
        }
        let res = self.command(sim_s, cmd, view, out);
        self.last_command = Some((from, cmd.clone(), res, sim_s));
        res
    }

    fn command(&mut self, sim_s: f64, cmd: &CommandIn, view: &View, out: &mut Vec<Reply>) -> u8 {
        let p = &cmd.params;
        if let Some(frame) = cmd.frame {
            let positional = matches!(cmd.command, 22 | 21 | 192 | 179);
            if positional && !matches!(frame, 0 | 3 | 5 | 6 | 10 | 11) {
                return result::UNSUPPORTED_MAV_FRAME;
            }
        }
        match cmd.command {
            // MAV_CMD_COMPONENT_ARM_DISARM
            400 => {
                let force = (p[1] - FORCE_MAGIC).abs() < 0.5;
                if p[0] > 0.5 {
                    self.arm(sim_s, view, force, out)
                } else {
                    self.disarm(view, force, out)
                }
            }
            // MAV_CMD_NAV_TAKEOFF: param 7 AMSL (SPEC §9), NaN = MIS_TAKEOFF_ALT above home.
            22 => {
                if !self.armed {
                    out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Takeoff denied: disarmed"));
                    return result::TEMPORARILY_REJECTED;
                }
                // PX4: a requested altitude that is not above the vehicle means "the default".
                let default_z = self.home_n_m.z - self.p("MIS_TAKEOFF_ALT");
                let relative = cmd.frame.is_some_and(|f| matches!(f, 3 | 6 | 10 | 11));
                let goal_z = if !p[6].is_finite() {
                    default_z
                } else {
                    let z = if relative { self.home_n_m.z - p[6] } else { -(p[6] - self.home.alt_amsl_m) };
                    if !z.is_finite() || z < -MAX_ALTITUDE_M {
                        out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Takeoff denied: altitude absurd"));
                        return result::DENIED;
                    }
                    if z > view.p_n_m.z - 0.5 {
                        out.push(text(
                            MavSeverity::MAV_SEVERITY_INFO,
                            "Takeoff altitude not above the vehicle: using MIS_TAKEOFF_ALT",
                        ));
                        default_z
                    } else {
                        z
                    }
                };
                let yaw = if p[3].is_finite() { p[3].to_radians() } else { view.yaw_rad };
                self.mode = FlightMode::Takeoff;
                self.start_climb(view, goal_z, yaw);
                result::ACCEPTED
            }
            // MAV_CMD_NAV_LAND
            21 => {
                self.set_mode(sim_s, FlightMode::Land, view, out);
                result::ACCEPTED
            }
            // MAV_CMD_NAV_RETURN_TO_LAUNCH
            20 => {
                self.set_mode(sim_s, FlightMode::Return, view, out);
                result::ACCEPTED
            }
            // MAV_CMD_NAV_LOITER_UNLIM
            17 => {
                self.set_mode(sim_s, FlightMode::Hold, view, out);
                result::ACCEPTED
            }
            // MAV_CMD_DO_SET_MODE: p1 base mode (custom flag), p2 main, p3 sub.
            176 => {
                if (p[0] as u32) & 1 == 0 {
                    return result::DENIED;
                }
                match FlightMode::from_main_sub(p[1] as u32, p[2] as u32) {
                    Some(mode) => self.request_mode(sim_s, mode, view, out),
                    None => result::DENIED,
                }
            }
            // MAV_CMD_DO_REPOSITION: p1 speed, p2 flags, p4 yaw, p5/p6 lat/lon, p7 alt AMSL.
            192 => self.reposition(sim_s, cmd, view, out),
            // MAV_CMD_MISSION_START: p1 first item.
            300 => {
                if self.mission.items.is_empty() {
                    out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Mission start denied: no mission"));
                    return result::DENIED;
                }
                if p[0].is_finite() && p[0] >= 0.0 {
                    self.set_mission_current(p[0] as u16);
                }
                self.request_mode(sim_s, FlightMode::Mission, view, out)
            }
            // MAV_CMD_DO_SET_MISSION_CURRENT
            224 => {
                if p[0].is_finite() && self.set_mission_current(p[0] as u16) {
                    out.push(Reply::all(self.mission_current_payload()));
                    result::ACCEPTED
                } else {
                    result::DENIED
                }
            }
            // MAV_CMD_DO_CHANGE_SPEED: p2 speed (-1 = no change).
            178 => {
                if p[1].is_finite() && p[1] > 0.0 && p[1] <= self.p("MPC_XY_VEL_MAX") {
                    self.cruise_mps = Some(p[1]);
                    result::ACCEPTED
                } else if p[1] == -1.0 || p[1] == 0.0 {
                    result::ACCEPTED
                } else {
                    result::DENIED
                }
            }
            // MAV_CMD_DO_SET_HOME: p1 = 1 current position, else p5/p6/p7.
            179 => {
                if p[0] > 0.5 {
                    let (lat, lon, alt) = self.home.from_ned(&view.p_n_m);
                    self.set_home(lat, lon, alt, view);
                } else {
                    let (lat, lon) = cmd.lat_lon_deg();
                    if !(lat.is_finite()
                        && lon.is_finite()
                        && p[6].is_finite()
                        && lat.abs() <= 90.0
                        && lon.abs() <= 180.0)
                    {
                        return result::DENIED;
                    }
                    self.set_home(lat, lon, p[6], view);
                }
                out.push(Reply::all(codec::statustext(MavSeverity::MAV_SEVERITY_INFO, "Home position set")));
                result::ACCEPTED
            }
            // MAV_CMD_DO_FLIGHTTERMINATION
            185 => {
                if p[0] > 0.5 {
                    self.terminated = true;
                    self.armed = false;
                    self.nav = Nav::None;
                    out.push(text(MavSeverity::MAV_SEVERITY_EMERGENCY, "Flight termination active"));
                }
                result::ACCEPTED
            }
            _ => result::UNSUPPORTED,
        }
    }

    fn set_home(&mut self, lat: f64, lon: f64, alt: f64, _view: &View) {
        // The local frame stays where it is (PX4: the EKF origin does not move with home).
        let p = self.home.to_ned(lat, lon, alt);
        self.home_n_m = Vec3::new(p.x, p.y, p.z.min(0.0));
    }

    fn arm(&mut self, sim_s: f64, view: &View, force: bool, out: &mut Vec<Reply>) -> u8 {
        if self.armed {
            return result::ACCEPTED;
        }
        if !force {
            if let Err(why) = self.prearm(view) {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, &format!("Arming denied: {why}")));
                return result::DENIED;
            }
            if self.mode == FlightMode::Mission && self.mission.items.is_empty() {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Arming denied: no valid mission"));
                return result::DENIED;
            }
            if self.mode == FlightMode::Offboard && !self.offboard_fresh(sim_s) {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Arming denied: no offboard signal"));
                return result::DENIED;
            }
        }
        self.armed = true;
        self.just_armed = true;
        self.terminated = false;
        self.armed_at_s = sim_s;
        self.took_off = false;
        self.landed = view.on_ground;
        self.ground_since_s = view.on_ground.then_some(sim_s);
        out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Armed by external command"));
        // Entering the current mode again starts what it means when armed (takeoff, mission).
        self.enter_mode(sim_s, self.mode, view, out);
        result::ACCEPTED
    }

    fn disarm(&mut self, view: &View, force: bool, out: &mut Vec<Reply>) -> u8 {
        if !self.armed {
            return result::ACCEPTED;
        }
        if !force && !view.on_ground {
            out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Disarming denied: not landed"));
            return result::DENIED;
        }
        self.do_disarm(out, "Disarmed by external command");
        result::ACCEPTED
    }

    fn do_disarm(&mut self, out: &mut Vec<Reply>, why: &str) {
        self.armed = false;
        self.nav = Nav::None;
        out.push(text(MavSeverity::MAV_SEVERITY_INFO, why));
    }

    /// A mode change from a client: checks, then switches; the result for DO_SET_MODE.
    fn request_mode(&mut self, sim_s: f64, mode: FlightMode, view: &View, out: &mut Vec<Reply>) -> u8 {
        match mode {
            FlightMode::Offboard if !self.offboard_fresh(sim_s) => {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Switching to Offboard denied: no setpoints"));
                result::TEMPORARILY_REJECTED
            }
            FlightMode::Mission if self.mission.items.is_empty() => {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Switching to Mission denied: no mission"));
                result::DENIED
            }
            _ => {
                self.set_mode(sim_s, mode, view, out);
                result::ACCEPTED
            }
        }
    }

    fn set_mode(&mut self, sim_s: f64, mode: FlightMode, view: &View, out: &mut Vec<Reply>) {
        if mode == self.mode && self.nav != Nav::None {
            return; // already there: a resend changes nothing
        }
        self.mode = mode;
        self.enter_mode(sim_s, mode, view, out);
    }

    /// Sets up the manoeuvre of `mode` from the current state.
    fn enter_mode(&mut self, sim_s: f64, mode: FlightMode, view: &View, out: &mut Vec<Reply>) {
        let here = view.p_n_m;
        if !self.armed {
            self.nav = Nav::None;
            return;
        }
        match mode {
            FlightMode::Hold | FlightMode::Position => self.hold_here(view),
            FlightMode::Takeoff => {
                let goal_z = self.home_n_m.z - self.p("MIS_TAKEOFF_ALT");
                self.start_climb(view, goal_z, view.yaw_rad);
            }
            FlightMode::Land => self.start_descent(view, Vec3::new(here.x, here.y, 0.0)),
            FlightMode::Return => {
                self.return_phase = ReturnPhase::Climb;
                let alt = (-here.z).max(-self.home_n_m.z + self.p("RTL_RETURN_ALT"));
                let goal = Vec3::new(here.x, here.y, -alt);
                self.nav = Nav::Climb { approach: Approach::new(here, goal, self.cruise()), yaw_rad: view.yaw_rad };
                out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Returning to launch"));
            }
            FlightMode::Offboard => self.nav = Nav::Offboard,
            FlightMode::Mission => {
                if self.mission_run.finished || self.mission_run.current >= self.mission.items.len() {
                    self.mission_run =
                        MissionRun { current: 0, hold_until_s: None, reached_sent: false, finished: false };
                }
                self.jump_counts.clear();
                self.start_mission_item(sim_s, view, out);
            }
        }
    }

    fn hold_here(&mut self, view: &View) {
        let here = view.p_n_m;
        self.nav = Nav::Hold { approach: Approach::new(here, here, self.cruise()), yaw_rad: view.yaw_rad };
    }

    fn start_climb(&mut self, view: &View, goal_z: f64, yaw_rad: f64) {
        let here = view.p_n_m;
        let goal = Vec3::new(here.x, here.y, goal_z);
        self.nav = Nav::Climb { approach: Approach::new(here, goal, self.cruise()), yaw_rad };
    }

    /// Descend above `xy` (its z is ignored) to the ground and below, at MPC_LAND_SPEED.
    fn start_descent(&mut self, view: &View, xy: Vec3) {
        let here = view.p_n_m;
        // The goal is under the ground: the descent only ends with the contact.
        let goal = Vec3::new(xy.x, xy.y, 5.0);
        self.nav = Nav::Descend { approach: Approach::new(here, goal, self.cruise()), yaw_rad: view.yaw_rad };
    }

    fn reposition(&mut self, sim_s: f64, cmd: &CommandIn, view: &View, out: &mut Vec<Reply>) -> u8 {
        let p = &cmd.params;
        if !self.armed || self.landed {
            out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Reposition denied: not flying"));
            return result::TEMPORARILY_REJECTED;
        }
        let (lat, lon) = cmd.lat_lon_deg();
        let here = view.p_n_m;
        let mut goal = here;
        if lat.is_finite() && lon.is_finite() && !(lat == 0.0 && lon == 0.0) {
            if lat.abs() > 90.0 || lon.abs() > 180.0 {
                return result::DENIED;
            }
            let g = self.home.to_ned(lat, lon, self.home.alt_amsl_m);
            goal.x = g.x;
            goal.y = g.y;
        }
        if p[6].is_finite() {
            let relative = cmd.frame.is_some_and(|f| matches!(f, 3 | 6 | 10 | 11));
            goal.z = if relative { self.home_n_m.z - p[6] } else { -(p[6] - self.home.alt_amsl_m) };
        }
        if (goal - here).norm() > 50_000.0 || goal.z > 0.0 {
            out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Reposition denied: target absurd or underground"));
            return result::DENIED;
        }
        if p[0].is_finite() && p[0] > 0.0 {
            self.cruise_mps = Some(p[0].min(self.p("MPC_XY_VEL_MAX")));
        }
        let yaw = if p[3].is_finite() { wrap_pi(p[3].to_radians()) } else { view.yaw_rad };
        self.set_mode(sim_s, FlightMode::Hold, view, out);
        self.nav = Nav::Hold { approach: Approach::new(here, goal, self.cruise()), yaw_rad: yaw };
        result::ACCEPTED
    }

    // --- offboard ------------------------------------------------------------------------------

    fn offboard_fresh(&self, sim_s: f64) -> bool {
        self.offboard.is_some_and(|o| sim_s - o.received_s <= self.p("COM_OF_LOSS_T").max(0.0))
    }

    fn offboard_setpoint(&mut self, sim_s: f64, t: &PositionTarget, view: &View, out: &mut Vec<Reply>) {
        match interpret_setpoint(t, view) {
            Ok((p, v, yaw)) => {
                let v = v.map(|v| self.clamp_velocity(v));
                self.offboard = Some(Offboard { received_s: sim_s, p_n_m: p, v_n_mps: v, yaw, type_mask: t.type_mask });
            }
            // At most one STATUSTEXT per second: a flood of bad setpoints must not become a flood.
            Err(why) if sim_s - self.rejection_text_s >= 1.0 => {
                self.rejection_text_s = sim_s;
                out.push(text(MavSeverity::MAV_SEVERITY_WARNING, &format!("Offboard setpoint rejected: {why}")));
            }
            Err(_) => {}
        }
    }

    fn clamp_velocity(&self, v: Vec3) -> Vec3 {
        let xy_max = self.p("MPC_XY_VEL_MAX");
        let n = v.x.hypot(v.y);
        let s = if n > xy_max { xy_max / n } else { 1.0 };
        Vec3::new(v.x * s, v.y * s, v.z.clamp(-self.p("MPC_Z_VEL_MAX_UP"), self.p("MPC_Z_VEL_MAX_DN")))
    }

    // --- mission -------------------------------------------------------------------------------

    fn mission_changed(&mut self, view: &View) {
        self.mission_run = MissionRun { current: 0, hold_until_s: None, reached_sent: false, finished: false };
        if self.mode == FlightMode::Mission && self.armed {
            // PX4 keeps flying the old plan's position; the new one starts on the next mode entry.
            self.hold_here(view);
            self.mode = FlightMode::Hold;
        }
    }

    fn set_mission_current(&mut self, seq: u16) -> bool {
        if usize::from(seq) >= self.mission.items.len() {
            return false;
        }
        self.mission_run = MissionRun { current: seq.into(), hold_until_s: None, reached_sent: false, finished: false };
        true
    }

    /// The local-frame position of an item (current position for the parts it leaves out).
    fn item_position(&self, item: &MissionItem, here: Vec3) -> Vec3 {
        let mut p = here;
        if codec::is_global_frame(item.frame) {
            if item.x != 0 || item.y != 0 {
                let g = self.home.to_ned(f64::from(item.x) * 1e-7, f64::from(item.y) * 1e-7, self.home.alt_amsl_m);
                p.x = g.x;
                p.y = g.y;
            }
        } else if item.frame == 1 {
            p.x = f64::from(item.x) * 1e-4;
            p.y = f64::from(item.y) * 1e-4;
        }
        if item.z.is_finite() {
            let z = f64::from(item.z);
            p.z = match item.frame {
                0 | 5 => -(z - self.home.alt_amsl_m),
                1 => z,
                2 => here.z,
                _ => self.home_n_m.z - z,
            };
        }
        p
    }

    fn start_mission_item(&mut self, sim_s: f64, view: &View, out: &mut Vec<Reply>) {
        let here = view.p_n_m;
        let Some(item) = self.mission.items.get(self.mission_run.current).copied() else {
            self.finish_mission(view, out);
            return;
        };
        self.mission_run.hold_until_s = None;
        self.mission_run.reached_sent = false;
        // On the ground, a mission starts with a climb (first item a takeoff, or MIS_TAKEOFF_ALT).
        if self.landed && item.command != 22 {
            let goal_z = self.home_n_m.z - self.p("MIS_TAKEOFF_ALT");
            self.start_climb(view, goal_z, view.yaw_rad);
            return;
        }
        match item.command {
            22 => {
                let goal = self.item_position(&item, here);
                let goal_z = if item.z.is_finite() { goal.z } else { self.home_n_m.z - self.p("MIS_TAKEOFF_ALT") };
                self.start_climb(view, goal_z.min(here.z), view.yaw_rad);
            }
            16 | 17 | 19 => {
                let goal = self.item_position(&item, here);
                let yaw = if item.params[3].is_finite() {
                    wrap_pi(f64::from(item.params[3]).to_radians())
                } else {
                    view.yaw_rad
                };
                let start = match self.nav {
                    Nav::Hold { approach, .. } | Nav::Climb { approach, .. } => approach.carrot_n_m,
                    _ => here,
                };
                self.nav = Nav::Hold { approach: Approach::new(start, goal, self.cruise()), yaw_rad: yaw };
            }
            21 => {
                let goal = self.item_position(&item, here);
                self.nav = Nav::Hold {
                    approach: Approach::new(here, Vec3::new(goal.x, goal.y, here.z), self.cruise()),
                    yaw_rad: view.yaw_rad,
                };
            }
            20 => {
                self.return_phase = ReturnPhase::Climb;
                let alt = (-here.z).max(-self.home_n_m.z + self.p("RTL_RETURN_ALT"));
                self.nav = Nav::Climb {
                    approach: Approach::new(here, Vec3::new(here.x, here.y, -alt), self.cruise()),
                    yaw_rad: view.yaw_rad,
                };
            }
            93 => {
                self.mission_run.hold_until_s = Some(sim_s + f64::from(item.params[0]).max(0.0));
            }
            178 => {
                let speed = f64::from(item.params[1]);
                if speed.is_finite() && speed > 0.0 {
                    self.cruise_mps = Some(speed.min(self.p("MPC_XY_VEL_MAX")));
                }
            }
            _ => {}
        }
        out.push(Reply::all(self.mission_current_payload()));
    }

    fn finish_mission(&mut self, view: &View, out: &mut Vec<Reply>) {
        self.mission_run.finished = true;
        out.push(Reply::all(self.mission_current_payload()));
        out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Mission finished, loitering"));
        if self.armed && !self.landed {
            let at = match self.nav {
                Nav::Hold { approach, .. } => approach.goal_n_m,
                _ => view.p_n_m,
            };
            self.nav = Nav::Hold { approach: Approach::new(at, at, self.cruise()), yaw_rad: view.yaw_rad };
        }
        self.mode = FlightMode::Hold;
        if self.nav == Nav::None && self.armed {
            self.hold_here(view);
        }
    }

    fn next_mission_item(&mut self, sim_s: f64, view: &View, out: &mut Vec<Reply>) {
        if !self.mission_run.reached_sent {
            out.push(Reply::all(codec::mission_item_reached(self.mission_run.current as u16)));
        }
        self.mission_run.current += 1;
        // DO_JUMP items are resolved here: jump (p1 target, p2 repeats) or fall through.
        let mut guard = 0;
        while let Some(item) = self.mission.items.get(self.mission_run.current).copied() {
            if item.command != 177 || guard > 1000 {
                break;
            }
            guard += 1;
            let i = self.mission_run.current;
            if self.jump_counts.len() < self.mission.items.len() {
                self.jump_counts.resize(self.mission.items.len(), u16::MAX);
            }
            if self.jump_counts[i] == u16::MAX {
                self.jump_counts[i] = item.params[1].max(0.0) as u16;
            }
            let target = item.params[0].max(0.0) as usize;
            if self.jump_counts[i] > 0 && target < self.mission.items.len() {
                self.jump_counts[i] -= 1;
                self.mission_run.current = target;
            } else {
                self.mission_run.current += 1;
            }
        }
        self.start_mission_item(sim_s, view, out);
    }

    fn mission_tick(&mut self, sim_s: f64, view: &View, out: &mut Vec<Reply>) {
        if self.mission_run.finished {
            return;
        }
        let Some(item) = self.mission.items.get(self.mission_run.current).copied() else {
            self.finish_mission(view, out);
            return;
        };
        let here = view.p_n_m;
        // The implicit takeoff before a mission that does not start with one.
        if let Nav::Climb { approach, .. } = self.nav {
            if item.command != 22 && item.command != 20 && (here - approach.goal_n_m).norm() < TAKEOFF_DONE_M {
                self.landed = false;
                self.start_mission_item(sim_s, view, out);
                return;
            }
            if item.command != 20 && item.command != 22 {
                return;
            }
        }
        let accept_m = if item.params[1] > 0.0 { f64::from(item.params[1]) } else { self.p("NAV_ACC_RAD") };
        let reached = match item.command {
            22 => {
                matches!(self.nav, Nav::Climb { approach, .. } if (here.z - approach.goal_n_m.z).abs() < TAKEOFF_DONE_M)
            }
            16 | 19 => {
                matches!(self.nav, Nav::Hold { approach, .. } if approach.carrot_n_m == approach.goal_n_m && (here - approach.goal_n_m).norm() <= accept_m)
            }
            17 => false,
            21 => {
                if let Nav::Hold { approach, .. } = self.nav {
                    if approach.carrot_n_m == approach.goal_n_m
                        && (here - approach.goal_n_m).norm() <= accept_m.max(0.5)
                    {
                        self.start_descent(view, approach.goal_n_m);
                    }
                }
                false // finishes with the landing (tick: disarm and finish)
            }
            20 => false, // the return logic lands; the mission ends on disarm
            93 | 178 | 115 => true,
            _ => true,
        };
        if !reached {
            return;
        }
        let hold_s = match item.command {
            16 => f64::from(item.params[0]).max(0.0),
            19 => f64::from(item.params[0]).max(0.0),
            _ => 0.0,
        };
        if !self.mission_run.reached_sent {
            out.push(Reply::all(codec::mission_item_reached(self.mission_run.current as u16)));
            self.mission_run.reached_sent = true;
            if hold_s > 0.0 {
                self.mission_run.hold_until_s = Some(sim_s + hold_s);
            }
        }
        if self.mission_run.hold_until_s.is_some_and(|t| sim_s < t) {
            return;
        }
        self.next_mission_item(sim_s, view, out);
    }

    pub fn mission_current_payload(&self) -> crate::link::wire::Payload {
        let s = self.snapshot_mission();
        crate::link::codec::stream_payload(
            codec::id::MISSION_CURRENT,
            &codec::Snapshot { mission_seq: s.0, mission_total: s.1, mission_state: s.2, ..Default::default() },
        )
        .expect("MISSION_CURRENT is streamable")
    }

    /// (seq, total, state) for MISSION_CURRENT.
    pub fn snapshot_mission(&self) -> (u16, u16, MissionState) {
        let total = self.mission.items.len() as u16;
        let state = if total == 0 {
            MissionState::MISSION_STATE_NO_MISSION
        } else if self.mission_run.finished {
            MissionState::MISSION_STATE_COMPLETE
        } else if self.mode == FlightMode::Mission && self.armed {
            MissionState::MISSION_STATE_ACTIVE
        } else if self.mission_run.current > 0 {
            MissionState::MISSION_STATE_PAUSED
        } else {
            MissionState::MISSION_STATE_NOT_STARTED
        };
        let seq = if self.mission_run.finished { total.saturating_sub(1) } else { self.mission_run.current as u16 };
        (seq, total, state)
    }

    // --- the tick ------------------------------------------------------------------------------

    /// One control tick: failsafes, auto-disarm, landing detection, mode logic; returns the
    /// autopilot's target.
    pub fn tick(&mut self, sim_s: f64, link_s: f64, dt_s: f64, view: &View, out: &mut Vec<Reply>) -> Target {
        self.mission.tick(link_s, out);
        if self.armed {
            self.armed_time_s += (sim_s - self.last_tick_s).max(0.0);
        }
        self.last_tick_s = sim_s;
        if !self.armed {
            return Target::Off;
        }
        self.failsafes(sim_s, view, out);
        self.landing_detection(sim_s, view, out);
        if !self.armed {
            return Target::Off;
        }
        if self.mode == FlightMode::Mission {
            self.mission_tick(sim_s, view, out);
        }
        let (up, down) = (self.p("MPC_Z_VEL_MAX_UP"), self.p("MPC_Z_VEL_MAX_DN"));
        if let Some(target) = self.stick_target(sim_s, view) {
            return target;
        }
        match self.nav {
            Nav::None => {
                self.hold_here(view);
                Target::Idle
            }
            Nav::Offboard => {
                let Some(o) = self.offboard else { return Target::Idle };
                let yaw = o.yaw.unwrap_or(Yaw::Angle(view.yaw_rad));
                if self.landed
                    && o.p_n_m.is_none_or(|p| p.z > view.p_n_m.z - 0.05)
                    && o.v_n_mps.is_none_or(|v| v.z >= 0.0)
                {
                    return Target::Idle;
                }
                Target::Fly { p_n_m: o.p_n_m, v_n_mps: o.v_n_mps, yaw }
            }
            Nav::Hold { mut approach, yaw_rad } => {
                if self.landed && approach.goal_n_m.z >= view.p_n_m.z - 0.05 {
                    return Target::Idle;
                }
                let speed = self.cruise();
                approach.speed_xy_mps = speed;
                let (p, v) = approach.step(dt_s, up, down);
                self.nav = Nav::Hold { approach, yaw_rad };
                Target::Fly { p_n_m: Some(p), v_n_mps: Some(v), yaw: Yaw::Angle(yaw_rad) }
            }
            Nav::Climb { mut approach, yaw_rad } => {
                let tko = self.p("MPC_TKO_SPEED").min(up);
                let (p, v) = approach.step(dt_s, if self.mode == FlightMode::Return { up } else { tko }, down);
                self.nav = Nav::Climb { approach, yaw_rad };
                let done = (view.p_n_m.z - approach.goal_n_m.z).abs() < TAKEOFF_DONE_M
                    && approach.carrot_n_m == approach.goal_n_m;
                if done {
                    self.climb_done(sim_s, view, approach, yaw_rad, out);
                }
                Target::Fly { p_n_m: Some(p), v_n_mps: Some(v), yaw: Yaw::Angle(yaw_rad) }
            }
            Nav::Descend { mut approach, yaw_rad } => {
                let land = self.p("MPC_LAND_SPEED").min(down);
                let (p, v) = approach.step(dt_s, up, land);
                self.nav = Nav::Descend { approach, yaw_rad };
                Target::Fly { p_n_m: Some(p), v_n_mps: Some(v), yaw: Yaw::Angle(yaw_rad) }
            }
        }
    }

    /// Position mode with deflected sticks (MANUAL_CONTROL within the last second, outside a 5 %
    /// dead band): PX4's POSCTL — sticks command horizontal velocity in the heading frame (up to
    /// MPC_XY_VEL_MAX), climb rate and yaw rate; released, the vehicle holds where it is.
    fn stick_target(&mut self, sim_s: f64, view: &View) -> Option<Target> {
        const DEAD_BAND: f64 = 0.05;
        const STICK_TIMEOUT_S: f64 = 1.0;
        const YAW_RATE_MAX_RADPS: f64 = 1.5;
        if self.mode != FlightMode::Position {
            return None;
        }
        let (t, s) = self.sticks?;
        let s = s.map(|v| if v.abs() < DEAD_BAND { 0.0 } else { v });
        if sim_s - t > STICK_TIMEOUT_S || s.iter().all(|v| *v == 0.0) || (self.landed && s[2] <= 0.0) {
            if std::mem::take(&mut self.sticks_flying) {
                self.hold_here(view); // released: hold where it is now
            }
            return None;
        }
        self.sticks_flying = true;
        let (sin, cos) = view.yaw_rad.sin_cos();
        let xy_max = self.p("MPC_XY_VEL_MAX");
        let (f, r) = (s[0] * xy_max, s[1] * xy_max);
        let vz = if s[2] > 0.0 { -s[2] * self.p("MPC_Z_VEL_MAX_UP") } else { -s[2] * self.p("MPC_Z_VEL_MAX_DN") };
        let v = Vec3::new(cos * f - sin * r, sin * f + cos * r, vz);
        Some(Target::Fly { p_n_m: None, v_n_mps: Some(v), yaw: Yaw::Rate(s[3] * YAW_RATE_MAX_RADPS) })
    }

    fn climb_done(&mut self, sim_s: f64, view: &View, approach: Approach, yaw_rad: f64, out: &mut Vec<Reply>) {
        match self.mode {
            FlightMode::Takeoff => {
                // PX4: after takeoff the vehicle holds (AUTO.LOITER).
                self.mode = FlightMode::Hold;
                self.nav =
                    Nav::Hold { approach: Approach::new(approach.goal_n_m, approach.goal_n_m, self.cruise()), yaw_rad };
            }
            FlightMode::Return => self.return_next(view, approach, out),
            FlightMode::Mission => {
                let current = self.mission.items.get(self.mission_run.current).map(|i| i.command);
                if current == Some(20) {
                    self.return_next(view, approach, out);
                } else if current == Some(22) {
                    self.landed = false;
                    self.mission_tick(sim_s, view, out);
                }
            }
            _ => self.hold_here(view),
        }
    }

    /// Return: climb -> cruise to home at the return altitude -> descend and land.
    fn return_next(&mut self, view: &View, approach: Approach, _out: &mut [Reply]) {
        let here = view.p_n_m;
        match self.return_phase {
            ReturnPhase::Climb => {
                self.return_phase = ReturnPhase::Cruise;
                // At the altitude the climb aimed for (the vehicle may still be settling).
                let goal = Vec3::new(self.home_n_m.x, self.home_n_m.y, approach.goal_n_m.z);
                let here = Vec3::new(here.x, here.y, approach.goal_n_m.z);
                // Cruise uses Climb so that arrival calls back here.
                self.nav = Nav::Climb { approach: Approach::new(here, goal, self.cruise()), yaw_rad: view.yaw_rad };
            }
            ReturnPhase::Cruise => {
                self.return_phase = ReturnPhase::Descend;
                self.start_descent(view, self.home_n_m);
            }
            ReturnPhase::Descend => {}
        }
    }

    fn failsafes(&mut self, sim_s: f64, view: &View, out: &mut Vec<Reply>) {
        if self.mode == FlightMode::Offboard && !self.offboard_fresh(sim_s) {
            let action = self.p("COM_OBL_RC_ACT") as i32;
            let mode = match action {
                3 => FlightMode::Return,
                4 => FlightMode::Land,
                _ => FlightMode::Hold,
            };
            out.push(text(
                MavSeverity::MAV_SEVERITY_CRITICAL,
                &format!("Offboard signal lost: switching to {}", mode.name()),
            ));
            self.mode = mode;
            self.enter_mode(sim_s, mode, view, out);
        }
        let dll_act = self.p("NAV_DLL_ACT") as i32;
        if let Some(seen) = self.gcs_seen_s {
            if !self.gcs_lost && sim_s - seen > self.p("COM_DL_LOSS_T") {
                self.gcs_lost = true;
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Data link lost"));
                if !self.landed && dll_act > 0 {
                    let mode = match dll_act {
                        2 => FlightMode::Return,
                        3 => FlightMode::Land,
                        _ => FlightMode::Hold,
                    };
                    out.push(text(
                        MavSeverity::MAV_SEVERITY_CRITICAL,
                        &format!("Failsafe: data link lost, {}", mode.name()),
                    ));
                    self.mode = mode;
                    self.enter_mode(sim_s, mode, view, out);
                }
            }
        }
    }

    fn landing_detection(&mut self, sim_s: f64, view: &View, out: &mut Vec<Reply>) {
        if view.on_ground {
            let since = *self.ground_since_s.get_or_insert(sim_s);
            let climbing = matches!(self.nav, Nav::Climb { .. }) || matches!(self.nav, Nav::Offboard);
            if !self.landed && sim_s - since >= LAND_CONFIRM_S && !climbing {
                self.landed = true;
                out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Landing detected"));
                if matches!(self.nav, Nav::Descend { .. }) {
                    if self.mode == FlightMode::Mission {
                        if !self.mission_run.reached_sent {
                            self.mission_run.reached_sent = true;
                            out.push(Reply::all(codec::mission_item_reached(self.mission_run.current as u16)));
                        }
                        self.mission_run.finished = true;
                        out.push(Reply::all(self.mission_current_payload()));
                    }
                    self.nav = Nav::None;
                }
            }
        } else {
            self.ground_since_s = None;
            if self.landed && view.p_n_m.z < -0.3 {
                self.landed = false;
                if !self.took_off {
                    self.took_off = true;
                    out.push(text(MavSeverity::MAV_SEVERITY_INFO, "Takeoff detected"));
                }
            }
        }
        let since = self.ground_since_s.unwrap_or(sim_s);
        if self.landed && view.on_ground {
            let (limit, why) = if self.took_off {
                (self.p("COM_DISARM_LAND"), "Disarmed after landing")
            } else {
                (self.p("COM_DISARM_PRFLT"), "Disarmed: no takeoff")
            };
            let start = if self.took_off { since } else { self.armed_at_s.max(since) };
            let waiting = self.target_is_idle(view);
            if limit > 0.0 && waiting && sim_s - start >= limit {
                self.do_disarm(out, why);
                if matches!(self.mode, FlightMode::Land | FlightMode::Return) {
                    self.mode = FlightMode::Hold;
                }
            }
        }
    }

    /// True when the current manoeuvre would leave the vehicle idling on the ground.
    fn target_is_idle(&self, view: &View) -> bool {
        match self.nav {
            Nav::None => true,
            Nav::Hold { approach, .. } => approach.goal_n_m.z >= view.p_n_m.z - 0.05,
            Nav::Offboard => self.offboard.is_none_or(|o| {
                o.p_n_m.is_none_or(|p| p.z > view.p_n_m.z - 0.05) && o.v_n_mps.is_none_or(|v| v.z >= 0.0)
            }),
            _ => false,
        }
    }

    /// MAV_LANDED_STATE for EXTENDED_SYS_STATE.
    pub fn landed_state(&self, view: &View) -> MavLandedState {
        if !self.armed || (self.landed && view.on_ground) {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if matches!(self.nav, Nav::Climb { .. }) && self.mode == FlightMode::Takeoff {
            MavLandedState::MAV_LANDED_STATE_TAKEOFF
        } else if matches!(self.nav, Nav::Descend { .. }) {
            MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        }
    }

    /// The target POSITION_TARGET_LOCAL_NED reports.
    pub fn target_out(&self) -> Option<PositionTargetOut> {
        if !self.armed {
            return None;
        }
        match self.nav {
            Nav::Offboard => self.offboard.map(|o| {
                let (yaw, rate) = match o.yaw {
                    Some(Yaw::Angle(a)) => (a, f64::NAN),
                    Some(Yaw::Rate(r)) => (f64::NAN, r),
                    None => (f64::NAN, f64::NAN),
                };
                PositionTargetOut {
                    type_mask: o.type_mask,
                    p_n_m: o.p_n_m.unwrap_or(Vec3::repeat(f64::NAN)),
                    v_n_mps: o.v_n_mps.unwrap_or(Vec3::repeat(f64::NAN)),
                    yaw_rad: yaw,
                    yaw_rate_radps: rate,
                }
            }),
            Nav::Hold { approach, yaw_rad } | Nav::Climb { approach, yaw_rad } | Nav::Descend { approach, yaw_rad } => {
                Some(PositionTargetOut {
                    type_mask: 0b1101_1100_0000,
                    p_n_m: approach.carrot_n_m,
                    v_n_mps: Vec3::zeros(),
                    yaw_rad,
                    yaw_rate_radps: 0.0,
                })
            }
            Nav::None => None,
        }
    }

    /// Battery remaining, % (a linear 30-minute flight battery; armed time drains it).
    pub fn battery_remaining_pct(&self) -> f64 {
        (100.0 * (1.0 - self.armed_time_s / 1800.0)).clamp(0.0, 100.0)
    }

    pub fn landed(&self) -> bool {
        self.landed
    }
}

fn text(severity: MavSeverity, s: &str) -> Reply {
    Reply::all(codec::statustext(severity, s))
}

/// Interprets SET_POSITION_TARGET_LOCAL_NED: type_mask ignore bits, frames 1/7/8/9, all-or-none per
/// vector, finite and sane values. Returns (position, velocity, yaw) in the local NED frame.
#[allow(clippy::type_complexity)] // a private helper's one tuple
fn interpret_setpoint(t: &PositionTarget, view: &View) -> Result<(Option<Vec3>, Option<Vec3>, Option<Yaw>), String> {
    const POS: u16 = 0b111;
    const VEL: u16 = 0b111_000;
    const ACC: u16 = 0b111_000_000;
    const FORCE: u16 = 512;
    const YAW: u16 = 1024;
    const YAW_RATE: u16 = 2048;
    let m = t.type_mask;
    if m & FORCE != 0 && m & ACC != ACC {
        return Err("force setpoints are not supported".into());
    }
    let all_or_none = |bits: u16, what: &str| -> Result<bool, String> {
        match m & bits {
            0 => Ok(true),
            b if b == bits => Ok(false),
            _ => Err(format!("{what} must be given for all three axes or none")),
        }
    };
    let use_p = all_or_none(POS, "position")?;
    let use_v = all_or_none(VEL, "velocity")?;
    let use_a = all_or_none(ACC, "acceleration")?;
    if !use_p && !use_v {
        return Err(if use_a {
            "acceleration-only setpoints are not supported".into()
        } else {
            "no position or velocity given".into()
        });
    }
    let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
    if use_p && (!finite(&t.p_m) || t.p_m.norm() > MAX_SETPOINT_M) {
        return Err(format!("position {:?} is not finite or beyond {MAX_SETPOINT_M} m", t.p_m.as_slice()));
    }
    if use_v && (!finite(&t.v_mps) || t.v_mps.norm() > MAX_SETPOINT_MPS) {
        return Err(format!("velocity {:?} is not finite or beyond {MAX_SETPOINT_MPS} m/s", t.v_mps.as_slice()));
    }
    let yaw = if m & YAW == 0 {
        if !t.yaw_rad.is_finite() {
            return Err("yaw is not finite".into());
        }
        Some(Yaw::Angle(wrap_pi(t.yaw_rad)))
    } else if m & YAW_RATE == 0 {
        if !t.yaw_rate_radps.is_finite() || t.yaw_rate_radps.abs() > 20.0 {
            return Err("yaw rate is not finite or beyond 20 rad/s".into());
        }
        Some(Yaw::Rate(t.yaw_rate_radps))
    } else {
        None
    };
    // Body frames rotate by the current heading (PX4: BODY_NED = heading-aligned).
    let (s, c) = view.yaw_rad.sin_cos();
    let rot = |v: Vec3| Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z);
    let (p, v) = match t.frame {
        1 => (t.p_m, t.v_mps),
        7 => (view.p_n_m + t.p_m, t.v_mps),
        8 => (view.p_n_m + rot(t.p_m), rot(t.v_mps)),
        9 | 12 => (view.p_n_m + rot(t.p_m), rot(t.v_mps)),
        f => return Err(format!("frame {f} is not supported (use 1, 7, 8 or 9)")),
    };
    if use_p && p.z > 1.0 {
        return Err(format!("position z = {:.1} m is underground", p.z));
    }
    Ok((use_p.then_some(p), use_v.then_some(v), yaw))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::PositionTarget;

    const GCS: Client = Client { peer: 0, sysid: 255, compid: 190 };

    fn commander() -> Commander {
        Commander::new(Params::new(Params::px4(1)), Geo::PX4_DEFAULT)
    }

    fn ground() -> View {
        View { p_n_m: Vec3::new(0.0, 0.0, -0.1), v_n_mps: Vec3::zeros(), yaw_rad: 0.0, on_ground: true, healthy: true }
    }

    fn air(z: f64) -> View {
        View { p_n_m: Vec3::new(0.0, 0.0, z), on_ground: false, ..ground() }
    }

    fn cmd(c: &mut Commander, t: f64, command: u16, params: [f64; 7], view: &View) -> u8 {
        let mut out = Vec::new();
        c.handle(
            t,
            t,
            GCS,
            Inbound::Command(CommandIn { command, params, frame: None, confirmation: 0 }),
            view,
            &mut out,
        );
        let ack = out.iter().find(|r| r.payload.message_id == codec::id::COMMAND_ACK).expect("one ACK");
        assert_eq!(out.iter().filter(|r| r.payload.message_id == codec::id::COMMAND_ACK).count(), 1);
        assert_eq!(ack.dest, super::super::reply::Dest::To(GCS));
        ack.payload.bytes[2]
    }

    const NAN7: [f64; 7] = [f64::NAN; 7];

    fn arm(c: &mut Commander, t: f64, view: &View) -> u8 {
        cmd(c, t, 400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], view)
    }

    fn position_target(mask: u16, p: Vec3, v: Vec3) -> PositionTarget {
        PositionTarget {
            frame: 1,
            type_mask: mask,
            p_m: p,
            v_mps: v,
            a_mps2: Vec3::zeros(),
            yaw_rad: 0.0,
            yaw_rate_radps: 0.0,
        }
    }

    #[test]
    fn boots_in_hold_disarmed_and_unknown_commands_are_unsupported() {
        let mut c = commander();
        assert_eq!((c.mode, c.armed), (FlightMode::Hold, false));
        assert_eq!(cmd(&mut c, 0.0, 31999, NAN7, &ground()), result::UNSUPPORTED);
        let mut out = Vec::new();
        assert_eq!(c.tick(0.0, 0.0, 0.001, &ground(), &mut out), Target::Off);
    }

    #[test]
    fn takeoff_climbs_to_mis_takeoff_alt_then_holds() {
        let mut c = commander();
        assert_eq!(cmd(&mut c, 0.0, 22, NAN7, &ground()), result::TEMPORARILY_REJECTED, "disarmed");
        assert_eq!(arm(&mut c, 0.0, &ground()), result::ACCEPTED);
        assert!(c.just_armed);
        assert_eq!(cmd(&mut c, 0.1, 22, NAN7, &ground()), result::ACCEPTED);
        assert_eq!(c.mode, FlightMode::Takeoff);
        let mut out = Vec::new();
        // The target climbs at MPC_TKO_SPEED toward -2.5 m.
        let Target::Fly { p_n_m: Some(p), v_n_mps: Some(v), .. } = c.tick(0.2, 0.2, 0.1, &ground(), &mut out) else {
            panic!("flying")
        };
        assert!((p.z - (-0.1 - 0.15)).abs() < 1e-9 && (v.z + 1.5).abs() < 1e-9, "{p:?} {v:?}");
        for i in 0..40 {
            c.tick(0.3 + 0.1 * f64::from(i), 0.0, 0.1, &air(-1.0), &mut out);
        }
        c.tick(5.0, 5.0, 0.1, &air(-2.45), &mut out);
        assert_eq!(c.mode, FlightMode::Hold, "after takeoff PX4 holds");
        assert_eq!(c.landed_state(&air(-2.45)), MavLandedState::MAV_LANDED_STATE_IN_AIR);
    }

    #[test]
    fn disarm_in_the_air_needs_force_and_arming_in_the_air_is_denied() {
        let mut c = commander();
        assert_eq!(arm(&mut c, 0.0, &air(-5.0)), result::DENIED, "pre-arm: not landed");
        assert_eq!(arm(&mut c, 0.0, &ground()), result::ACCEPTED);
        assert_eq!(arm(&mut c, 0.1, &ground()), result::ACCEPTED, "idempotent");
        assert_eq!(cmd(&mut c, 0.2, 400, [0.0; 7], &air(-3.0)), result::DENIED);
        assert!(c.armed);
        assert_eq!(cmd(&mut c, 0.3, 400, [0.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0], &air(-3.0)), result::ACCEPTED);
        assert!(!c.armed);
    }

    #[test]
    fn armed_without_takeoff_disarms_after_com_disarm_prflt() {
        let mut c = commander();
        arm(&mut c, 0.0, &ground());
        let mut out = Vec::new();
        let mut t = 0.0;
        while t < 9.9 {
            assert_eq!(c.tick(t, t, 0.01, &ground(), &mut out), Target::Idle);
            t += 0.01;
        }
        assert!(c.armed);
        for _ in 0..20 {
            t += 0.01;
            c.tick(t, t, 0.01, &ground(), &mut out);
        }
        assert!(!c.armed, "COM_DISARM_PRFLT = 10 s");
    }

    #[test]
    fn offboard_needs_a_fresh_setpoint_and_falls_back_to_hold_when_they_stop() {
        let mut c = commander();
        let mut out = Vec::new();
        arm(&mut c, 0.0, &ground());
        assert_eq!(cmd(&mut c, 0.1, 176, [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0], &ground()), result::TEMPORARILY_REJECTED);
        let sp = position_target(0b110111111000, Vec3::new(1.0, 2.0, -3.0), Vec3::zeros());
        c.handle(0.2, 0.2, GCS, Inbound::PositionTarget(sp), &ground(), &mut out);
        assert_eq!(cmd(&mut c, 0.3, 176, [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0], &ground()), result::ACCEPTED);
        let target = c.tick(0.4, 0.4, 0.001, &ground(), &mut out);
        assert!(
            matches!(target, Target::Fly { p_n_m: Some(p), v_n_mps: None, .. } if p == Vec3::new(1.0, 2.0, -3.0)),
            "{target:?}"
        );
        // COM_OF_LOSS_T = 1 s after the last setpoint (at 0.2 s).
        c.tick(1.15, 1.15, 0.001, &air(-3.0), &mut out);
        assert_eq!(c.mode, FlightMode::Offboard);
        out.clear();
        c.tick(1.25, 1.25, 0.001, &air(-3.0), &mut out);
        assert_eq!(c.mode, FlightMode::Hold);
        assert!(out.iter().any(|r| String::from_utf8_lossy(&r.payload.bytes).contains("Offboard signal lost")));
    }

    #[test]
    fn setpoint_masks_frames_and_hostile_values() {
        let view = View { yaw_rad: std::f64::consts::FRAC_PI_2, ..air(-5.0) };
        let ok = |mask, p, v| interpret_setpoint(&position_target(mask, p, v), &view);
        let (p, v, yaw) = ok(2552, Vec3::new(1.0, 2.0, -3.0), Vec3::zeros()).unwrap();
        assert_eq!((p, v, yaw), (Some(Vec3::new(1.0, 2.0, -3.0)), None, Some(Yaw::Angle(0.0))));
        let (p, v, yaw) = ok(2503, Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0)).unwrap();
        assert_eq!((p, v, yaw), (None, Some(Vec3::new(1.0, 0.0, 0.0)), Some(Yaw::Angle(0.0))));
        let (_, _, yaw) = ok(0b010111000111, Vec3::zeros(), Vec3::zeros()).unwrap();
        assert_eq!(yaw, Some(Yaw::Rate(0.0)));
        // BODY_NED velocity rotates with the heading: forward at yaw 90° is east.
        let mut body = position_target(0b110111000111, Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0));
        body.frame = 8;
        let v = interpret_setpoint(&body, &view).unwrap().1.unwrap();
        assert!((v - Vec3::new(0.0, 1.0, 0.0)).norm() < 1e-12, "{v:?}");
        for (mask, p, v) in [
            (0b110111111000, Vec3::new(f64::NAN, 0.0, -1.0), Vec3::zeros()),
            (0b110111111000, Vec3::new(1e9, 0.0, -1.0), Vec3::zeros()),
            (0b110111000111, Vec3::zeros(), Vec3::new(f64::INFINITY, 0.0, 0.0)),
            (0b110111111110, Vec3::zeros(), Vec3::zeros()),
            (0b110000111111, Vec3::zeros(), Vec3::zeros()),
            (0b110111111000, Vec3::new(0.0, 0.0, 50.0), Vec3::zeros()),
        ] {
            assert!(ok(mask, p, v).is_err(), "mask {mask:b} p {p:?} v {v:?}");
        }
    }

    #[test]
    fn a_resend_is_answered_with_the_first_result_without_acting_twice() {
        let mut c = commander();
        arm(&mut c, 0.0, &ground());
        let mut out = Vec::new();
        let takeoff = CommandIn { command: 22, params: NAN7, frame: None, confirmation: 0 };
        c.handle(0.1, 0.1, GCS, Inbound::Command(takeoff.clone()), &ground(), &mut out);
        c.tick(0.2, 0.2, 0.5, &ground(), &mut out);
        let before = c.target_out().unwrap().p_n_m;
        c.handle(0.3, 0.3, GCS, Inbound::Command(CommandIn { confirmation: 1, ..takeoff }), &ground(), &mut out);
        assert_eq!(out.iter().filter(|r| r.payload.message_id == codec::id::COMMAND_ACK).count(), 2);
        assert_eq!(c.target_out().unwrap().p_n_m, before, "the climb did not restart");
    }

    #[test]
    fn gcs_loss_triggers_nav_dll_act_only_when_enabled() {
        let mut c = commander();
        let mut out = Vec::new();
        arm(&mut c, 0.0, &ground());
        c.handle(0.0, 0.0, GCS, Inbound::Heartbeat { mav_type: codec::MAV_TYPE_GCS }, &ground(), &mut out);
        cmd(&mut c, 0.1, 22, NAN7, &ground());
        c.tick(0.5, 0.5, 0.01, &air(-1.0), &mut out);
        c.tick(11.0, 11.0, 0.01, &air(-2.5), &mut out);
        assert_ne!(c.mode, FlightMode::Return, "NAV_DLL_ACT = 0: only a STATUSTEXT");
        let mut c = commander();
        let i = c.params.index_of("NAV_DLL_ACT").unwrap();
        c.params.set(i, 2.0).unwrap();
        arm(&mut c, 0.0, &ground());
        c.handle(0.0, 0.0, GCS, Inbound::Heartbeat { mav_type: codec::MAV_TYPE_GCS }, &ground(), &mut out);
        cmd(&mut c, 0.1, 22, NAN7, &ground());
        c.tick(0.5, 0.5, 0.01, &air(-1.0), &mut out);
        c.tick(9.0, 9.0, 0.01, &air(-2.5), &mut out);
        assert_ne!(c.mode, FlightMode::Return);
        c.tick(10.2, 10.2, 0.01, &air(-2.5), &mut out);
        assert_eq!(c.mode, FlightMode::Return, "COM_DL_LOSS_T = 10 s after the last GCS heartbeat");
    }

    /// A vehicle that is wherever the target puts it (no dynamics): the commander's sequencing alone.
    fn fly_ideal(c: &mut Commander, seconds: f64, view: &mut View, out: &mut Vec<Reply>, t: &mut f64) {
        let dt = 0.02;
        let end = *t + seconds;
        while *t < end && c.armed {
            if let Target::Fly { p_n_m: Some(p), .. } = c.tick(*t, *t, dt, view, out) {
                view.p_n_m = Vec3::new(p.x, p.y, p.z.min(-0.1));
                view.on_ground = p.z >= -0.1;
            } else {
                c.tick(*t, *t, dt, view, out);
            }
            *t += dt;
        }
    }

    fn reached(out: &[Reply]) -> Vec<u16> {
        out.iter()
            .filter(|r| r.payload.message_id == 46)
            .map(|r| u16::from_le_bytes([r.payload.bytes[0], r.payload.bytes.get(1).copied().unwrap_or(0)]))
            .collect()
    }

    #[test]
    fn a_mission_with_takeoff_jump_and_land_is_flown_in_order() {
        let local = |seq: u16, command: u16, x: f64, y: f64, z: f32, params: [f32; 4]| MissionItem {
            seq,
            command,
            frame: 1,
            current: 0,
            autocontinue: 1,
            params,
            x: (x * 1e4) as i32,
            y: (y * 1e4) as i32,
            z,
            mission_type: 0,
        };
        let mut c = commander();
        c.mission.items = vec![
            MissionItem { frame: 3, z: 5.0, ..local(0, 22, 0.0, 0.0, 5.0, [0.0; 4]) },
            local(1, 16, 5.0, 0.0, -5.0, [0.0, 0.3, 0.0, f32::NAN]),
            local(2, 16, 5.0, 5.0, -5.0, [1.0, 0.3, 0.0, f32::NAN]), // 1 s hold
            local(3, 177, 0.0, 0.0, 0.0, [1.0, 1.0, 0.0, 0.0]),      // jump to 1, once
            local(4, 21, 0.0, 0.0, 0.0, [0.0; 4]),
        ];
        let mut view = ground();
        let mut out = Vec::new();
        assert_eq!(cmd(&mut c, 0.0, 176, [1.0, 4.0, 4.0, 0.0, 0.0, 0.0, 0.0], &view), result::ACCEPTED);
        assert_eq!(arm(&mut c, 0.0, &view), result::ACCEPTED);
        let mut t = 0.0;
        fly_ideal(&mut c, 120.0, &mut view, &mut out, &mut t);
        assert_eq!(reached(&out), [0, 1, 2, 1, 2, 4], "takeoff, two corners, the jump back once, land");
        assert!(!c.armed, "disarmed after landing");
        assert_eq!(c.snapshot_mission().2, MissionState::MISSION_STATE_COMPLETE);
        assert!((view.p_n_m - Vec3::new(0.0, 0.0, -0.1)).norm() < 1e-6, "{:?}", view.p_n_m);
    }

    #[test]
    fn return_climbs_flies_home_and_lands() {
        let mut c = commander();
        let i = c.params.index_of("RTL_RETURN_ALT").unwrap();
        c.params.set(i, 20.0).unwrap();
        let mut view = ground();
        let mut out = Vec::new();
        arm(&mut c, 0.0, &view);
        cmd(&mut c, 0.0, 22, NAN7, &view);
        let mut t = 0.0;
        fly_ideal(&mut c, 5.0, &mut view, &mut out, &mut t);
        view.p_n_m = Vec3::new(30.0, -40.0, -2.5); // somewhere else
        cmd(&mut c, t, 20, NAN7, &view);
        let mut top = 0.0f64;
        while c.armed && t < 200.0 {
            fly_ideal(&mut c, 0.1, &mut view, &mut out, &mut t);
            top = top.max(-view.p_n_m.z);
        }
        assert!((top - 20.0).abs() < 1e-6, "climbed to RTL_RETURN_ALT: {top}");
        assert!((view.p_n_m - Vec3::new(0.0, 0.0, -0.1)).norm() < 1e-6, "{:?}", view.p_n_m);
        assert!(!c.armed);
    }

    #[test]
    fn position_mode_flies_the_sticks_and_holds_when_released() {
        let mut c = commander();
        let mut out = Vec::new();
        arm(&mut c, 0.0, &ground());
        cmd(&mut c, 0.0, 22, NAN7, &ground());
        c.tick(0.5, 0.5, 0.01, &air(-1.0), &mut out);
        c.tick(20.0, 20.0, 0.01, &air(-2.5), &mut out);
        cmd(&mut c, 20.0, 176, [1.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0], &air(-2.5));
        assert_eq!(c.mode, FlightMode::Position);
        let east = View { yaw_rad: std::f64::consts::FRAC_PI_2, ..air(-2.5) };
        c.handle(20.0, 20.0, GCS, Inbound::ManualControl { x: 500, y: 0, z: 500, r: 0 }, &east, &mut out);
        let Target::Fly { v_n_mps: Some(v), p_n_m: None, .. } = c.tick(20.1, 20.1, 0.01, &east, &mut out) else {
            panic!()
        };
        assert!((v - Vec3::new(0.0, 6.0, 0.0)).norm() < 1e-9, "half stick forward, heading east: {v:?}");
        c.handle(20.2, 20.2, GCS, Inbound::ManualControl { x: 10, y: -20, z: 510, r: 0 }, &east, &mut out);
        let held = Vec3::new(3.0, 4.0, -2.5);
        let Target::Fly { p_n_m: Some(p), .. } = c.tick(20.3, 20.3, 0.01, &View { p_n_m: held, ..east }, &mut out)
        else {
            panic!()
        };
        assert!((p - held).norm() < 1e-9, "centred sticks hold: {p:?}");
    }

    #[test]
    fn geo_round_trips_and_home_parses() {
        let home = Geo::parse("47.397742, 8.545594, 488").unwrap();
        let p = home.to_ned(47.3978, 8.5457, 500.0);
        let (lat, lon, alt) = home.from_ned(&p);
        assert!((lat - 47.3978).abs() < 1e-12 && (lon - 8.5457).abs() < 1e-12 && (alt - 500.0).abs() < 1e-9);
        assert!((p.z + 12.0).abs() < 1e-9);
        assert!(Geo::parse("91,0,0").unwrap_err().contains("outside"));
        assert!(Geo::parse("a,b,c").unwrap_err().contains("latitude"));
    }
}

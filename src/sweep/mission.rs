//! QGroundControl mission files (`.plan`, QGC's JSON format) as a sweep flies them: the file's
//! simple items become the MAVLink mission items a QGC upload would send, and the vehicle's own
//! commander flies them (take-off, waypoints, loiter, speed changes, return, land).
//!
//! Read from the file: `fileType` ("Plan"), `mission.plannedHomePosition` ([lat, lon, alt AMSL]) and
//! `mission.items`, each a `SimpleItem` with `command`, `frame`, `params` (7 values; null = NaN) and
//! `autoContinue`. Complex items (surveys, corridor and structure scans) and commands the vehicle
//! does not fly are errors naming the item.

use super::judge::{Judge, Metrics, Outcome};
use crate::autopilot::Estimate;
use crate::link::codec::mission::{MissionCommand, MissionItem};
use crate::link::codec::{Command, Request, VehicleCommand};
use crate::link::FlightMode;
use crate::math::{yaw_rad, Vec3};
use crate::physics::{Model, State, DT_S, MAX_ROTORS};
use crate::simulation::{SimConfig, Simulation};
use crate::vehicle::commander::{BatteryView, Commander, EstimateHealth, Event, Geo, Now, Target, Throttle, View};
use crate::vehicle::control::{CascadeController, Controller};
use crate::vehicle::params::Params;
use crate::vehicle::reply::Client;
use serde_json::Value as Json;
use std::path::Path;

/// The mission commands a sweep flies (MAV_CMD ids and names).
pub const FLOWN_COMMANDS: [(u16, &str); 8] = [
    (16, "NAV_WAYPOINT"),
    (17, "NAV_LOITER_UNLIM"),
    (19, "NAV_LOITER_TIME"),
    (20, "NAV_RETURN_TO_LAUNCH"),
    (21, "NAV_LAND"),
    (22, "NAV_TAKEOFF"),
    (93, "NAV_DELAY"),
    (178, "DO_CHANGE_SPEED"),
];
/// Frames: MAV_FRAME_GLOBAL (AMSL), MISSION (no position), GLOBAL_RELATIVE_ALT, and their _INT forms.
const FRAMES: [u8; 5] = [0, 2, 3, 5, 6];

/// A bad mission file: which file, which item or key, what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {key}: {message}")]
pub struct MissionError {
    pub file: String,
    /// JSON path, e.g. `mission.items[3].command`.
    pub key: String,
    pub message: String,
}

/// A mission to fly: where home is and the items, as uploaded.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    pub file: String,
    /// Latitude, longitude (deg) and altitude AMSL (m) of home (the take-off point).
    pub home: [f64; 3],
    pub items: Vec<MissionItem>,
}

impl Mission {
    pub fn load(path: &Path) -> Result<Mission, MissionError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| MissionError {
            file: file.clone(),
            key: "file".into(),
            message: format!("cannot read: {e}"),
        })?;
        Mission::from_json_str(&text, &file)
    }

    pub fn from_json_str(text: &str, file: &str) -> Result<Mission, MissionError> {
        let err = |key: &str, message: String| MissionError { file: file.into(), key: key.into(), message };
        let root: Json = serde_json::from_str(text).map_err(|e| err("file", format!("not JSON: {e}")))?;
        if root.get("fileType").and_then(Json::as_str) != Some("Plan") {
            return Err(err("fileType", "expected \"Plan\" (a QGroundControl .plan file)".into()));
        }
        let mission = root.get("mission").ok_or_else(|| err("mission", "missing".into()))?;
        let home = mission
            .get("plannedHomePosition")
            .and_then(Json::as_array)
            .filter(|a| a.len() == 3)
            .and_then(|a| a.iter().map(Json::as_f64).collect::<Option<Vec<f64>>>())
            .ok_or_else(|| err("mission.plannedHomePosition", "expected [latitude, longitude, altitude]".into()))?;
        let items = mission
            .get("items")
            .and_then(Json::as_array)
            .ok_or_else(|| err("mission.items", "expected a list of items".into()))?;
        if items.is_empty() {
            return Err(err("mission.items", "the mission has no items".into()));
        }
        let mut out = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let key = |field: &str| format!("mission.items[{i}]{field}");
            let kind = item.get("type").and_then(Json::as_str).unwrap_or("");
            if kind != "SimpleItem" {
                let what = item.get("complexItemType").and_then(Json::as_str).unwrap_or(kind);
                return Err(err(&key(".type"), format!("`{what}` items are not supported (simple items only)")));
            }
            let command = item
                .get("command")
                .and_then(Json::as_u64)
                .and_then(|c| u16::try_from(c).ok())
                .ok_or_else(|| err(&key(".command"), "expected a MAV_CMD number".into()))?;
            if !FLOWN_COMMANDS.iter().any(|(c, _)| *c == command) {
                let names: Vec<String> = FLOWN_COMMANDS.iter().map(|(c, n)| format!("{c} {n}")).collect();
                return Err(err(
                    &key(".command"),
                    format!("command {command} is not supported (supported: {})", names.join(", ")),
                ));
            }
            let frame = item
                .get("frame")
                .and_then(Json::as_u64)
                .and_then(|f| u8::try_from(f).ok())
                .filter(|f| FRAMES.contains(f))
                .ok_or_else(|| {
                    err(&key(".frame"), "expected frame 0 (global AMSL), 2 (mission) or 3 (relative altitude)".into())
                })?;
            let params = item
                .get("params")
                .and_then(Json::as_array)
                .filter(|p| p.len() == 7)
                .ok_or_else(|| err(&key(".params"), "expected 7 values".into()))?;
            let mut p = [f64::NAN; 7];
            for (j, v) in params.iter().enumerate() {
                p[j] = match v {
                    Json::Null => f64::NAN,
                    v => {
                        v.as_f64().ok_or_else(|| err(&key(&format!(".params[{j}]")), format!("{v} is not a number")))?
                    }
                };
            }
            let positioned = frame != 2 && matches!(command, 16 | 17 | 19 | 21 | 22);
            if positioned && !(p[4].is_finite() && p[5].is_finite() && p[4].abs() <= 90.0 && p[5].abs() <= 180.0) {
                return Err(err(&key(".params"), "latitude and longitude (params 5 and 6) must be given".into()));
            }
            if positioned && !p[6].is_finite() && command != 21 {
                return Err(err(&key(".params[6]"), "the altitude must be given".into()));
            }
            let autocontinue = item.get("autoContinue").and_then(Json::as_bool).unwrap_or(true);
            let positive = |x: f64| (x.is_finite() && x > 0.0).then_some(x);
            let yaw_deg = p[3].is_finite().then_some(p[3]);
            let what = match command {
                16 => MissionCommand::Waypoint { hold_s: p[0].max(0.0), accept_radius_m: positive(p[1]), yaw_deg },
                17 => MissionCommand::LoiterUnlimited { yaw_deg },
                19 => MissionCommand::LoiterTime { hold_s: p[0].max(0.0), accept_radius_m: positive(p[1]), yaw_deg },
                20 => MissionCommand::ReturnToLaunch,
                21 => MissionCommand::Land { accept_radius_m: None },
                22 => MissionCommand::Takeoff,
                93 => MissionCommand::Delay { seconds: p[0].max(0.0) },
                _ => MissionCommand::ChangeSpeed { speed_mps: positive(p[1]) },
            };
            let degrees_e7 = |x: f64| if x.is_finite() { (x * 1e7).round() as i32 } else { 0 };
            let mut item = MissionItem::new(i as u16, what, frame, degrees_e7(p[4]), degrees_e7(p[5]), p[6] as f32);
            item.current = u8::from(i == 0);
            item.autocontinue = u8::from(autocontinue);
            out.push(item);
        }
        Ok(Mission { file: file.into(), home: [home[0], home[1], home[2]], items: out })
    }
}

/// Flies `mission` as the SITL vehicle does, without its sockets: the vehicle's commander (the
/// mission loaded as an upload stores it, then arm and MISSION_START as a ground station sends
/// them), the autopilot behind the vehicle's controller seam, and the simulated vehicle (physics in
/// its wind and turbulence, the run's rotor failure at its time), one 1 ms step at a time. `observe` sees every state. Judged as a scenario is; the
/// mission is done when the vehicle has landed and disarmed, or when it loiters after its last
/// item.
pub fn fly_observed(
    plan: &super::Plan,
    spec: &super::RunSpec,
    model: &Model,
    mission: &Mission,
    mut observe: impl FnMut(&State),
) -> Metrics {
    let mut controller = CascadeController::new(model, &spec.autopilot);
    let origin = Geo { lat_deg: mission.home[0], lon_deg: mission.home[1], alt_amsl_m: mission.home[2] };
    let mut commander = Commander::new(Params::new(1, controller.params()), origin);
    commander.mission.items = mission.items.clone();
    let start = State::at_rest(Vec3::zeros(), 0.0, model.gear_height_m);
    let mut vehicle = Simulation::new(model, start, &SimConfig::new(plan.sensors, spec.seed), DT_S);
    if let Some(failure) = &spec.failure {
        vehicle.schedule(&[failure.scheduled()]);
    }
    let mut judge = Judge::new(plan.limits, Vec3::zeros(), 0.0, model);
    let idle_radps = 0.3 * model.hover_speed_radps();
    let ground_station = Client { peer: crate::link::PeerId { link: 0, peer: 0 }, sysid: 255, compid: 190 };
    let mut replies = Vec::new();
    // The land detector reads the throttle last commanded.
    let mut throttle = Throttle { now: 0.0, ..controller.throttle() };
    let view = |s: &State, throttle: Throttle, motor_failures: u16| View {
        p_n_m: s.p_n_m,
        v_n_mps: s.v_n_mps(),
        yaw_rad: yaw_rad(&s.q_nb),
        w_b_radps: s.w_b_radps,
        on_ground: s.on_ground,
        healthy: s.is_finite(),
        throttle,
        battery: BatteryView::FULL,
        estimate: EstimateHealth::GOOD,
        motor_failures,
        gnss_p_n_m: Some(s.p_n_m),
    };
    for command in [VehicleCommand::Arm { force: false }, VehicleCommand::MissionStart { first_item: None }] {
        let request = Request::Command(Command::new(command));
        let events =
            commander.handle(Now::at(0.0), ground_station, request, &view(vehicle.state(), throttle, 0), &mut replies);
        if events.contains(&Event::Armed) {
            controller.reset();
        }
    }
    if !commander.armed() {
        return Metrics::not_flown(Outcome::Invalid, format!("{}: the vehicle refused to arm", mission.file));
    }
    let n = model.rotor_count;
    let steps = (plan.limits.timeout_s / DT_S).round() as u64;
    for k in 0..=steps {
        let state = *vehicle.state();
        let t_s = k as f64 * DT_S;
        observe(&state);
        replies.clear();
        let tick =
            commander.tick(Now::at(t_s), DT_S, &view(&state, throttle, controller.detected_rotors()), &mut replies);
        if let Some(esc) = vehicle.readings().esc_radps {
            controller.sense_rotors(&esc);
        }
        // Ideal sensors: the autopilot flies on the truth.
        let estimate = Estimate::from_state(&state);
        let mut setpoint = None;
        let mut command = [0.0; MAX_ROTORS];
        match tick.target {
            Target::Off => throttle.now = 0.0,
            Target::Idle => {
                command[..n].fill(idle_radps);
                throttle.now = idle_radps / model.rotor_max_radps;
            }
            Target::Fly { p_n_m, .. } => {
                setpoint = p_n_m;
                command = controller.update(&tick.target, &estimate, DT_S);
                throttle.now = controller.throttle().now;
            }
            Target::Altitude(_) | Target::Attitude { .. } => {
                command = controller.update(&tick.target, &estimate, DT_S);
                throttle.now = controller.throttle().now;
            }
        }
        if judge.add(&state, setpoint.as_ref(), &command[..n]).is_break() {
            let (outcome, reason) = judge.ended.clone().expect("ended");
            return judge.metrics(outcome, reason, None);
        }
        for event in &tick.events {
            match event {
                Event::Armed => controller.reset(),
                Event::Disarmed if judge.took_off => return judge.metrics(Outcome::Landed, String::new(), Some(t_s)),
                Event::Disarmed => return judge.metrics(Outcome::Landed, "disarmed before it took off".into(), None),
                Event::ModeChanged(FlightMode::Hold) if judge.took_off && !state.on_ground => {
                    return judge.metrics(Outcome::Completed, "loitering after the last item".into(), Some(t_s))
                }
                Event::Terminated => {
                    return judge.metrics(Outcome::Crashed, format!("flight terminated at t = {t_s:.2} s"), None)
                }
                _ => {}
            }
        }
        if k == steps {
            break;
        }
        if let Err(e) = vehicle.step(&command) {
            return judge.metrics(Outcome::Diverged, e.to_string(), None);
        }
    }
    let reason = format!("not landed after {} s (mode {:?})", plan.limits.timeout_s, commander.mode());
    judge.metrics(Outcome::Timeout, reason, None)
}

/// [`fly_observed`] without an observer.
pub fn fly(plan: &super::Plan, spec: &super::RunSpec, model: &Model, mission: &Mission) -> Metrics {
    fly_observed(plan, spec, model, mission, |_| {})
}

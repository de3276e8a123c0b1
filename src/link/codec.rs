//! The pure MAVLink codec: frames -> a small [`Inbound`] enum the vehicle understands, and the
//! vehicle's [`Snapshot`] and replies -> payloads. No sockets, no clocks.
//!
//! Commands and mission items are decoded from the payload bytes rather than through the generated
//! structs, because those refuse command ids and frames their enums do not list — and an unknown
//! command must still get its COMMAND_ACK UNSUPPORTED (design/mavlink.md §3.2).

// Clients still send and expect SET_MODE, MISSION_REQUEST, MISSION_SET_CURRENT, PING and
// PROTOCOL_VERSION (design/mavlink.md §2); the dialect marks them deprecated.
#![allow(deprecated)]

use super::wire::{Frame, Payload};
use crate::math::Vec3;
use mavlink::dialects::common::*;
use mavlink::types::CharArray;

/// MAV_TYPE_GCS: heartbeats of this type count as "a ground station is connected".
pub const MAV_TYPE_GCS: u8 = 6;

/// The message ids the vehicle can stream or send on request.
pub mod id {
    pub const HEARTBEAT: u32 = 0;
    pub const SYS_STATUS: u32 = 1;
    pub const SYSTEM_TIME: u32 = 2;
    pub const GPS_RAW_INT: u32 = 24;
    pub const ATTITUDE: u32 = 30;
    pub const ATTITUDE_QUATERNION: u32 = 31;
    pub const LOCAL_POSITION_NED: u32 = 32;
    pub const GLOBAL_POSITION_INT: u32 = 33;
    pub const SERVO_OUTPUT_RAW: u32 = 36;
    pub const MISSION_CURRENT: u32 = 42;
    pub const VFR_HUD: u32 = 74;
    pub const POSITION_TARGET_LOCAL_NED: u32 = 85;
    pub const BATTERY_STATUS: u32 = 147;
    pub const AUTOPILOT_VERSION: u32 = 148;
    pub const HOME_POSITION: u32 = 242;
    pub const EXTENDED_SYS_STATE: u32 = 245;
    pub const PROTOCOL_VERSION: u32 = 300;
    pub const COMMAND_LONG: u32 = 76;
    pub const COMMAND_INT: u32 = 75;
    pub const COMMAND_ACK: u32 = 77;
    pub const MISSION_ITEM: u32 = 39;
    pub const MISSION_ITEM_INT: u32 = 73;
    /// Every id `stream_payload` can build from a snapshot.
    pub const STREAMABLE: [u32; 16] = [
        HEARTBEAT,
        SYS_STATUS,
        SYSTEM_TIME,
        GPS_RAW_INT,
        ATTITUDE,
        ATTITUDE_QUATERNION,
        LOCAL_POSITION_NED,
        GLOBAL_POSITION_INT,
        SERVO_OUTPUT_RAW,
        MISSION_CURRENT,
        VFR_HUD,
        POSITION_TARGET_LOCAL_NED,
        BATTERY_STATUS,
        AUTOPILOT_VERSION,
        HOME_POSITION,
        EXTENDED_SYS_STATE,
    ];
}

/// A COMMAND_LONG or COMMAND_INT, with the raw command id.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandIn {
    pub command: u16,
    /// param1..param7; for COMMAND_INT, params 5/6 are `x`/`y` as sent (lat/lon·1e7 or local
    /// cm... see `frame`) converted to f64, and 7 is `z`.
    pub params: [f64; 7],
    /// Some(frame) for COMMAND_INT; None for COMMAND_LONG.
    pub frame: Option<u8>,
    pub confirmation: u8,
}

impl CommandIn {
    pub fn is_int(&self) -> bool {
        self.frame.is_some()
    }
    /// Latitude and longitude of params 5/6 in degrees, whichever message carried them.
    pub fn lat_lon_deg(&self) -> (f64, f64) {
        if self.is_int() {
            (self.params[4] * 1e-7, self.params[5] * 1e-7)
        } else {
            (self.params[4], self.params[5])
        }
    }
}

/// A mission item, as stored (MISSION_ITEM_INT form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionItem {
    pub seq: u16,
    pub command: u16,
    pub frame: u8,
    pub current: u8,
    pub autocontinue: u8,
    pub params: [f32; 4],
    /// Latitude·1e7 (or local x·1e4 for local frames), as in MISSION_ITEM_INT.
    pub x: i32,
    pub y: i32,
    pub z: f32,
    pub mission_type: u8,
}

/// SET_POSITION_TARGET_LOCAL_NED, fields as sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionTarget {
    pub frame: u8,
    pub type_mask: u16,
    pub p_m: Vec3,
    pub v_mps: Vec3,
    pub a_mps2: Vec3,
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
}

/// What a frame asks of the vehicle (already filtered to frames addressed to it).
#[derive(Debug, Clone, PartialEq)]
pub enum Inbound {
    Heartbeat {
        mav_type: u8,
    },
    Command(CommandIn),
    SetMode {
        base_mode: u8,
        custom_mode: u32,
    },
    ParamRequestList,
    ParamRequestRead {
        name: Option<String>,
        index: i16,
    },
    ParamSet {
        name: String,
        value: f32,
        param_type: u8,
    },
    MissionCount {
        count: u16,
        mission_type: u8,
        opaque_id: u32,
    },
    MissionItem(MissionItem),
    MissionRequest {
        seq: u16,
        mission_type: u8,
    },
    MissionRequestList {
        mission_type: u8,
    },
    MissionAck {
        result: u8,
        mission_type: u8,
    },
    MissionClearAll {
        mission_type: u8,
    },
    MissionSetCurrent {
        seq: u16,
    },
    PositionTarget(PositionTarget),
    Ping {
        seq: u32,
        time_usec: u64,
    },
    Timesync {
        tc1: i64,
        ts1: i64,
    },
    /// MANUAL_CONTROL sticks (QGC's virtual joystick): x pitch, y roll, r yaw in −1000..1000, z
    /// throttle 0..1000 (500 = centre).
    ManualControl {
        x: i16,
        y: i16,
        z: i16,
        r: i16,
    },
    /// MAVLink-FTP request (answered with a NAK: the vehicle has no file system).
    Ftp {
        request: Vec<u8>,
    },
    /// Anything else addressed to the vehicle: ignored without reply.
    Other(u32),
}

fn f32_at(p: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([p[at], p[at + 1], p[at + 2], p[at + 3]])
}
fn i32_at(p: &[u8], at: usize) -> i32 {
    i32::from_le_bytes([p[at], p[at + 1], p[at + 2], p[at + 3]])
}
fn u16_at(p: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([p[at], p[at + 1]])
}

/// The payload zero-filled to `len` (MAVLink 2 truncates trailing zeros).
fn padded(payload: &[u8], len: usize) -> Vec<u8> {
    let mut p = payload.to_vec();
    if p.len() < len {
        p.resize(len, 0);
    }
    p
}

fn addressed(target_system: u8, target_component: u8, sysid: u8, compid: u8) -> bool {
    (target_system == 0 || target_system == sysid) && (target_component == 0 || target_component == compid)
}

fn name_of(id: &CharArray<16>) -> String {
    id.to_str().unwrap_or("").trim_end_matches('\0').to_string()
}

/// Decodes one frame for the vehicle `sysid`/`compid`; None when it is not addressed to it or
/// cannot be decoded (the caller counts those).
pub fn decode(frame: &Frame, sysid: u8, compid: u8) -> Option<Inbound> {
    let p = &frame.payload;
    match frame.message_id {
        id::COMMAND_LONG => {
            let p = padded(p, 33);
            if !addressed(p[30], p[31], sysid, compid) {
                return None;
            }
            let mut params = [0.0; 7];
            for (i, v) in params.iter_mut().enumerate() {
                *v = f64::from(f32_at(&p, 4 * i));
            }
            Some(Inbound::Command(CommandIn { command: u16_at(&p, 28), params, frame: None, confirmation: p[32] }))
        }
        id::COMMAND_INT => {
            let p = padded(p, 35);
            if !addressed(p[30], p[31], sysid, compid) {
                return None;
            }
            let params = [
                f64::from(f32_at(&p, 0)),
                f64::from(f32_at(&p, 4)),
                f64::from(f32_at(&p, 8)),
                f64::from(f32_at(&p, 12)),
                f64::from(i32_at(&p, 16)),
                f64::from(i32_at(&p, 20)),
                f64::from(f32_at(&p, 24)),
            ];
            Some(Inbound::Command(CommandIn { command: u16_at(&p, 28), params, frame: Some(p[32]), confirmation: 0 }))
        }
        id::MISSION_ITEM_INT | id::MISSION_ITEM => {
            let p = padded(p, 38);
            if !addressed(p[32], p[33], sysid, compid) {
                return None;
            }
            let (x, y) = if frame.message_id == id::MISSION_ITEM_INT {
                (i32_at(&p, 16), i32_at(&p, 20))
            } else {
                let frame_id = p[34];
                let scale = if is_global_frame(frame_id) { 1e7 } else { 1e4 };
                ((f64::from(f32_at(&p, 16)) * scale).round() as i32, (f64::from(f32_at(&p, 20)) * scale).round() as i32)
            };
            Some(Inbound::MissionItem(MissionItem {
                params: [f32_at(&p, 0), f32_at(&p, 4), f32_at(&p, 8), f32_at(&p, 12)],
                x,
                y,
                z: f32_at(&p, 24),
                seq: u16_at(&p, 28),
                command: u16_at(&p, 30),
                frame: p[34],
                current: p[35],
                autocontinue: p[36],
                mission_type: p[37],
            }))
        }
        _ => decode_generated(frame, sysid, compid),
    }
}

fn decode_generated(frame: &Frame, sysid: u8, compid: u8) -> Option<Inbound> {
    let message = frame.message().ok()?;
    let to_me = |ts: u8, tc: u8| addressed(ts, tc, sysid, compid);
    Some(match message {
        MavMessage::HEARTBEAT(h) => Inbound::Heartbeat { mav_type: h.mavtype as u8 },
        MavMessage::SET_MODE(m) if m.target_system == 0 || m.target_system == sysid => {
            Inbound::SetMode { base_mode: m.base_mode.bits(), custom_mode: m.custom_mode }
        }
        MavMessage::PARAM_REQUEST_LIST(m) if to_me(m.target_system, m.target_component) => Inbound::ParamRequestList,
        MavMessage::PARAM_REQUEST_READ(m) if to_me(m.target_system, m.target_component) => {
            let name = name_of(&m.param_id);
            Inbound::ParamRequestRead { name: (m.param_index < 0).then_some(name), index: m.param_index }
        }
        MavMessage::PARAM_SET(m) if to_me(m.target_system, m.target_component) => {
            Inbound::ParamSet { name: name_of(&m.param_id), value: m.param_value, param_type: m.param_type as u8 }
        }
        MavMessage::MISSION_COUNT(m) if to_me(m.target_system, m.target_component) => {
            Inbound::MissionCount { count: m.count, mission_type: m.mission_type as u8, opaque_id: m.opaque_id }
        }
        MavMessage::MISSION_REQUEST_INT(m) if to_me(m.target_system, m.target_component) => {
            Inbound::MissionRequest { seq: m.seq, mission_type: m.mission_type as u8 }
        }
        MavMessage::MISSION_REQUEST(m) if to_me(m.target_system, m.target_component) => {
            Inbound::MissionRequest { seq: m.seq, mission_type: m.mission_type as u8 }
        }
        MavMessage::MISSION_REQUEST_LIST(m) if to_me(m.target_system, m.target_component) => {
            Inbound::MissionRequestList { mission_type: m.mission_type as u8 }
        }
        MavMessage::MISSION_ACK(m) if to_me(m.target_system, m.target_component) => {
            Inbound::MissionAck { result: m.mavtype as u8, mission_type: m.mission_type as u8 }
        }
        MavMessage::MISSION_CLEAR_ALL(m) if to_me(m.target_system, m.target_component) => {
            Inbound::MissionClearAll { mission_type: m.mission_type as u8 }
        }
        MavMessage::MISSION_SET_CURRENT(m) if to_me(m.target_system, m.target_component) => {
            Inbound::MissionSetCurrent { seq: m.seq }
        }
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) if to_me(m.target_system, m.target_component) => {
            Inbound::PositionTarget(PositionTarget {
                frame: m.coordinate_frame as u8,
                type_mask: m.type_mask.bits(),
                p_m: Vec3::new(m.x.into(), m.y.into(), m.z.into()),
                v_mps: Vec3::new(m.vx.into(), m.vy.into(), m.vz.into()),
                a_mps2: Vec3::new(m.afx.into(), m.afy.into(), m.afz.into()),
                yaw_rad: m.yaw.into(),
                yaw_rate_radps: m.yaw_rate.into(),
            })
        }
        // A PING with a target is an answer to someone's ping, not a request.
        MavMessage::PING(m) if m.target_system == 0 => Inbound::Ping { seq: m.seq, time_usec: m.time_usec },
        MavMessage::TIMESYNC(m) if m.tc1 == 0 => Inbound::Timesync { tc1: m.tc1, ts1: m.ts1 },
        MavMessage::MANUAL_CONTROL(m) if m.target == 0 || m.target == sysid => {
            Inbound::ManualControl { x: m.x, y: m.y, z: m.z, r: m.r }
        }
        MavMessage::FILE_TRANSFER_PROTOCOL(m) if to_me(m.target_system, m.target_component) => {
            Inbound::Ftp { request: m.payload.to_vec() }
        }
        other => Inbound::Other(mavlink::Message::message_id(&other)),
    })
}

/// Global frames (lat/lon): 0/5 AMSL, 3/6 relative to home, 10/11 terrain.
pub fn is_global_frame(frame: u8) -> bool {
    matches!(frame, 0 | 3 | 5 | 6 | 10 | 11)
}

// ------------------------------------------------------------------------------------------------
// Outgoing.

/// Everything the telemetry streams report, taken from the vehicle once per send.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Snapshot {
    pub time_boot_ms: u32,
    pub time_unix_us: u64,
    pub mav_type: u8,
    pub custom_mode: u32,
    pub armed: bool,
    /// MAV_STATE: 3 standby, 4 active, 5 critical.
    pub system_status: u8,
    pub p_n_m: Vec3,
    pub v_n_mps: Vec3,
    /// roll, pitch, yaw, rad.
    pub rpy_rad: Vec3,
    /// (w, x, y, z).
    pub q_nb_wxyz: [f64; 4],
    pub w_b_radps: Vec3,
    /// Geodetic position: lat, lon (deg), alt AMSL (m).
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_amsl_m: f64,
    pub home_lat_deg: f64,
    pub home_lon_deg: f64,
    pub home_alt_amsl_m: f64,
    /// Home position in the local frame (NED), m.
    pub home_p_n_m: Vec3,
    pub landed_state: MavLandedState,
    pub prearm_ok: bool,
    pub battery_v: f64,
    pub battery_remaining_pct: i8,
    /// Throttle 0..100 (mean rotor speed over the maximum).
    pub throttle_pct: u16,
    /// Rotor outputs as PWM 1000..2000 (speed / ω_max), one per rotor.
    pub rotor_pwm: Vec<u16>,
    pub mission_seq: u16,
    pub mission_total: u16,
    pub mission_state: MissionState,
    /// The offboard/auto target, when one is active.
    pub target: Option<PositionTargetOut>,
    pub sysid: u8,
}

/// What POSITION_TARGET_LOCAL_NED reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionTargetOut {
    pub type_mask: u16,
    pub p_n_m: Vec3,
    pub v_n_mps: Vec3,
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
}

const SENSORS: MavSysStatusSensor = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_YAW_POSITION)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_BATTERY)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_AHRS);

/// HEARTBEAT for a snapshot (PX4 identity, SPEC §9).
pub fn heartbeat(s: &Snapshot) -> MavMessage {
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
    if s.armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: s.custom_mode,
        mavtype: num_mav_type(s.mav_type),
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: base,
        system_status: match s.system_status {
            4 => MavState::MAV_STATE_ACTIVE,
            5 => MavState::MAV_STATE_CRITICAL,
            _ => MavState::MAV_STATE_STANDBY,
        },
        mavlink_version: 3,
    })
}

fn num_mav_type(t: u8) -> MavType {
    match t {
        2 => MavType::MAV_TYPE_QUADROTOR,
        13 => MavType::MAV_TYPE_HEXAROTOR,
        _ => MavType::MAV_TYPE_OCTOROTOR,
    }
}

/// `flight_sw_version`: 1.15.0 official, PX4's encoding (major<<24 | minor<<16 | patch<<8 | type).
pub const FLIGHT_SW_VERSION: u32 = (1 << 24) | (15 << 16) | 0xFF;

/// The capability bits the vehicle honours (design/mavlink.md §2.4): no FTP, no fence/rally, no
/// global or attitude setpoints.
pub fn capabilities() -> MavProtocolCapability {
    MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
}

fn lat_lon_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

fn clamp_i16(x: f64) -> i16 {
    x.round().clamp(i16::MIN as f64, i16::MAX as f64) as i16
}

/// The telemetry message `message_id` from a snapshot; None when that id is not streamable
/// (or, for POSITION_TARGET_LOCAL_NED, when no target is active).
pub fn stream_payload(message_id: u32, s: &Snapshot) -> Option<Payload> {
    let t = s.time_boot_ms;
    let f = |x: f64| x as f32;
    let message = match message_id {
        id::HEARTBEAT => heartbeat(s),
        id::SYS_STATUS => {
            let mut health = SENSORS;
            if s.prearm_ok {
                health |= MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
            }
            let present = SENSORS | MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
            MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: present,
                onboard_control_sensors_enabled: present,
                onboard_control_sensors_health: health,
                load: 100,
                voltage_battery: (s.battery_v * 1000.0) as u16,
                current_battery: -1,
                battery_remaining: s.battery_remaining_pct,
                // The generated Default of a bitflags type is its first flag, not empty.
                onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
                onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
                onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
                ..Default::default()
            })
        }
        id::SYSTEM_TIME => {
            MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA { time_unix_usec: s.time_unix_us, time_boot_ms: t })
        }
        id::GPS_RAW_INT => {
            let ground_speed = (s.v_n_mps.x.hypot(s.v_n_mps.y) * 100.0) as u16;
            let cog = (s.v_n_mps.y.atan2(s.v_n_mps.x).to_degrees().rem_euclid(360.0) * 100.0) as u16;
            MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: u64::from(t) * 1000,
                lat: lat_lon_e7(s.lat_deg),
                lon: lat_lon_e7(s.lon_deg),
                alt: (s.alt_amsl_m * 1000.0) as i32,
                eph: 70,
                epv: 90,
                vel: ground_speed,
                cog,
                fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
                satellites_visible: 16,
                alt_ellipsoid: (s.alt_amsl_m * 1000.0) as i32,
                h_acc: 300,
                v_acc: 500,
                vel_acc: 100,
                hdg_acc: 0,
                yaw: 0,
            })
        }
        id::ATTITUDE => MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: t,
            roll: f(s.rpy_rad.x),
            pitch: f(s.rpy_rad.y),
            yaw: f(s.rpy_rad.z),
            rollspeed: f(s.w_b_radps.x),
            pitchspeed: f(s.w_b_radps.y),
            yawspeed: f(s.w_b_radps.z),
        }),
        id::ATTITUDE_QUATERNION => MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
            time_boot_ms: t,
            q1: f(s.q_nb_wxyz[0]),
            q2: f(s.q_nb_wxyz[1]),
            q3: f(s.q_nb_wxyz[2]),
            q4: f(s.q_nb_wxyz[3]),
            rollspeed: f(s.w_b_radps.x),
            pitchspeed: f(s.w_b_radps.y),
            yawspeed: f(s.w_b_radps.z),
            repr_offset_q: [0.0; 4],
        }),
        id::LOCAL_POSITION_NED => MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: t,
            x: f(s.p_n_m.x),
            y: f(s.p_n_m.y),
            z: f(s.p_n_m.z),
            vx: f(s.v_n_mps.x),
            vy: f(s.v_n_mps.y),
            vz: f(s.v_n_mps.z),
        }),
        id::GLOBAL_POSITION_INT => MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: t,
            lat: lat_lon_e7(s.lat_deg),
            lon: lat_lon_e7(s.lon_deg),
            alt: (s.alt_amsl_m * 1000.0).round() as i32,
            relative_alt: ((s.alt_amsl_m - s.home_alt_amsl_m) * 1000.0).round() as i32,
            vx: clamp_i16(s.v_n_mps.x * 100.0),
            vy: clamp_i16(s.v_n_mps.y * 100.0),
            vz: clamp_i16(s.v_n_mps.z * 100.0),
            hdg: (s.rpy_rad.z.to_degrees().rem_euclid(360.0) * 100.0) as u16,
        }),
        id::SERVO_OUTPUT_RAW => {
            let pwm = |i: usize| s.rotor_pwm.get(i).copied().unwrap_or(0);
            MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
                time_usec: t.wrapping_mul(1000),
                servo1_raw: pwm(0),
                servo2_raw: pwm(1),
                servo3_raw: pwm(2),
                servo4_raw: pwm(3),
                servo5_raw: pwm(4),
                servo6_raw: pwm(5),
                servo7_raw: pwm(6),
                servo8_raw: pwm(7),
                port: 0,
                servo9_raw: pwm(8),
                servo10_raw: pwm(9),
                servo11_raw: pwm(10),
                servo12_raw: pwm(11),
                ..Default::default()
            })
        }
        id::MISSION_CURRENT => MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: s.mission_seq,
            total: s.mission_total,
            mission_state: s.mission_state,
            mission_mode: u8::from(s.custom_mode == crate::vehicle::modes::FlightMode::Mission.custom_mode()),
            ..Default::default()
        }),
        id::VFR_HUD => MavMessage::VFR_HUD(VFR_HUD_DATA {
            airspeed: f(s.v_n_mps.norm()),
            groundspeed: f(s.v_n_mps.x.hypot(s.v_n_mps.y)),
            alt: f(s.alt_amsl_m),
            climb: f(-s.v_n_mps.z),
            heading: (s.rpy_rad.z.to_degrees().rem_euclid(360.0)) as i16,
            throttle: s.throttle_pct,
        }),
        id::POSITION_TARGET_LOCAL_NED => {
            let target = s.target?;
            MavMessage::POSITION_TARGET_LOCAL_NED(POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms: t,
                x: f(target.p_n_m.x),
                y: f(target.p_n_m.y),
                z: f(target.p_n_m.z),
                vx: f(target.v_n_mps.x),
                vy: f(target.v_n_mps.y),
                vz: f(target.v_n_mps.z),
                yaw: f(target.yaw_rad),
                yaw_rate: f(target.yaw_rate_radps),
                type_mask: PositionTargetTypemask::from_bits_retain(target.type_mask),
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                ..Default::default()
            })
        }
        id::BATTERY_STATUS => {
            let mut voltages = [u16::MAX; 10];
            voltages[0] = (s.battery_v * 1000.0) as u16;
            MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
                current_consumed: -1,
                energy_consumed: -1,
                temperature: i16::MAX,
                voltages,
                current_battery: -1,
                id: 0,
                battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                battery_remaining: s.battery_remaining_pct,
                time_remaining: 0,
                charge_state: MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
                voltages_ext: [0; 4],
                mode: MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
                fault_bitmask: MavBatteryFault::empty(),
            })
        }
        id::AUTOPILOT_VERSION => {
            let mut uid2 = [0u8; 18];
            uid2[0] = s.sysid;
            MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
                capabilities: capabilities(),
                uid: 0x0C70_5100_0000_0000 | u64::from(s.sysid),
                flight_sw_version: FLIGHT_SW_VERSION,
                middleware_sw_version: FLIGHT_SW_VERSION,
                os_sw_version: 0,
                board_version: 0,
                vendor_id: 0,
                product_id: 0,
                flight_custom_version: *b"octosim\0",
                middleware_custom_version: [0; 8],
                os_custom_version: [0; 8],
                uid2,
            })
        }
        id::HOME_POSITION => MavMessage::HOME_POSITION(HOME_POSITION_DATA {
            latitude: lat_lon_e7(s.home_lat_deg),
            longitude: lat_lon_e7(s.home_lon_deg),
            altitude: (s.home_alt_amsl_m * 1000.0).round() as i32,
            x: f(s.home_p_n_m.x),
            y: f(s.home_p_n_m.y),
            z: f(s.home_p_n_m.z),
            q: [1.0, 0.0, 0.0, 0.0],
            approach_x: f32::NAN,
            approach_y: f32::NAN,
            approach_z: f32::NAN,
            time_usec: u64::from(t) * 1000,
        }),
        id::EXTENDED_SYS_STATE => MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: s.landed_state,
        }),
        id::PROTOCOL_VERSION => MavMessage::PROTOCOL_VERSION(PROTOCOL_VERSION_DATA {
            version: 200,
            min_version: 100,
            max_version: 200,
            ..Default::default()
        }),
        _ => return None,
    };
    Some(Payload::of(&message))
}

/// Ids REQUEST_MESSAGE can answer (the streams plus PROTOCOL_VERSION).
pub fn can_send(message_id: u32) -> bool {
    id::STREAMABLE.contains(&message_id) || message_id == id::PROTOCOL_VERSION
}

/// COMMAND_ACK, built by hand so that unknown command ids can be acknowledged.
pub fn command_ack(command: u16, result: u8, target_system: u8, target_component: u8) -> Payload {
    let mut b = Vec::with_capacity(10);
    b.extend_from_slice(&command.to_le_bytes());
    b.push(result);
    b.push(0); // progress
    b.extend_from_slice(&0i32.to_le_bytes()); // result_param2
    b.push(target_system);
    b.push(target_component);
    Payload::raw(id::COMMAND_ACK, b)
}

/// PARAM_VALUE.
pub fn param_value(name: &str, value: f32, param_type: u8, count: u16, index: u16) -> Payload {
    Payload::of(&MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: value,
        param_count: count,
        param_index: index,
        param_id: CharArray::from(str_array::<16>(name)),
        param_type: if param_type == 6 {
            MavParamType::MAV_PARAM_TYPE_INT32
        } else {
            MavParamType::MAV_PARAM_TYPE_REAL32
        },
    }))
}

fn str_array<const N: usize>(s: &str) -> [u8; N] {
    let mut a = [0u8; N];
    let bytes = s.as_bytes();
    let n = bytes.len().min(N);
    a[..n].copy_from_slice(&bytes[..n]);
    a
}

/// STATUSTEXT (one chunk; longer texts are cut at 50 bytes).
pub fn statustext(severity: MavSeverity, text: &str) -> Payload {
    Payload::of(&MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: CharArray::from(str_array::<50>(text)),
        id: 0,
        chunk_seq: 0,
    }))
}

fn mission_type(t: u8) -> MavMissionType {
    match t {
        1 => MavMissionType::MAV_MISSION_TYPE_FENCE,
        2 => MavMissionType::MAV_MISSION_TYPE_RALLY,
        255 => MavMissionType::MAV_MISSION_TYPE_ALL,
        _ => MavMissionType::MAV_MISSION_TYPE_MISSION,
    }
}

pub fn mission_request_int(seq: u16, mission_type_id: u8, target: (u8, u8)) -> Payload {
    Payload::of(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq,
        target_system: target.0,
        target_component: target.1,
        mission_type: mission_type(mission_type_id),
    }))
}

pub fn mission_count(count: u16, mission_type_id: u8, opaque_id: u32, target: (u8, u8)) -> Payload {
    Payload::of(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count,
        target_system: target.0,
        target_component: target.1,
        mission_type: mission_type(mission_type_id),
        opaque_id,
    }))
}

/// MAV_MISSION_RESULT values used by the vehicle.
pub mod mission_result {
    pub const ACCEPTED: u8 = 0;
    pub const ERROR: u8 = 1;
    pub const UNSUPPORTED_FRAME: u8 = 2;
    pub const UNSUPPORTED: u8 = 3;
    pub const NO_SPACE: u8 = 4;
    pub const INVALID: u8 = 5;
    pub const INVALID_SEQUENCE: u8 = 13;
    pub const DENIED: u8 = 14;
    pub const OPERATION_CANCELLED: u8 = 15;
}

pub fn mission_ack(result: u8, mission_type_id: u8, opaque_id: u32, target: (u8, u8)) -> Payload {
    let mut b = vec![target.0, target.1, result, mission_type_id];
    b.extend_from_slice(&opaque_id.to_le_bytes());
    Payload::raw(47, b)
}

/// MISSION_ITEM_INT, built by hand (raw command id).
pub fn mission_item_int(item: &MissionItem, target: (u8, u8)) -> Payload {
    let mut b = Vec::with_capacity(38);
    for p in item.params {
        b.extend_from_slice(&p.to_le_bytes());
    }
    b.extend_from_slice(&item.x.to_le_bytes());
    b.extend_from_slice(&item.y.to_le_bytes());
    b.extend_from_slice(&item.z.to_le_bytes());
    b.extend_from_slice(&item.seq.to_le_bytes());
    b.extend_from_slice(&item.command.to_le_bytes());
    b.extend_from_slice(&[target.0, target.1, item.frame, item.current, item.autocontinue, item.mission_type]);
    Payload::raw(id::MISSION_ITEM_INT, b)
}

pub fn mission_item_reached(seq: u16) -> Payload {
    Payload::of(&MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq }))
}

pub fn message_interval(message_id: u16, interval_us: i32) -> Payload {
    Payload::of(&MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA { interval_us, message_id }))
}

pub fn ping_reply(seq: u32, time_usec: u64, target: (u8, u8)) -> Payload {
    Payload::of(&MavMessage::PING(PING_DATA { time_usec, seq, target_system: target.0, target_component: target.1 }))
}

/// The MAVLink-FTP NAK for a request: "file not found" for opens (so MAVProxy's parameter
/// download falls back to the parameter protocol at once), "unknown command" otherwise.
pub fn ftp_nak(request: &[u8], target: (u8, u8)) -> Payload {
    const NAK: u8 = 129;
    const OPEN_FILE_RO: u8 = 4;
    const ERR_UNKNOWN_COMMAND: u8 = 7;
    const ERR_FILE_NOT_FOUND: u8 = 10;
    let req = padded(request, 12);
    let seq = u16::from_le_bytes([req[0], req[1]]).wrapping_add(1);
    let mut payload = [0u8; 251];
    payload[0..2].copy_from_slice(&seq.to_le_bytes());
    payload[2] = req[2]; // session
    payload[3] = NAK;
    payload[4] = 1; // size: one error byte
    payload[5] = req[3]; // the request's opcode
    payload[12] = if req[3] == OPEN_FILE_RO { ERR_FILE_NOT_FOUND } else { ERR_UNKNOWN_COMMAND };
    Payload::of(&MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
        target_network: 0,
        target_system: target.0,
        target_component: target.1,
        payload,
    }))
}

pub fn timesync_reply(now_ns: i64, ts1: i64, target: (u8, u8)) -> Payload {
    Payload::of(&MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: now_ns,
        ts1,
        target_system: target.0,
        target_component: target.1,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::wire::{encode_v2, frames_in_datagram, Sender};

    fn round_trip(payload: &Payload) -> MavMessage {
        let bytes = encode_v2(Sender { system_id: 1, component_id: 1 }, 0, payload, None);
        frames_in_datagram(&bytes).remove(0).message().unwrap()
    }

    #[test]
    fn generated_defaults_do_not_leak_bogus_flags() {
        let s = Snapshot { battery_v: 16.0, prearm_ok: true, ..Default::default() };
        let MavMessage::SYS_STATUS(st) = round_trip(&stream_payload(id::SYS_STATUS, &s).unwrap()) else { panic!() };
        assert!(st.onboard_control_sensors_present_extended.is_empty());
        assert!(st.onboard_control_sensors_health.contains(MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK));
        assert!(st.onboard_control_sensors_health.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS));
        let MavMessage::BATTERY_STATUS(b) = round_trip(&stream_payload(id::BATTERY_STATUS, &s).unwrap()) else {
            panic!()
        };
        assert!(b.fault_bitmask.is_empty());
        assert_eq!(b.voltages[0], 16000);
    }

    #[test]
    fn an_unknown_command_is_decoded_and_acknowledged() {
        let mut p = vec![0u8; 33];
        p[28..30].copy_from_slice(&31999u16.to_le_bytes());
        p[30] = 7;
        let frame = frames_in_datagram(&encode_v2(
            Sender { system_id: 255, component_id: 0 },
            0,
            &Payload::raw(id::COMMAND_LONG, p),
            None,
        ))
        .remove(0);
        assert!(frame.message().is_err(), "the generated enum refuses it");
        let Some(Inbound::Command(c)) = decode(&frame, 7, 1) else { panic!("decoded") };
        assert_eq!(c.command, 31999);
        assert_eq!(decode(&frame, 8, 1), None, "addressed to another system");
        let ack = command_ack(31999, 3, 255, 0);
        let ack_frame =
            frames_in_datagram(&encode_v2(Sender { system_id: 7, component_id: 1 }, 0, &ack, None)).remove(0);
        assert_eq!(u16::from_le_bytes([ack_frame.payload[0], ack_frame.payload[1]]), 31999);
        assert_eq!(ack_frame.payload[2], 3);
    }

    #[test]
    fn heartbeat_carries_the_px4_identity_and_armed_bit() {
        let s = Snapshot { armed: true, mav_type: 14, custom_mode: 6 << 16, ..Default::default() };
        let MavMessage::HEARTBEAT(h) = round_trip(&stream_payload(id::HEARTBEAT, &s).unwrap()) else { panic!() };
        assert_eq!(
            (h.mavtype, h.autopilot, h.custom_mode),
            (MavType::MAV_TYPE_OCTOROTOR, MavAutopilot::MAV_AUTOPILOT_PX4, 6 << 16)
        );
        assert!(h
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED));
    }
}

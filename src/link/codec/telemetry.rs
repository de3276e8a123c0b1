//! Outgoing: the vehicle's [`Snapshot`] -> telemetry messages, and the replies that are not about
//! commands or missions (parameters, STATUSTEXT, message intervals, PING, TIMESYNC, FTP).

use super::{id, ParamType};
use crate::estimator::{EstimatorStatus, SolutionFlags};
use crate::link::mode::FlightMode;
use crate::link::wire::Payload;
use crate::math::Vec3;
use mavlink::dialects::common::*;
use mavlink::types::CharArray;

/// Everything the telemetry streams report, taken from the vehicle once per send. The attitude,
/// position and velocity are the vehicle's estimate (what its autopilot flies on); `truth` is the
/// simulated truth (SIM_STATE, HIL_STATE_QUATERNION).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Snapshot {
    pub time_boot_ms: u32,
    pub time_unix_us: u64,
    /// Rotors of the airframe (HEARTBEAT's MAV_TYPE: quad, hexa, octo).
    pub rotor_count: usize,
    pub mode: FlightMode,
    pub armed: bool,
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
    pub battery: BatteryOut,
    /// PX4's battery warning level (BATTERY_STATUS; SYS_STATUS's battery health from critical on).
    pub battery_charge_state: MavBatteryChargeState,
    /// The sensors that deliver data (SYS_STATUS health).
    pub health: SensorHealth,
    pub gps: GpsOut,
    /// The estimator's status (ESTIMATOR_STATUS).
    pub estimator: EstimatorStatus,
    /// A geofence in force: Some(inside it) (SYS_STATUS's geofence bits).
    pub geofence: Option<bool>,
    /// A failsafe flies the vehicle (HEARTBEAT's system_status CRITICAL).
    pub failsafe: bool,
    /// Throttle 0..100 (mean rotor speed over the maximum).
    pub throttle_pct: u16,
    /// The PWM outputs, µs (0 = disabled): the eight main outputs, then one per rotor beyond
    /// them (SERVO_OUTPUT_RAW, ACTUATOR_OUTPUT_STATUS).
    pub output_pwm: Vec<u16>,
    pub mission_seq: u16,
    pub mission_total: u16,
    pub mission_state: MissionState,
    /// The offboard/auto target, when one is active.
    pub target: Option<PositionTargetOut>,
    pub sysid: u8,
    /// The physics' true state, whatever the autopilot estimates (HIL_STATE_QUATERNION,
    /// SIM_STATE).
    pub truth: Truth,
    /// What the sensors read last (SCALED_IMU, HIGHRES_IMU).
    pub imu: Imu,
}

/// The battery monitor's report (BATTERY_STATUS, SYS_STATUS).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BatteryOut {
    pub voltage_v: f64,
    pub current_a: f64,
    /// Charge drawn since boot, mAh (None: not counted).
    pub consumed_mah: Option<f64>,
    /// Remaining, 0..1.
    pub remaining: f64,
    /// False: the monitor does not report (the numbers are then sent as unknown).
    pub monitor_ok: bool,
}

/// Which sensors deliver data (a failed-off sensor stops; stuck or garbage ones still deliver).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SensorHealth {
    pub gyro: bool,
    pub accel: bool,
    pub mag: bool,
    pub baro: bool,
    pub gps: bool,
}

impl SensorHealth {
    pub const ALL: SensorHealth = SensorHealth { gyro: true, accel: true, mag: true, baro: true, gps: true };
}

/// The GPS receiver's last report (GPS_RAW_INT).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GpsOut {
    /// 0: no fix (the receiver reports nothing), else a 3D fix.
    pub fix: bool,
    pub satellites: u8,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_amsl_m: f64,
    pub v_n_mps: Vec3,
    /// Horizontal and vertical dilution of precision, ×100 (eph, epv).
    pub eph: u16,
    pub epv: u16,
    /// 1σ accuracies: horizontal, vertical (m), speed (m/s).
    pub h_acc_m: f64,
    pub v_acc_m: f64,
    pub vel_acc_mps: f64,
}

/// The true state of the simulated vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Truth {
    /// Attitude (w, x, y, z), body → NED.
    pub q_nb_wxyz: [f64; 4],
    /// The same as roll, pitch, yaw, rad.
    pub rpy_rad: Vec3,
    pub w_b_radps: Vec3,
    pub v_n_mps: Vec3,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_amsl_m: f64,
    /// Specific force (non-gravitational force / mass), body frame, m/s²; level at rest [0, 0, −g].
    pub f_b_mps2: Vec3,
}

/// One IMU sample: specific force and body rates (body frame), the magnetic field and the
/// barometer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Imu {
    pub f_b_mps2: Vec3,
    pub w_b_radps: Vec3,
    /// Magnetic field in the body frame, gauss.
    pub mag_b_gauss: Vec3,
    /// Barometric altitude, m AMSL.
    pub baro_alt_amsl_m: f64,
}

/// Static pressure at `alt_amsl_m` in the standard atmosphere (ISA troposphere), hPa.
pub fn isa_pressure_hpa(alt_amsl_m: f64) -> f64 {
    1013.25 * (1.0 - 2.25577e-5 * alt_amsl_m).powf(5.25588)
}

/// What POSITION_TARGET_LOCAL_NED reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionTargetOut {
    pub type_mask: u16,
    /// Where the controller is steered now (POSITION_TARGET_LOCAL_NED: the smoothed setpoint).
    pub p_n_m: Vec3,
    /// Where the manoeuvre ends (POSITION_TARGET_GLOBAL_INT, as PX4's navigator setpoint: the
    /// go-to target, the Hold's loiter centre).
    pub goal_n_m: Vec3,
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

/// HEARTBEAT for a snapshot (PX4's identity: MAV_AUTOPILOT_PX4, PX4's custom_mode, MAVLink 3).
pub fn heartbeat(s: &Snapshot) -> MavMessage {
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
    if s.armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: s.mode.custom_mode(),
        mavtype: mav_type(s.rotor_count),
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: base,
        system_status: match (s.armed, s.failsafe) {
            (true, true) => MavState::MAV_STATE_CRITICAL,
            (true, false) => MavState::MAV_STATE_ACTIVE,
            (false, _) => MavState::MAV_STATE_STANDBY,
        },
        mavlink_version: 3,
    })
}

/// MAV_TYPE of an airframe with `rotor_count` rotors (8, the X8, and any other count: octorotor).
fn mav_type(rotor_count: usize) -> MavType {
    match rotor_count {
        4 => MavType::MAV_TYPE_QUADROTOR,
        6 => MavType::MAV_TYPE_HEXAROTOR,
        _ => MavType::MAV_TYPE_OCTOROTOR,
    }
}

/// `flight_sw_version`: 1.15.0 official, PX4's encoding (major<<24 | minor<<16 | patch<<8 | type).
pub const FLIGHT_SW_VERSION: u32 = (1 << 24) | (15 << 16) | 0xFF;

/// The capability bits the vehicle honours: no global position setpoints.
pub fn capabilities() -> MavProtocolCapability {
    MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FTP
}

/// The flat-earth radius of the vehicle's geodesy.
const EARTH_RADIUS_M: f64 = 6_371_000.0;

fn lat_lon_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

fn clamp_i16(x: f64) -> i16 {
    x.round().clamp(i16::MIN as f64, i16::MAX as f64) as i16
}

/// Standard gravity, m/s² (the mG of SCALED_IMU and HIL_STATE_QUATERNION).
const G0_MPS2: f64 = 9.80665;

/// BATTERY_STATUS/SYS_STATUS battery_remaining: percent, −1 when the monitor does not report.
fn battery_pct(b: &BatteryOut) -> i8 {
    if b.monitor_ok {
        (b.remaining * 100.0).round().clamp(0.0, 100.0) as i8
    } else {
        -1
    }
}

/// An acceleration in milli-g.
fn milli_g(a_mps2: f64) -> i16 {
    clamp_i16(a_mps2 / G0_MPS2 * 1000.0)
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
            let h = &s.health;
            for (ok, bit) in [
                (h.gyro, MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO),
                (h.accel, MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL),
                (h.mag, MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG),
                (h.baro, MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
                (h.gps, MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS),
                (s.battery.monitor_ok, MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_BATTERY),
                (s.estimator.flags.has(SolutionFlags::ATTITUDE), MavSysStatusSensor::MAV_SYS_STATUS_AHRS),
            ] {
                if !ok {
                    health.remove(bit);
                }
            }
            if s.battery_charge_state as u32 >= MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL as u32 {
                health &= !MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_BATTERY;
            }
            let mut present = SENSORS | MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
            if let Some(inside) = s.geofence {
                present |= MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE;
                if inside {
                    health |= MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE;
                }
            }
            let b = &s.battery;
            MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: present,
                onboard_control_sensors_enabled: present,
                onboard_control_sensors_health: health,
                load: 100,
                voltage_battery: if b.monitor_ok { (b.voltage_v * 1000.0) as u16 } else { u16::MAX },
                current_battery: if b.monitor_ok { clamp_i16(b.current_a * 100.0) } else { -1 },
                battery_remaining: battery_pct(b),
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
            let g = &s.gps;
            let ground_speed = (g.v_n_mps.x.hypot(g.v_n_mps.y) * 100.0) as u16;
            let cog = (g.v_n_mps.y.atan2(g.v_n_mps.x).to_degrees().rem_euclid(360.0) * 100.0) as u16;
            let mm = |m: f64| (m * 1000.0).round().clamp(0.0, f64::from(u32::MAX)) as u32;
            MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: u64::from(t) * 1000,
                lat: lat_lon_e7(g.lat_deg),
                lon: lat_lon_e7(g.lon_deg),
                alt: (g.alt_amsl_m * 1000.0) as i32,
                eph: if g.fix { g.eph } else { u16::MAX },
                epv: if g.fix { g.epv } else { u16::MAX },
                vel: ground_speed,
                cog,
                fix_type: if g.fix { GpsFixType::GPS_FIX_TYPE_3D_FIX } else { GpsFixType::GPS_FIX_TYPE_NO_FIX },
                satellites_visible: g.satellites,
                alt_ellipsoid: (g.alt_amsl_m * 1000.0) as i32,
                h_acc: mm(g.h_acc_m),
                v_acc: mm(g.v_acc_m),
                vel_acc: mm(g.vel_acc_mps * 10.0) / 100,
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
            let pwm = |i: usize| s.output_pwm.get(i).copied().unwrap_or(0);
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
        id::ACTUATOR_OUTPUT_STATUS => {
            let mut actuator = [0.0f32; 32];
            for (a, p) in actuator.iter_mut().zip(&s.output_pwm) {
                *a = f32::from(*p);
            }
            MavMessage::ACTUATOR_OUTPUT_STATUS(ACTUATOR_OUTPUT_STATUS_DATA {
                time_usec: u64::from(t) * 1000,
                active: s.output_pwm.len().min(32) as u32,
                actuator,
            })
        }
        id::MISSION_CURRENT => MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: s.mission_seq,
            total: s.mission_total,
            mission_state: s.mission_state,
            mission_mode: u8::from(s.mode == FlightMode::Mission),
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
        id::POSITION_TARGET_GLOBAL_INT => {
            let target = s.target?;
            // The local frame's flat-earth geodesy, taken from home (known in both frames).
            let d = target.goal_n_m - s.home_p_n_m;
            if !d.iter().all(|c| c.is_finite()) {
                return None;
            }
            let lat = s.home_lat_deg + (d.x / EARTH_RADIUS_M).to_degrees();
            let lon = s.home_lon_deg + (d.y / (EARTH_RADIUS_M * s.home_lat_deg.to_radians().cos())).to_degrees();
            MavMessage::POSITION_TARGET_GLOBAL_INT(POSITION_TARGET_GLOBAL_INT_DATA {
                time_boot_ms: t,
                lat_int: lat_lon_e7(lat),
                lon_int: lat_lon_e7(lon),
                alt: f(s.home_alt_amsl_m - d.z),
                yaw: f(target.yaw_rad),
                yaw_rate: f(target.yaw_rate_radps),
                type_mask: PositionTargetTypemask::from_bits_retain(target.type_mask | 0b111_111_000),
                coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_INT,
                ..Default::default()
            })
        }
        id::BATTERY_STATUS => {
            let b = &s.battery;
            let mut voltages = [u16::MAX; 10];
            if b.monitor_ok {
                // The pack voltage in the first cell's place (PX4 does the same without per-cell
                // measurement), capped below the "unknown" marker.
                voltages[0] = (b.voltage_v * 1000.0).round().clamp(0.0, 65534.0) as u16;
            }
            MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
                current_consumed: b.consumed_mah.filter(|_| b.monitor_ok).map_or(-1, |m| m.round() as i32),
                energy_consumed: -1,
                temperature: i16::MAX,
                voltages,
                current_battery: if b.monitor_ok { clamp_i16(b.current_a * 100.0) } else { -1 },
                id: 0,
                battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                battery_remaining: battery_pct(b),
                time_remaining: 0,
                charge_state: s.battery_charge_state,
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
        id::HIL_STATE_QUATERNION => {
            let g = &s.truth;
            let speed_cmps = (g.v_n_mps.norm() * 100.0).round().min(f64::from(u16::MAX)) as u16;
            MavMessage::HIL_STATE_QUATERNION(HIL_STATE_QUATERNION_DATA {
                time_usec: u64::from(t) * 1000,
                attitude_quaternion: g.q_nb_wxyz.map(|q| q as f32),
                rollspeed: f(g.w_b_radps.x),
                pitchspeed: f(g.w_b_radps.y),
                yawspeed: f(g.w_b_radps.z),
                lat: lat_lon_e7(g.lat_deg),
                lon: lat_lon_e7(g.lon_deg),
                alt: (g.alt_amsl_m * 1000.0).round() as i32,
                vx: clamp_i16(g.v_n_mps.x * 100.0),
                vy: clamp_i16(g.v_n_mps.y * 100.0),
                vz: clamp_i16(g.v_n_mps.z * 100.0),
                // Still air: the airspeed is the speed over ground.
                ind_airspeed: speed_cmps,
                true_airspeed: speed_cmps,
                xacc: milli_g(g.f_b_mps2.x),
                yacc: milli_g(g.f_b_mps2.y),
                zacc: milli_g(g.f_b_mps2.z),
            })
        }
        id::SCALED_IMU => {
            let i = &s.imu;
            let milli = |x: f64| clamp_i16(x * 1000.0);
            MavMessage::SCALED_IMU(SCALED_IMU_DATA {
                time_boot_ms: t,
                xacc: milli_g(i.f_b_mps2.x),
                yacc: milli_g(i.f_b_mps2.y),
                zacc: milli_g(i.f_b_mps2.z),
                xgyro: milli(i.w_b_radps.x),
                ygyro: milli(i.w_b_radps.y),
                zgyro: milli(i.w_b_radps.z),
                xmag: milli(i.mag_b_gauss.x),
                ymag: milli(i.mag_b_gauss.y),
                zmag: milli(i.mag_b_gauss.z),
                // 0: the IMU gives no temperature.
                temperature: 0,
            })
        }
        id::HIGHRES_IMU => {
            let i = &s.imu;
            MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                time_usec: u64::from(t) * 1000,
                xacc: f(i.f_b_mps2.x),
                yacc: f(i.f_b_mps2.y),
                zacc: f(i.f_b_mps2.z),
                xgyro: f(i.w_b_radps.x),
                ygyro: f(i.w_b_radps.y),
                zgyro: f(i.w_b_radps.z),
                xmag: f(i.mag_b_gauss.x),
                ymag: f(i.mag_b_gauss.y),
                zmag: f(i.mag_b_gauss.z),
                abs_pressure: f(isa_pressure_hpa(i.baro_alt_amsl_m)),
                diff_pressure: 0.0,
                pressure_alt: f(i.baro_alt_amsl_m),
                temperature: 25.0,
                // Accelerometer, gyro, magnetometer, absolute pressure, pressure altitude,
                // temperature (bits 0-8, 9, 11, 12), as PX4 marks a full sample.
                fields_updated: HighresImuUpdatedFlags::from_bits_truncate(0b1_1011_1111_1111),
                id: 0,
            })
        }
        id::SIM_STATE => {
            let g = &s.truth;
            let [w, x, y, z] = g.q_nb_wxyz;
            let rpy = g.rpy_rad;
            MavMessage::SIM_STATE(SIM_STATE_DATA {
                q1: f(w),
                q2: f(x),
                q3: f(y),
                q4: f(z),
                roll: f(rpy.x),
                pitch: f(rpy.y),
                yaw: f(rpy.z),
                xacc: f(g.f_b_mps2.x),
                yacc: f(g.f_b_mps2.y),
                zacc: f(g.f_b_mps2.z),
                xgyro: f(g.w_b_radps.x),
                ygyro: f(g.w_b_radps.y),
                zgyro: f(g.w_b_radps.z),
                lat: f(g.lat_deg),
                lon: f(g.lon_deg),
                alt: f(g.alt_amsl_m),
                // The truth has no error.
                std_dev_horz: 0.0,
                std_dev_vert: 0.0,
                vn: f(g.v_n_mps.x),
                ve: f(g.v_n_mps.y),
                vd: f(g.v_n_mps.z),
                lat_int: lat_lon_e7(g.lat_deg),
                lon_int: lat_lon_e7(g.lon_deg),
            })
        }
        id::ESTIMATOR_STATUS => {
            let e = &s.estimator;
            MavMessage::ESTIMATOR_STATUS(ESTIMATOR_STATUS_DATA {
                time_usec: u64::from(t) * 1000,
                flags: EstimatorStatusFlags::from_bits_truncate(e.flags.0),
                vel_ratio: f(e.vel_ratio),
                pos_horiz_ratio: f(e.pos_horiz_ratio),
                pos_vert_ratio: f(e.pos_vert_ratio),
                mag_ratio: f(e.mag_ratio),
                hagl_ratio: 0.0,
                tas_ratio: 0.0,
                pos_horiz_accuracy: f(e.pos_horiz_accuracy_m),
                pos_vert_accuracy: f(e.pos_vert_accuracy_m),
            })
        }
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

/// PARAM_VALUE of parameter `index` of `count`: INT32 values travel bytewise in the float (PX4).
pub fn param_value(name: &str, value: f64, kind: ParamType, count: u16, index: u16) -> Payload {
    let (param_value, param_type) = match kind {
        ParamType::Int32 => (f32::from_bits(value as i32 as u32), MavParamType::MAV_PARAM_TYPE_INT32),
        ParamType::Real32 => (value as f32, MavParamType::MAV_PARAM_TYPE_REAL32),
    };
    Payload::of(&MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value,
        param_count: count,
        param_index: index,
        param_id: CharArray::from(str_array::<16>(name)),
        param_type,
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

pub fn message_interval(message_id: u16, interval_us: i32) -> Payload {
    Payload::of(&MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA { interval_us, message_id }))
}

pub fn ping_reply(seq: u32, time_usec: u64, target: (u8, u8)) -> Payload {
    Payload::of(&MavMessage::PING(PING_DATA { time_usec, seq, target_system: target.0, target_component: target.1 }))
}

pub fn timesync_reply(now_ns: i64, ts1: i64, target: (u8, u8)) -> Payload {
    Payload::of(&MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: now_ns,
        ts1,
        target_system: target.0,
        target_component: target.1,
    }))
}

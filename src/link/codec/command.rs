//! COMMAND_LONG and COMMAND_INT, decoded once into a [`VehicleCommand`]: the commander and the
//! telemetry match on names, never on MAV_CMD numbers, and the ACK is built here from the
//! command it answers.
//!
//! Decoding keeps PX4's reading of the parameters: NaN means "not given" (so it becomes `None`),
//! the arm/disarm force magic is 21196, COMMAND_INT carries latitude/longitude as degrees·1e7, and
//! a positional command in a frame the vehicle does not fly is refused with
//! MAV_RESULT_UNSUPPORTED_MAV_FRAME before anything else looks at it.

use super::{f32_at, i32_at, u16_at};
use crate::link::mode::FlightMode;
use crate::link::wire::Payload;

/// The MAV_CMD numbers this module reads (nothing outside the codec sees them).
mod cmd {
    pub const NAV_WAYPOINT: u16 = 16;
    pub const NAV_RETURN_TO_LAUNCH: u16 = 20;
    pub const NAV_LAND: u16 = 21;
    pub const NAV_TAKEOFF: u16 = 22;
    pub const NAV_LOITER_UNLIM: u16 = 17;
    pub const DO_SET_MODE: u16 = 176;
    pub const DO_CHANGE_SPEED: u16 = 178;
    pub const DO_SET_HOME: u16 = 179;
    pub const DO_FLIGHTTERMINATION: u16 = 185;
    pub const DO_SET_ACTUATOR: u16 = 187;
    pub const DO_REPOSITION: u16 = 192;
    pub const DO_SET_MISSION_CURRENT: u16 = 224;
    pub const MISSION_START: u16 = 300;
    pub const COMPONENT_ARM_DISARM: u16 = 400;
    pub const INJECT_FAILURE: u16 = 420;
    pub const GET_HOME_POSITION: u16 = 410;
    pub const GET_MESSAGE_INTERVAL: u16 = 510;
    pub const SET_MESSAGE_INTERVAL: u16 = 511;
    pub const REQUEST_MESSAGE: u16 = 512;
    pub const REQUEST_PROTOCOL_VERSION: u16 = 519;
    pub const REQUEST_AUTOPILOT_CAPABILITIES: u16 = 520;
}

/// PX4's "force" magic for arm/disarm param 2.
const FORCE_MAGIC: f64 = 21196.0;

/// COMMAND_INT's x/y (and a mission item's) "not given".
pub const INT32_UNSET: i32 = i32::MAX;

/// The parameters (bit k = param k+1) each checked command may set; a command that sets another
/// one is DENIED before anything else reads it, as PX4 checks the parameters the MAVLink spec
/// leaves unused. A parameter is set when it is finite and not 0 (COMMAND_INT's x/y: neither 0
/// nor INT32_MAX). NAV_TAKEOFF keeps param 1 (the fixed-wing pitch QGC sends) as a command.
fn command_param_mask(id: u16) -> Option<u8> {
    Some(match id {
        cmd::COMPONENT_ARM_DISARM => 0b000_0011,
        cmd::NAV_RETURN_TO_LAUNCH => 0,
        cmd::NAV_WAYPOINT => 0b111_1011,
        cmd::NAV_LAND => 0b111_1011,
        cmd::NAV_TAKEOFF => 0b111_1001,
        cmd::NAV_LOITER_UNLIM => 0b111_1100,
        cmd::DO_CHANGE_SPEED => 0b000_0111,
        cmd::DO_FLIGHTTERMINATION => 0b000_0001,
        cmd::DO_SET_ACTUATOR => 0b111_1111,
        _ => return None,
    })
}

/// The first parameter (0-based) `p` sets that `mask` does not allow.
fn unsupported_param(p: &[f64; 7], mask: u8, int_xy: bool) -> Option<usize> {
    (0..7).find(|&k| {
        let v = p[k];
        let unset_int = int_xy && (k == 4 || k == 5) && v == f64::from(INT32_UNSET);
        mask & (1 << k) == 0 && v.is_finite() && v != 0.0 && !unset_int
    })
}

/// MAV_RESULT of a COMMAND_ACK.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandResult {
    Accepted,
    TemporarilyRejected,
    Denied,
    Unsupported,
    Failed,
    UnsupportedFrame,
}

impl CommandResult {
    /// The MAV_RESULT number.
    pub fn code(self) -> u8 {
        match self {
            CommandResult::Accepted => 0,
            CommandResult::TemporarilyRejected => 1,
            CommandResult::Denied => 2,
            CommandResult::Unsupported => 3,
            CommandResult::Failed => 4,
            CommandResult::UnsupportedFrame => 9,
        }
    }
}

/// An altitude as a command or a mission item gives it, before the vehicle's home turns it into
/// local z. One decode serves every MAV_FRAME: the global frames 0/5 are AMSL, 3/6 relative to
/// home, 10/11 above terrain (read as above home: the simulated ground is flat), and the local
/// frame 1 gives NED z itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Altitude {
    /// Above mean sea level, m.
    Amsl(f64),
    /// Above home (and above the flat terrain), m.
    AboveHome(f64),
    /// Local NED z (down), m.
    LocalDown(f64),
}

impl Altitude {
    /// `value` in MAV_FRAME `frame` (COMMAND_LONG has none: PX4 reads its altitudes as AMSL); None
    /// when the value is not finite or the frame carries no altitude (MAV_FRAME_MISSION).
    pub fn in_frame(value: f64, frame: Option<u8>) -> Option<Altitude> {
        if !value.is_finite() {
            return None;
        }
        match frame {
            None | Some(0 | 5) => Some(Altitude::Amsl(value)),
            Some(1) => Some(Altitude::LocalDown(value)),
            Some(2) => None,
            Some(_) => Some(Altitude::AboveHome(value)),
        }
    }
}

/// A horizontal position as a command or a mission item gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Horizontal {
    LatLon {
        lat_deg: f64,
        lon_deg: f64,
    },
    /// Local NED north and east, m.
    LocalNe {
        north_m: f64,
        east_m: f64,
    },
}

/// What SET_MESSAGE_INTERVAL asks for a stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Interval {
    Off,
    /// The stream's default rate.
    Default,
    /// Every this many µs.
    Us(f64),
}

/// DO_SET_HOME's request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HomeRequest {
    /// Where the vehicle is now.
    Here,
    At {
        lat_deg: f64,
        lon_deg: f64,
        alt_amsl_m: f64,
    },
}

/// What a command asks, in the vehicle's terms (NaN parameters are `None`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VehicleCommand {
    Arm {
        force: bool,
    },
    Disarm {
        force: bool,
    },
    /// Climb to `altitude` (None: MIS_TAKEOFF_ALT), heading `yaw_deg` (None: keep).
    Takeoff {
        altitude: Option<Altitude>,
        yaw_deg: Option<f64>,
    },
    Land,
    ReturnToLaunch,
    /// NAV_LOITER_UNLIM: hold where it is.
    Loiter,
    SetMode(FlightMode),
    /// DO_REPOSITION: go to a point (any part left out stays as it is) at `speed_mps`.
    Reposition {
        speed_mps: Option<f64>,
        yaw_deg: Option<f64>,
        /// Latitude/longitude as given (not checked: the commander refuses absurd ones).
        lat_lon_deg: Option<(f64, f64)>,
        altitude: Option<Altitude>,
    },
    MissionStart {
        first_item: Option<u16>,
    },
    SetMissionCurrent {
        seq: u16,
    },
    /// DO_CHANGE_SPEED: the new horizontal speed (None: unchanged).
    ChangeSpeed {
        speed_mps: Option<f64>,
    },
    SetHome(HomeRequest),
    FlightTermination {
        terminate: bool,
    },
    /// DO_SET_ACTUATOR: actuator set 1's outputs 1..6 (−1..1; None: unchanged).
    SetActuators {
        values: [Option<f64>; 6],
    },
    /// INJECT_FAILURE: p1 the unit, p2 the type, p3 the instance (0: all). None: a unit or type
    /// the simulator does not model (answered UNSUPPORTED when injection is enabled).
    InjectFailure(Option<crate::simulation::Failure>),
    SetMessageInterval {
        message_id: u32,
        interval: Interval,
    },
    GetMessageInterval {
        message_id: u32,
    },
    /// REQUEST_MESSAGE, or one of the legacy requests (capabilities, protocol version, home).
    RequestMessage {
        message_id: u32,
    },
    /// A known command whose parameters make no sense: answered with this result.
    Rejected(CommandResult),
    /// A command the vehicle does not implement (answered MAV_RESULT_UNSUPPORTED).
    Unknown(u16),
}

impl VehicleCommand {
    /// True for the commands about the link itself (streams and one-off messages), which the
    /// telemetry answers rather than the commander.
    pub fn is_about_the_link(&self) -> bool {
        matches!(
            self,
            VehicleCommand::SetMessageInterval { .. }
                | VehicleCommand::GetMessageInterval { .. }
                | VehicleCommand::RequestMessage { .. }
        )
    }
}

/// A decoded COMMAND_LONG or COMMAND_INT.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub command: VehicleCommand,
    /// COMMAND_LONG's confirmation counter (0 for COMMAND_INT): a resend has a higher one.
    pub confirmation: u8,
    /// The MAV_CMD number, echoed in the ACK.
    id: u16,
}

impl Command {
    /// A command as a client would send it (for tests and in-process callers).
    pub fn new(command: VehicleCommand) -> Self {
        let id = match command {
            VehicleCommand::Arm { .. } | VehicleCommand::Disarm { .. } => cmd::COMPONENT_ARM_DISARM,
            VehicleCommand::Takeoff { .. } => cmd::NAV_TAKEOFF,
            VehicleCommand::Land => cmd::NAV_LAND,
            VehicleCommand::ReturnToLaunch => cmd::NAV_RETURN_TO_LAUNCH,
            VehicleCommand::Loiter => cmd::NAV_LOITER_UNLIM,
            VehicleCommand::SetMode(_) => cmd::DO_SET_MODE,
            VehicleCommand::Reposition { .. } => cmd::DO_REPOSITION,
            VehicleCommand::MissionStart { .. } => cmd::MISSION_START,
            VehicleCommand::SetMissionCurrent { .. } => cmd::DO_SET_MISSION_CURRENT,
            VehicleCommand::ChangeSpeed { .. } => cmd::DO_CHANGE_SPEED,
            VehicleCommand::SetHome(_) => cmd::DO_SET_HOME,
            VehicleCommand::FlightTermination { .. } => cmd::DO_FLIGHTTERMINATION,
            VehicleCommand::SetActuators { .. } => cmd::DO_SET_ACTUATOR,
            VehicleCommand::InjectFailure(_) => cmd::INJECT_FAILURE,
            VehicleCommand::SetMessageInterval { .. } => cmd::SET_MESSAGE_INTERVAL,
            VehicleCommand::GetMessageInterval { .. } => cmd::GET_MESSAGE_INTERVAL,
            VehicleCommand::RequestMessage { .. } => cmd::REQUEST_MESSAGE,
            VehicleCommand::Rejected(_) => 0,
            VehicleCommand::Unknown(id) => id,
        };
        Command { command, confirmation: 0, id }
    }

    /// The same command sent again (COMMAND_LONG's confirmation counted up).
    pub fn resent(self) -> Self {
        Command { confirmation: self.confirmation.wrapping_add(1), ..self }
    }

    /// True when `self` is `earlier` sent again: the same command and parameters, a higher
    /// confirmation.
    pub fn is_resend_of(&self, earlier: &Command) -> bool {
        self.id == earlier.id && self.command == earlier.command && self.confirmation > earlier.confirmation
    }

    /// COMMAND_ACK with `result` to the client `target` (system, component).
    pub fn ack(&self, result: CommandResult, target: (u8, u8)) -> Payload {
        let mut b = Vec::with_capacity(10);
        b.extend_from_slice(&self.id.to_le_bytes());
        b.push(result.code());
        b.push(0); // progress
        b.extend_from_slice(&0i32.to_le_bytes()); // result_param2
        b.push(target.0);
        b.push(target.1);
        Payload::raw(super::id::COMMAND_ACK, b)
    }

    /// COMMAND_LONG payload bytes (zero-filled to 33), already checked to be addressed to us.
    pub(super) fn from_long(p: &[u8]) -> Self {
        let mut params = [0.0; 7];
        for (i, v) in params.iter_mut().enumerate() {
            *v = f64::from(f32_at(p, 4 * i));
        }
        let id = u16_at(p, 28);
        Command { command: decode(id, &params, None), confirmation: p[32], id }
    }

    /// COMMAND_INT payload bytes (zero-filled to 35); params 5/6 are the integer `x`/`y`.
    pub(super) fn from_int(p: &[u8]) -> Self {
        let params = [
            f64::from(f32_at(p, 0)),
            f64::from(f32_at(p, 4)),
            f64::from(f32_at(p, 8)),
            f64::from(f32_at(p, 12)),
            f64::from(i32_at(p, 16)),
            f64::from(i32_at(p, 20)),
            f64::from(f32_at(p, 24)),
        ];
        let id = u16_at(p, 28);
        Command { command: decode(id, &params, Some(p[32])), confirmation: 0, id }
    }
}

/// A finite value, or None.
fn given(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// A MAVLink message id in a float parameter, if it is one.
fn message_id(x: f64) -> Option<u32> {
    (x.is_finite() && (0.0..=16_777_215.0).contains(&x)).then_some(x as u32)
}

/// The meaning of command `id` with `params` (params 5/6 as sent: degrees for COMMAND_LONG,
/// degrees·1e7 for COMMAND_INT) in `frame` (COMMAND_INT only).
fn decode(id: u16, p: &[f64; 7], frame: Option<u8>) -> VehicleCommand {
    use VehicleCommand as C;
    if command_param_mask(id).is_some_and(|mask| unsupported_param(p, mask, frame.is_some()).is_some()) {
        return C::Rejected(CommandResult::Denied);
    }
    let positional = matches!(id, cmd::NAV_TAKEOFF | cmd::NAV_LAND | cmd::DO_REPOSITION | cmd::DO_SET_HOME);
    if positional && frame.is_some_and(|f| !matches!(f, 0 | 3 | 5 | 6 | 10 | 11)) {
        return C::Rejected(CommandResult::UnsupportedFrame);
    }
    let lat_lon_deg = match frame {
        Some(_) => (p[4] * 1e-7, p[5] * 1e-7),
        None => (p[4], p[5]),
    };
    match id {
        cmd::COMPONENT_ARM_DISARM => {
            let force = (p[1] - FORCE_MAGIC).abs() < 0.5;
            if p[0] > 0.5 {
                C::Arm { force }
            } else {
                C::Disarm { force }
            }
        }
        cmd::NAV_TAKEOFF => C::Takeoff { altitude: Altitude::in_frame(p[6], frame), yaw_deg: given(p[3]) },
        cmd::NAV_LAND => C::Land,
        cmd::NAV_RETURN_TO_LAUNCH => C::ReturnToLaunch,
        cmd::NAV_LOITER_UNLIM => C::Loiter,
        // p1 base mode (the custom-mode flag must be set), p2 PX4 main mode, p3 sub mode.
        cmd::DO_SET_MODE => match FlightMode::from_main_sub(p[1] as u32, p[2] as u32) {
            Some(mode) if (p[0] as u32) & 1 == 1 => C::SetMode(mode),
            _ => C::Rejected(CommandResult::Denied),
        },
        // p1 speed, p2 flags, p4 yaw, p5/p6 latitude/longitude, p7 altitude.
        cmd::DO_REPOSITION => {
            let (lat, lon) = lat_lon_deg;
            C::Reposition {
                speed_mps: given(p[0]).filter(|s| *s > 0.0),
                yaw_deg: given(p[3]),
                lat_lon_deg: (lat.is_finite() && lon.is_finite() && !(lat == 0.0 && lon == 0.0)).then_some((lat, lon)),
                altitude: Altitude::in_frame(p[6], frame),
            }
        }
        // p1 the first item.
        cmd::MISSION_START => C::MissionStart { first_item: given(p[0]).filter(|s| *s >= 0.0).map(|s| s as u16) },
        cmd::DO_SET_MISSION_CURRENT => match given(p[0]) {
            Some(seq) => C::SetMissionCurrent { seq: seq as u16 },
            None => C::Rejected(CommandResult::Denied),
        },
        // p2 speed; -1 (and 0) leave it unchanged.
        cmd::DO_CHANGE_SPEED => match p[1] {
            s if s.is_finite() && s > 0.0 => C::ChangeSpeed { speed_mps: Some(s) },
            s if s == -1.0 || s == 0.0 => C::ChangeSpeed { speed_mps: None },
            _ => C::Rejected(CommandResult::Denied),
        },
        // p1 = 1: here; else p5/p6/p7.
        cmd::DO_SET_HOME => {
            let (lat, lon) = lat_lon_deg;
            if p[0] > 0.5 {
                C::SetHome(HomeRequest::Here)
            } else if lat.is_finite() && lon.is_finite() && p[6].is_finite() && lat.abs() <= 90.0 && lon.abs() <= 180.0
            {
                C::SetHome(HomeRequest::At { lat_deg: lat, lon_deg: lon, alt_amsl_m: p[6] })
            } else {
                C::Rejected(CommandResult::Denied)
            }
        }
        cmd::DO_FLIGHTTERMINATION => C::FlightTermination { terminate: p[0] > 0.5 },
        // p1 FAILURE_UNIT, p2 FAILURE_TYPE, p3 instance, rounded as PX4 does (`(int)(p + 0.5)`).
        cmd::INJECT_FAILURE => {
            use crate::simulation::{Failure, FailureKind, FailureUnit};
            let small = |x: f64| (x.is_finite() && (0.0..=255.0).contains(&x)).then_some((x + 0.5) as u8);
            let failure = match (small(p[0]), small(p[1]), small(p[2])) {
                (Some(unit), Some(kind), Some(instance)) => {
                    match (FailureUnit::from_mavlink(unit), FailureKind::from_mavlink(kind)) {
                        (Some(unit), Some(kind)) => Some(Failure { unit, instance, kind }),
                        _ => None,
                    }
                }
                _ => None,
            };
            C::InjectFailure(failure)
        }
        // p1..p6 actuators 1..6 of the set (NaN, or COMMAND_INT's INT32_MAX: unchanged; COMMAND_INT
        // x/y are the value·1e7), p7 the set index (only set 1, index 0, exists).
        cmd::DO_SET_ACTUATOR => {
            if p[6].is_finite() && p[6] != 0.0 {
                return C::Rejected(CommandResult::Denied);
            }
            let mut values = [None; 6];
            for (k, v) in values.iter_mut().enumerate() {
                let x = p[k];
                *v = match frame {
                    Some(_) if k >= 4 => (x != f64::from(INT32_UNSET)).then_some(x * 1e-7),
                    _ => given(x),
                };
            }
            if values.iter().flatten().any(|v| v.abs() > 1.0 + 1e-6) {
                return C::Rejected(CommandResult::Denied);
            }
            C::SetActuators { values: values.map(|v| v.map(|v| v.clamp(-1.0, 1.0))) }
        }
        // p1 message id, p2 interval µs (-1 off, 0 default).
        cmd::SET_MESSAGE_INTERVAL => match (message_id(p[0]), p[1]) {
            (Some(message_id), x) if x.is_finite() => {
                let interval = match x {
                    x if x < 0.0 => Interval::Off,
                    0.0 => Interval::Default,
                    x => Interval::Us(x),
                };
                C::SetMessageInterval { message_id, interval }
            }
            _ => C::Rejected(CommandResult::Denied),
        },
        cmd::GET_MESSAGE_INTERVAL => match message_id(p[0]) {
            Some(message_id) => C::GetMessageInterval { message_id },
            None => C::Rejected(CommandResult::Denied),
        },
        cmd::REQUEST_MESSAGE => match message_id(p[0]) {
            Some(message_id) => C::RequestMessage { message_id },
            None => C::Rejected(CommandResult::Unsupported),
        },
        cmd::REQUEST_AUTOPILOT_CAPABILITIES => C::RequestMessage { message_id: super::id::AUTOPILOT_VERSION },
        cmd::REQUEST_PROTOCOL_VERSION => C::RequestMessage { message_id: super::id::PROTOCOL_VERSION },
        cmd::GET_HOME_POSITION => C::RequestMessage { message_id: super::id::HOME_POSITION },
        other => C::Unknown(other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn long(id: u16, params: [f64; 7]) -> VehicleCommand {
        decode(id, &params, None)
    }

    #[test]
    fn px4_readings_of_the_parameters() {
        let nan = f64::NAN;
        assert_eq!(long(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), VehicleCommand::Arm { force: false });
        assert_eq!(long(400, [0.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0]), VehicleCommand::Disarm { force: true });
        assert_eq!(
            long(22, [nan, nan, nan, nan, nan, nan, nan]),
            VehicleCommand::Takeoff { altitude: None, yaw_deg: None },
            "NaN = the default"
        );
        assert_eq!(
            decode(22, &[0.0, 0.0, 0.0, 90.0, 0.0, 0.0, 5.0], Some(6)),
            VehicleCommand::Takeoff { altitude: Some(Altitude::AboveHome(5.0)), yaw_deg: Some(90.0) }
        );
        assert_eq!(
            decode(22, &[0.0; 7], Some(1)),
            VehicleCommand::Rejected(CommandResult::UnsupportedFrame),
            "local frame"
        );
        assert_eq!(long(176, [1.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0]), VehicleCommand::SetMode(FlightMode::Hold));
        assert_eq!(long(176, [0.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0]), VehicleCommand::Rejected(CommandResult::Denied));
        let VehicleCommand::Reposition { lat_lon_deg, .. } =
            decode(192, &[-1.0, 1.0, 0.0, nan, 473_977_420.0, 85_455_940.0, nan], Some(6))
        else {
            panic!()
        };
        let (lat, lon) = lat_lon_deg.unwrap();
        assert!((lat - 47.397742).abs() < 1e-9 && (lon - 8.545594).abs() < 1e-9, "COMMAND_INT degrees·1e7");
        assert_eq!(long(178, [0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0]), VehicleCommand::ChangeSpeed { speed_mps: None });
        assert_eq!(long(520, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), VehicleCommand::RequestMessage { message_id: 148 });
        assert_eq!(long(31999, [0.0; 7]), VehicleCommand::Unknown(31999));
    }

    #[test]
    fn unused_parameters_set_are_denied_and_actuators_read_as_px4_does() {
        let nan = f64::NAN;
        let denied = VehicleCommand::Rejected(CommandResult::Denied);
        assert_eq!(long(400, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]), denied, "ARM_DISARM param 3");
        assert_eq!(long(20, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), denied, "RTL param 1");
        assert_eq!(long(20, [nan, 0.0, nan, 0.0, 0.0, 0.0, 0.0]), VehicleCommand::ReturnToLaunch);
        assert_eq!(long(16, [0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0]), denied, "checked before it is unknown");
        assert_eq!(long(16, [0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]), VehicleCommand::Unknown(16));
        // COMMAND_INT: actuator 5 = 0.5 (x·1e7), actuator 6 unset (INT32_MAX), 1..4 NaN.
        let int = [nan, nan, nan, nan, 5e6, f64::from(INT32_UNSET), 0.0];
        let expected = [None, None, None, None, Some(0.5), None];
        assert_eq!(decode(187, &int, Some(2)), VehicleCommand::SetActuators { values: expected });
        let long_form = [0.25, nan, nan, nan, -1.0, nan, 0.0];
        let expected = [Some(0.25), None, None, None, Some(-1.0), None];
        assert_eq!(long(187, long_form), VehicleCommand::SetActuators { values: expected });
        assert_eq!(long(187, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]), denied, "set index 1 does not exist");
        assert_eq!(long(187, [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), denied, "beyond -1..1");
    }

    #[test]
    fn the_ack_echoes_the_number_that_came_in() {
        let mut p = vec![0u8; 33];
        p[28..30].copy_from_slice(&520u16.to_le_bytes());
        let c = Command::from_long(&p);
        assert_eq!(c.command, VehicleCommand::RequestMessage { message_id: 148 });
        let ack = c.ack(CommandResult::Accepted, (255, 190));
        assert_eq!(ack.bytes[..3], [8, 2, 0]);
        assert!(c.resent().is_resend_of(&c) && !c.is_resend_of(&c));
    }
}

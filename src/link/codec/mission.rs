//! Mission items and the mission protocol's messages: the stored wire form ([`MissionItem`], what
//! a download sends back), its meaning ([`MissionCommand`], [`MissionItem::position`]) and the
//! replies (MISSION_ACK, MISSION_COUNT, MISSION_REQUEST_INT, MISSION_ITEM_INT,
//! MISSION_ITEM_REACHED).

use super::command::{Altitude, Horizontal};
use super::{f32_at, i32_at, id, padded, u16_at};
use crate::link::wire::Payload;
use mavlink::dialects::common::*;

/// The MAV_CMD numbers of the mission items the vehicle flies (the multicopter subset of PX4).
mod cmd {
    pub const NAV_WAYPOINT: u16 = 16;
    pub const NAV_LOITER_UNLIM: u16 = 17;
    pub const NAV_LOITER_TIME: u16 = 19;
    pub const NAV_RETURN_TO_LAUNCH: u16 = 20;
    pub const NAV_LAND: u16 = 21;
    pub const NAV_TAKEOFF: u16 = 22;
    pub const NAV_DELAY: u16 = 93;
    pub const CONDITION_YAW: u16 = 115;
    pub const DO_JUMP: u16 = 177;
    pub const DO_CHANGE_SPEED: u16 = 178;
    pub const NAV_LOITER_TO_ALT: u16 = 31;
    pub const DO_SET_ACTUATOR: u16 = 187;
    pub const COMPONENT_ARM_DISARM: u16 = 400;
    pub const NAV_RALLY_POINT: u16 = 5100;
    pub const NAV_FENCE_RETURN_POINT: u16 = 5000;
    pub const NAV_FENCE_POLYGON_VERTEX_INCLUSION: u16 = 5001;
    pub const NAV_FENCE_POLYGON_VERTEX_EXCLUSION: u16 = 5002;
    pub const NAV_FENCE_CIRCLE_INCLUSION: u16 = 5003;
    pub const NAV_FENCE_CIRCLE_EXCLUSION: u16 = 5004;
}

/// What a fence-plan item (MAV_MISSION_TYPE_FENCE) is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FenceItem {
    /// One vertex of a polygon of `vertex_count` vertices (the polygon's items follow each other).
    Vertex { inclusion: bool, vertex_count: u16 },
    /// The centre of a circle.
    Circle { inclusion: bool, radius_m: f64 },
    /// Where to go after a breach (stored and sent back; PX4 does not fly to it either).
    ReturnPoint,
}

/// Which plan a mission message is about (MAV_MISSION_TYPE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissionType {
    Mission,
    Fence,
    Rally,
    /// MAV_MISSION_TYPE_ALL (clear only).
    All,
    Other(u8),
}

impl MissionType {
    pub fn from_wire(t: u8) -> Self {
        match t {
            0 => MissionType::Mission,
            1 => MissionType::Fence,
            2 => MissionType::Rally,
            255 => MissionType::All,
            other => MissionType::Other(other),
        }
    }

    pub fn to_wire(self) -> u8 {
        match self {
            MissionType::Mission => 0,
            MissionType::Fence => 1,
            MissionType::Rally => 2,
            MissionType::All => 255,
            MissionType::Other(t) => t,
        }
    }

    fn dialect(self) -> MavMissionType {
        match self {
            MissionType::Fence => MavMissionType::MAV_MISSION_TYPE_FENCE,
            MissionType::Rally => MavMissionType::MAV_MISSION_TYPE_RALLY,
            MissionType::All => MavMissionType::MAV_MISSION_TYPE_ALL,
            MissionType::Mission | MissionType::Other(_) => MavMissionType::MAV_MISSION_TYPE_MISSION,
        }
    }
}

/// MAV_MISSION_RESULT values the vehicle sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissionResult {
    Accepted,
    Error,
    UnsupportedFrame,
    Unsupported,
    NoSpace,
    Invalid,
    /// Parameter k (1..7) is set but the command does not use it.
    InvalidParam(u8),
    InvalidSequence,
    Denied,
    OperationCancelled,
}

impl MissionResult {
    pub fn code(self) -> u8 {
        match self {
            MissionResult::Accepted => 0,
            MissionResult::Error => 1,
            MissionResult::UnsupportedFrame => 2,
            MissionResult::Unsupported => 3,
            MissionResult::NoSpace => 4,
            MissionResult::Invalid => 5,
            MissionResult::InvalidParam(k) => 5 + k.clamp(1, 7),
            MissionResult::InvalidSequence => 13,
            MissionResult::Denied => 14,
            MissionResult::OperationCancelled => 15,
        }
    }
}

/// A mission item, as stored and sent back on download (MISSION_ITEM_INT form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionItem {
    pub seq: u16,
    /// The MAV_CMD number, kept for the download; [`MissionItem::command`] gives its meaning.
    command_id: u16,
    pub frame: u8,
    pub current: u8,
    pub autocontinue: u8,
    pub params: [f32; 4],
    /// Latitude·1e7 (or local x·1e4 for local frames), as in MISSION_ITEM_INT.
    pub x: i32,
    pub y: i32,
    pub z: f32,
    pub mission_type: MissionType,
}

/// What a mission item asks the vehicle to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MissionCommand {
    /// Fly to the item's position and stay `hold_s` there.
    Waypoint {
        hold_s: f64,
        accept_radius_m: Option<f64>,
        yaw_deg: Option<f64>,
    },
    /// Fly to the position and hold there until told otherwise.
    LoiterUnlimited {
        yaw_deg: Option<f64>,
    },
    /// Fly to the position and hold there `hold_s`.
    LoiterTime {
        hold_s: f64,
        accept_radius_m: Option<f64>,
        yaw_deg: Option<f64>,
    },
    ReturnToLaunch,
    /// Fly above the position, then descend and land.
    Land {
        accept_radius_m: Option<f64>,
    },
    /// Climb to the item's altitude (none given: MIS_TAKEOFF_ALT).
    Takeoff,
    /// Wait `seconds` where it is.
    Delay {
        seconds: f64,
    },
    /// Go on at item `target`, `repeats` times.
    Jump {
        target: usize,
        repeats: u16,
    },
    /// Cruise at `speed_mps` from now on (None: unchanged).
    ChangeSpeed {
        speed_mps: Option<f64>,
    },
    /// CONDITION_YAW: accepted, and passed over.
    ConditionYaw,
    /// DO_SET_ACTUATOR: actuator set 1's outputs 1..6 (−1..1; None: unchanged).
    SetActuators {
        values: [Option<f64>; 6],
    },
    /// COMPONENT_ARM_DISARM.
    ArmDisarm {
        arm: bool,
        force: bool,
    },
    Unsupported(u16),
}

/// A position as an item gives it; None where the item leaves it as it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ItemPosition {
    pub horizontal: Option<Horizontal>,
    pub altitude: Option<Altitude>,
}

/// Global frames (latitude/longitude): 0/5 AMSL, 3/6 relative to home, 10/11 terrain.
fn is_global_frame(frame: u8) -> bool {
    matches!(frame, 0 | 3 | 5 | 6 | 10 | 11)
}

impl MissionItem {
    /// An item for `command`, in `frame` at `x`/`y` (degrees·1e7, or local m·1e4) and `z`.
    pub fn new(seq: u16, command: MissionCommand, frame: u8, x: i32, y: i32, z: f32) -> Self {
        let radius = |r: Option<f64>| r.unwrap_or(0.0) as f32;
        let yaw = |y: Option<f64>| y.map_or(f32::NAN, |y| y as f32);
        let (command_id, params) = match command {
            MissionCommand::Waypoint { hold_s, accept_radius_m, yaw_deg } => {
                (cmd::NAV_WAYPOINT, [hold_s as f32, radius(accept_radius_m), 0.0, yaw(yaw_deg)])
            }
            MissionCommand::LoiterUnlimited { yaw_deg } => (cmd::NAV_LOITER_UNLIM, [0.0, 0.0, 0.0, yaw(yaw_deg)]),
            MissionCommand::LoiterTime { hold_s, accept_radius_m, yaw_deg } => {
                (cmd::NAV_LOITER_TIME, [hold_s as f32, radius(accept_radius_m), 0.0, yaw(yaw_deg)])
            }
            MissionCommand::ReturnToLaunch => (cmd::NAV_RETURN_TO_LAUNCH, [0.0; 4]),
            MissionCommand::Land { accept_radius_m } => (cmd::NAV_LAND, [0.0, radius(accept_radius_m), 0.0, 0.0]),
            MissionCommand::Takeoff => (cmd::NAV_TAKEOFF, [0.0; 4]),
            MissionCommand::Delay { seconds } => (cmd::NAV_DELAY, [seconds as f32, 0.0, 0.0, 0.0]),
            MissionCommand::Jump { target, repeats } => (cmd::DO_JUMP, [target as f32, f32::from(repeats), 0.0, 0.0]),
            MissionCommand::ChangeSpeed { speed_mps } => {
                (cmd::DO_CHANGE_SPEED, [1.0, speed_mps.unwrap_or(-1.0) as f32, -1.0, 0.0])
            }
            MissionCommand::ConditionYaw => (cmd::CONDITION_YAW, [0.0; 4]),
            MissionCommand::SetActuators { values } => {
                (cmd::DO_SET_ACTUATOR, [0, 1, 2, 3].map(|k| values[k].map_or(f32::NAN, |v| v as f32)))
            }
            MissionCommand::ArmDisarm { arm, force } => {
                (cmd::COMPONENT_ARM_DISARM, [f32::from(u8::from(arm)), if force { 21196.0 } else { 0.0 }, 0.0, 0.0])
            }
            MissionCommand::Unsupported(id) => (id, [0.0; 4]),
        };
        MissionItem {
            seq,
            command_id,
            frame,
            current: 0,
            autocontinue: 1,
            params,
            x,
            y,
            z,
            mission_type: MissionType::Mission,
        }
    }

    /// What the item asks.
    pub fn command(&self) -> MissionCommand {
        let p = self.params.map(f64::from);
        let accept_radius_m = (p[1] > 0.0).then_some(p[1]);
        let yaw_deg = p[3].is_finite().then_some(p[3]);
        match self.command_id {
            cmd::NAV_WAYPOINT => MissionCommand::Waypoint { hold_s: p[0].max(0.0), accept_radius_m, yaw_deg },
            cmd::NAV_LOITER_UNLIM => MissionCommand::LoiterUnlimited { yaw_deg },
            cmd::NAV_LOITER_TIME => MissionCommand::LoiterTime { hold_s: p[0].max(0.0), accept_radius_m, yaw_deg },
            cmd::NAV_RETURN_TO_LAUNCH => MissionCommand::ReturnToLaunch,
            cmd::NAV_LAND => MissionCommand::Land { accept_radius_m },
            cmd::NAV_TAKEOFF => MissionCommand::Takeoff,
            cmd::NAV_DELAY => MissionCommand::Delay { seconds: p[0].max(0.0) },
            cmd::DO_JUMP => MissionCommand::Jump { target: p[0].max(0.0) as usize, repeats: p[1].max(0.0) as u16 },
            cmd::DO_CHANGE_SPEED => {
                MissionCommand::ChangeSpeed { speed_mps: (p[1].is_finite() && p[1] > 0.0).then_some(p[1]) }
            }
            cmd::CONDITION_YAW => MissionCommand::ConditionYaw,
            cmd::DO_SET_ACTUATOR => {
                // p1..p4 as floats (NaN: unchanged), x/y as value·1e7 (INT32_MAX: unchanged).
                let int = |x: i32| (x != i32::MAX).then(|| f64::from(x) * 1e-7);
                let f = |v: f64| v.is_finite().then_some(v);
                let values = [f(p[0]), f(p[1]), f(p[2]), f(p[3]), int(self.x), int(self.y)];
                MissionCommand::SetActuators { values: values.map(|v| v.map(|v| v.clamp(-1.0, 1.0))) }
            }
            cmd::COMPONENT_ARM_DISARM => {
                MissionCommand::ArmDisarm { arm: p[0] > 0.5, force: (p[1] - 21196.0).abs() < 0.5 }
            }
            other => MissionCommand::Unsupported(other),
        }
    }

    /// The parameters (bit k = param k+1) item `command_id` may set, as PX4 checks them at upload
    /// (the parameters the MAVLink spec leaves unused for it, and those PX4 does not fly): params
    /// 1..4, and params 5..7 (x, y, z).
    fn param_masks(command_id: u16) -> (u8, u8) {
        match command_id {
            cmd::NAV_WAYPOINT => (0b1011, 0b111),
            cmd::NAV_LOITER_UNLIM => (0b1100, 0b111),
            cmd::NAV_LOITER_TIME => (0b1111, 0b111),
            cmd::NAV_RETURN_TO_LAUNCH => (0b0000, 0b111),
            cmd::NAV_LAND => (0b1011, 0b111),
            cmd::NAV_TAKEOFF => (0b1000, 0b111),
            cmd::NAV_DELAY => (0b1111, 0b000),
            cmd::CONDITION_YAW => (0b1111, 0b000),
            cmd::DO_JUMP => (0b0011, 0b000),
            cmd::DO_CHANGE_SPEED => (0b0111, 0b000),
            cmd::DO_SET_ACTUATOR => (0b1111, 0b111),
            cmd::COMPONENT_ARM_DISARM => (0b0011, 0b000),
            _ => (0b1111, 0b111),
        }
    }

    /// The first parameter (1..7) the item sets that its command does not use.
    fn unused_param_set(&self) -> Option<u8> {
        let (p1234, p567) = Self::param_masks(self.command_id);
        let set = |v: f32| v.is_finite() && v != 0.0;
        let set_int = |v: i32| v != 0 && v != i32::MAX;
        let p = self.params;
        let sets = [set(p[0]), set(p[1]), set(p[2]), set(p[3]), set_int(self.x), set_int(self.y), set(self.z)];
        let mask = u16::from(p1234) | (u16::from(p567) << 4);
        (0..7).find(|&k| sets[k] && mask & (1 << k) == 0).map(|k| k as u8 + 1)
    }

    /// Where the item is (the parts it gives).
    pub fn position(&self) -> ItemPosition {
        let horizontal = if is_global_frame(self.frame) {
            (self.x != 0 || self.y != 0)
                .then(|| Horizontal::LatLon { lat_deg: f64::from(self.x) * 1e-7, lon_deg: f64::from(self.y) * 1e-7 })
        } else if self.frame == 1 {
            Some(Horizontal::LocalNe { north_m: f64::from(self.x) * 1e-4, east_m: f64::from(self.y) * 1e-4 })
        } else {
            None
        };
        ItemPosition { horizontal, altitude: Altitude::in_frame(f64::from(self.z), Some(self.frame)) }
    }

    /// Why the item is refused at upload (Ok: the vehicle can fly it).
    pub fn check(&self) -> Result<(), MissionResult> {
        let command = self.command();
        if matches!(command, MissionCommand::Unsupported(_)) {
            return Err(MissionResult::Unsupported);
        }
        if !matches!(self.frame, 0 | 1 | 2 | 3 | 5 | 6 | 10 | 11) {
            return Err(MissionResult::UnsupportedFrame);
        }
        if let Some(k) = self.unused_param_set() {
            return Err(MissionResult::InvalidParam(k));
        }
        // Only a waypoint must say where it is; the others may leave their altitude out.
        let finite_z = self.z.is_finite() || !matches!(command, MissionCommand::Waypoint { .. });
        let positional = matches!(
            command,
            MissionCommand::Waypoint { .. }
                | MissionCommand::LoiterUnlimited { .. }
                | MissionCommand::LoiterTime { .. }
                | MissionCommand::ReturnToLaunch
                | MissionCommand::Land { .. }
                | MissionCommand::Takeoff
        );
        let sane_ll =
            (-900_000_000..=900_000_000).contains(&self.x) && (-1_800_000_000..=1_800_000_000).contains(&self.y);
        let sane_z = !positional || self.z.abs() <= 1e5;
        if !finite_z || (positional && is_global_frame(self.frame) && !sane_ll) || !sane_z {
            return Err(MissionResult::Invalid);
        }
        Ok(())
    }

    /// Why a rally-plan item is refused at upload: rally points (NAV_RALLY_POINT) and the approach
    /// loiters that may follow one (NAV_LOITER_TO_ALT), at a sane global position.
    pub fn check_rally(&self) -> Result<(), MissionResult> {
        if !matches!(self.command_id, cmd::NAV_RALLY_POINT | cmd::NAV_LOITER_TO_ALT) {
            return Err(MissionResult::Unsupported);
        }
        if !is_global_frame(self.frame) {
            return Err(MissionResult::UnsupportedFrame);
        }
        let sane_ll =
            (-900_000_000..=900_000_000).contains(&self.x) && (-1_800_000_000..=1_800_000_000).contains(&self.y);
        if !sane_ll || !self.z.is_finite() || self.z.abs() > 1e5 {
            return Err(MissionResult::Invalid);
        }
        Ok(())
    }

    /// A rally point (not an approach loiter).
    pub fn is_rally_point(&self) -> bool {
        self.command_id == cmd::NAV_RALLY_POINT
    }

    /// What a fence-plan item is (None: not a fence command); param1 is the vertex count or the
    /// radius, as MAVLink's NAV_FENCE_* commands define it.
    pub fn fence(&self) -> Option<FenceItem> {
        let p1 = f64::from(self.params[0]);
        let vertex = |inclusion| FenceItem::Vertex { inclusion, vertex_count: p1.round().clamp(0.0, 65535.0) as u16 };
        match self.command_id {
            cmd::NAV_FENCE_POLYGON_VERTEX_INCLUSION => Some(vertex(true)),
            cmd::NAV_FENCE_POLYGON_VERTEX_EXCLUSION => Some(vertex(false)),
            cmd::NAV_FENCE_CIRCLE_INCLUSION => Some(FenceItem::Circle { inclusion: true, radius_m: p1 }),
            cmd::NAV_FENCE_CIRCLE_EXCLUSION => Some(FenceItem::Circle { inclusion: false, radius_m: p1 }),
            cmd::NAV_FENCE_RETURN_POINT => Some(FenceItem::ReturnPoint),
            _ => None,
        }
    }

    /// The item as the fence plan keeps it: a polygon vertex's count rounded to the whole number
    /// it stands for.
    pub fn fence_normalized(mut self) -> Self {
        if matches!(self.fence(), Some(FenceItem::Vertex { .. })) {
            self.params[0] = self.params[0].round();
        }
        self
    }

    /// Latitude and longitude, degrees.
    pub fn lat_lon_deg(&self) -> (f64, f64) {
        (f64::from(self.x) * 1e-7, f64::from(self.y) * 1e-7)
    }

    /// Why a fence-plan item is refused at upload: a NAV_FENCE_* command, in a global frame, at a
    /// sane position, with a vertex count of at least 3 (rounded) or a finite radius above 0 in
    /// param1.
    pub fn check_fence(&self) -> Result<(), MissionResult> {
        let Some(fence) = self.fence() else { return Err(MissionResult::Unsupported) };
        if !is_global_frame(self.frame) {
            return Err(MissionResult::UnsupportedFrame);
        }
        let sane_ll =
            (-900_000_000..=900_000_000).contains(&self.x) && (-1_800_000_000..=1_800_000_000).contains(&self.y);
        if !sane_ll {
            return Err(MissionResult::Invalid);
        }
        let p1 = self.params[0];
        let bad_param1 = match fence {
            // PX4 rounds the count to the nearest whole number (2.5 and 3.4 are 3).
            FenceItem::Vertex { .. } => !(p1.is_finite() && p1.round() >= 3.0 && p1.round() <= 1000.0),
            FenceItem::Circle { radius_m, .. } => !(radius_m.is_finite() && radius_m > 0.0),
            FenceItem::ReturnPoint => false,
        };
        if bad_param1 {
            return Err(MissionResult::InvalidParam(1));
        }
        Ok(())
    }

    /// MISSION_ITEM_INT or MISSION_ITEM payload bytes (zero-filled to 38), already checked to be
    /// addressed to us.
    pub(super) fn from_payload(p: &[u8], int: bool) -> Self {
        let frame = p[34];
        let (x, y) = if int {
            (i32_at(p, 16), i32_at(p, 20))
        } else {
            let scale = if is_global_frame(frame) { 1e7 } else { 1e4 };
            ((f64::from(f32_at(p, 16)) * scale).round() as i32, (f64::from(f32_at(p, 20)) * scale).round() as i32)
        };
        MissionItem {
            params: [f32_at(p, 0), f32_at(p, 4), f32_at(p, 8), f32_at(p, 12)],
            x,
            y,
            z: f32_at(p, 24),
            seq: u16_at(p, 28),
            command_id: u16_at(p, 30),
            frame,
            current: p[35],
            autocontinue: p[36],
            mission_type: MissionType::from_wire(p[37]),
        }
    }
}

/// Why a whole fence plan is refused once its last item arrived: each polygon is a run of exactly
/// its vertex count of vertices of one kind, every vertex of the run giving that count
/// (MAV_MISSION_INVALID_PARAM1 otherwise, as the count is param1).
pub fn check_fence_plan(items: &[MissionItem]) -> Result<(), MissionResult> {
    let mut i = 0;
    while i < items.len() {
        match items[i].fence() {
            Some(FenceItem::Vertex { inclusion, vertex_count }) => {
                let n = usize::from(vertex_count);
                let run = items.get(i..i + n).ok_or(MissionResult::InvalidParam(1))?;
                let same = |item: &MissionItem| item.fence() == Some(FenceItem::Vertex { inclusion, vertex_count });
                if !run.iter().all(same) {
                    return Err(MissionResult::InvalidParam(1));
                }
                i += n;
            }
            Some(_) => i += 1,
            None => return Err(MissionResult::Unsupported),
        }
    }
    Ok(())
}

/// A mission-protocol message to the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MissionMessage {
    Count { count: u16, mission_type: MissionType, opaque_id: u32 },
    Item(MissionItem),
    Request { seq: u16, mission_type: MissionType },
    RequestList { mission_type: MissionType },
    Ack { result: u8, mission_type: MissionType },
    ClearAll { mission_type: MissionType },
    SetCurrent { seq: u16 },
}

/// The payload of MISSION_ITEM(_INT), zero-filled.
pub(super) fn item_payload(payload: &[u8]) -> Vec<u8> {
    padded(payload, 38)
}

pub fn mission_request_int(seq: u16, mission_type: MissionType, target: (u8, u8)) -> Payload {
    Payload::of(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq,
        target_system: target.0,
        target_component: target.1,
        mission_type: mission_type.dialect(),
    }))
}

pub fn mission_count(count: u16, mission_type: MissionType, opaque_id: u32, target: (u8, u8)) -> Payload {
    Payload::of(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count,
        target_system: target.0,
        target_component: target.1,
        mission_type: mission_type.dialect(),
        opaque_id,
    }))
}

/// MISSION_ACK, built by hand so that any mission type is echoed as it came.
pub fn mission_ack(result: MissionResult, mission_type: MissionType, opaque_id: u32, target: (u8, u8)) -> Payload {
    let mut b = vec![target.0, target.1, result.code(), mission_type.to_wire()];
    b.extend_from_slice(&opaque_id.to_le_bytes());
    Payload::raw(id::MISSION_ACK, b)
}

/// MISSION_ITEM_INT, built by hand (the item's command number as stored).
pub fn mission_item_int(item: &MissionItem, target: (u8, u8)) -> Payload {
    let mut b = Vec::with_capacity(38);
    for p in item.params {
        b.extend_from_slice(&p.to_le_bytes());
    }
    b.extend_from_slice(&item.x.to_le_bytes());
    b.extend_from_slice(&item.y.to_le_bytes());
    b.extend_from_slice(&item.z.to_le_bytes());
    b.extend_from_slice(&item.seq.to_le_bytes());
    b.extend_from_slice(&item.command_id.to_le_bytes());
    b.extend_from_slice(&[
        target.0,
        target.1,
        item.frame,
        item.current,
        item.autocontinue,
        item.mission_type.to_wire(),
    ]);
    Payload::raw(id::MISSION_ITEM_INT, b)
}

pub fn mission_item_reached(seq: u16) -> Payload {
    Payload::of(&MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_mean_what_px4_reads_and_encode_back() {
        for command in [
            MissionCommand::Waypoint { hold_s: 1.0, accept_radius_m: Some(0.5), yaw_deg: None },
            MissionCommand::LoiterTime { hold_s: 2.0, accept_radius_m: None, yaw_deg: Some(90.0) },
            MissionCommand::Jump { target: 1, repeats: 2 },
            MissionCommand::ChangeSpeed { speed_mps: Some(3.0) },
            MissionCommand::Land { accept_radius_m: None },
            MissionCommand::Takeoff,
        ] {
            assert_eq!(MissionItem::new(0, command, 3, 0, 0, 5.0).command(), command);
        }
        let item = MissionItem::new(0, MissionCommand::Takeoff, 6, 473_977_420, 85_455_940, 10.0);
        let pos = item.position();
        assert_eq!(pos.altitude, Some(Altitude::AboveHome(10.0)));
        assert!(
            matches!(pos.horizontal, Some(Horizontal::LatLon { lat_deg, .. }) if (lat_deg - 47.397742).abs() < 1e-9)
        );
        let local = MissionItem::new(0, MissionCommand::Takeoff, 1, 50_000, 0, -5.0).position();
        assert_eq!(local.horizontal, Some(Horizontal::LocalNe { north_m: 5.0, east_m: 0.0 }));
        assert_eq!(local.altitude, Some(Altitude::LocalDown(-5.0)));
        let unknown = MissionItem::new(0, MissionCommand::Unsupported(31000), 3, 0, 0, 0.0);
        assert_eq!(unknown.check(), Err(MissionResult::Unsupported));
        let nan_waypoint = MissionItem::new(
            0,
            MissionCommand::Waypoint { hold_s: 0.0, accept_radius_m: None, yaw_deg: None },
            3,
            0,
            0,
            f32::NAN,
        );
        assert_eq!(nan_waypoint.check(), Err(MissionResult::Invalid));
    }

    #[test]
    fn unused_parameters_set_are_invalid_param_n_and_actuator_and_arm_items_keep_their_fields() {
        let raw = |command_id: u16, frame: u8, params: [f32; 4], x: i32, y: i32, z: f32| MissionItem {
            seq: 0,
            command_id,
            frame,
            current: 0,
            autocontinue: 1,
            params,
            x,
            y,
            z,
            mission_type: MissionType::Mission,
        };
        let nan = f32::NAN;
        let (lat, lon) = (473_977_420, 85_456_060);
        assert_eq!(raw(16, 5, [0.0, 2.0, nan, nan], lat, lon, 50.0).check(), Ok(()));
        assert_eq!(raw(16, 5, [0.0, 2.0, 1.0, nan], lat, lon, 50.0).check(), Err(MissionResult::InvalidParam(3)));
        assert_eq!(raw(20, 5, [1.0, nan, nan, nan], lat, lon, 50.0).check(), Err(MissionResult::InvalidParam(1)));
        assert_eq!(raw(93, 2, [10.0, nan, nan, nan], 42, 0, 0.0).check(), Err(MissionResult::InvalidParam(5)));
        assert_eq!(raw(22, 5, [nan, 5.0, nan, nan], lat, lon, 50.0).check(), Err(MissionResult::InvalidParam(2)));
        assert_eq!(MissionResult::InvalidParam(3).code(), 8);
        // COMPONENT_ARM_DISARM in a global frame, x/y unset.
        let arm = raw(400, 3, [1.0, nan, nan, nan], i32::MAX, i32::MAX, nan);
        assert_eq!(arm.check(), Ok(()));
        assert_eq!(arm.command(), MissionCommand::ArmDisarm { arm: true, force: false });
        assert_eq!(raw(400, 3, [1.0, nan, nan, nan], 5, i32::MAX, nan).check(), Err(MissionResult::InvalidParam(5)));
        // DO_SET_ACTUATOR: x/y scaled by 1e7, INT32_MAX unchanged.
        let set = raw(187, 2, [nan; 4], 5_000_000, i32::MAX, 0.0);
        assert_eq!(set.check(), Ok(()));
        assert_eq!(set.command(), MissionCommand::SetActuators { values: [None, None, None, None, Some(0.5), None] });
    }
}

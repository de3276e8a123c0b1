//! The mission protocol (upload, download, clear) as a pure state machine, and the stored plans:
//! the mission, the rally points (MAV_MISSION_TYPE_RALLY: safe points a return may go to) and the
//! geofence (MAV_MISSION_TYPE_FENCE: inclusion and exclusion polygons and circles, a return point).
//! Retry timing: re-request an item after 250 ms (the first after 1500 ms), at most 5 times, then
//! cancel. The retry clock is passed in (`link_s`, the wall clock:
//! it paces a conversation with a client that lives in wall time).

use super::reply::{Client, Reply};
use crate::link::codec::mission::{mission_ack, mission_count, mission_item_int, mission_request_int};
use crate::link::codec::{check_fence_plan, MissionItem, MissionResult, MissionType};

/// Most items accepted in one mission.
pub const MAX_ITEMS: u16 = 1000;
const FIRST_RETRY_S: f64 = 1.5;
const MISSION: MissionType = MissionType::Mission;
const ITEM_RETRY_S: f64 = 0.25;
const MAX_RETRIES: u32 = 5;

#[derive(Debug, Clone)]
struct Upload {
    client: Client,
    mission_type: MissionType,
    count: u16,
    items: Vec<MissionItem>,
    last_request_s: f64,
    retries: u32,
}

/// The stored plans and an upload in progress (the old plan stays until the final ACK).
#[derive(Debug, Clone, Default)]
pub struct MissionStore {
    /// The mission.
    pub items: Vec<MissionItem>,
    /// Changes with every accepted upload or clear of the mission (MISSION_ACK/COUNT opaque_id).
    pub opaque_id: u32,
    /// The rally points (NAV_RALLY_POINT items, and the approach loiters that may follow them).
    pub rally: Vec<MissionItem>,
    pub rally_opaque_id: u32,
    /// The geofence (NAV_FENCE_* items; a polygon is its run of vertices).
    pub fence: Vec<MissionItem>,
    /// Changes with every accepted upload or clear of the fence (the commander rebuilds the fence
    /// when it changes, as PX4's navigator does).
    pub fence_opaque_id: u32,
    upload: Option<Upload>,
}

/// What an accepted change means for execution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    None,
    /// The mission was replaced or cleared.
    Replaced,
    /// The rally points were replaced or cleared.
    Rally,
    /// The fence was replaced or cleared.
    Fence,
}

fn target(c: Client) -> (u8, u8) {
    (c.sysid, c.compid)
}

impl MissionStore {
    /// The stored plan of `mission_type` and its opaque id; None for a type the vehicle does not
    /// store.
    pub fn plan(&self, mission_type: MissionType) -> Option<(&[MissionItem], u32)> {
        match mission_type {
            MissionType::Mission => Some((&self.items, self.opaque_id)),
            MissionType::Rally => Some((&self.rally, self.rally_opaque_id)),
            MissionType::Fence => Some((&self.fence, self.fence_opaque_id)),
            _ => None,
        }
    }

    fn plan_mut(&mut self, mission_type: MissionType) -> Option<(&mut Vec<MissionItem>, &mut u32, Change)> {
        match mission_type {
            MissionType::Mission => Some((&mut self.items, &mut self.opaque_id, Change::Replaced)),
            MissionType::Rally => Some((&mut self.rally, &mut self.rally_opaque_id, Change::Rally)),
            MissionType::Fence => Some((&mut self.fence, &mut self.fence_opaque_id, Change::Fence)),
            _ => None,
        }
    }

    /// Stores `items` as the plan of `mission_type`; its new opaque id and what changed.
    fn replace(&mut self, mission_type: MissionType, items: Vec<MissionItem>) -> (u32, Change) {
        match self.plan_mut(mission_type) {
            Some((plan, opaque_id, change)) => {
                *plan = items;
                *opaque_id = opaque_id.wrapping_add(1).max(1);
                (*opaque_id, change)
            }
            None => (0, Change::None),
        }
    }

    /// MISSION_COUNT: start an upload (count 0 = clear).
    pub fn on_count(
        &mut self,
        client: Client,
        count: u16,
        mission_type: MissionType,
        link_s: f64,
        out: &mut Vec<Reply>,
    ) -> Change {
        if self.plan(mission_type).is_none() {
            out.push(Reply::to(client, mission_ack(MissionResult::Unsupported, mission_type, 0, target(client))));
            return Change::None;
        }
        if count > MAX_ITEMS {
            out.push(Reply::to(client, mission_ack(MissionResult::NoSpace, mission_type, 0, target(client))));
            return Change::None;
        }
        if count == 0 {
            self.upload = None;
            return self.clear(client, mission_type, out);
        }
        self.upload = Some(Upload {
            client,
            mission_type,
            count,
            items: Vec::with_capacity(count.into()),
            last_request_s: link_s,
            retries: 0,
        });
        out.push(Reply::to(client, mission_request_int(0, mission_type, target(client))));
        Change::None
    }

    /// MISSION_ITEM(_INT) during an upload.
    pub fn on_item(&mut self, client: Client, item: MissionItem, link_s: f64, out: &mut Vec<Reply>) -> Change {
        let Some(up) = self.upload.as_mut().filter(|u| u.client == client) else {
            return Change::None; // no upload from this client: ignore (spec)
        };
        let kind = up.mission_type;
        let expected = up.items.len() as u16;
        if item.seq != expected {
            // Out of sequence: drop it and ask again for the expected one (not an error).
            if item.seq < expected {
                return Change::None;
            }
            out.push(Reply::to(client, mission_request_int(expected, kind, target(client))));
            return Change::None;
        }
        let checked = match kind {
            MissionType::Rally => item.check_rally(),
            MissionType::Fence => item.check_fence(),
            _ => item.check(),
        };
        if let Err(result) = checked {
            self.upload = None;
            out.push(Reply::to(client, mission_ack(result, kind, 0, target(client))));
            return Change::None;
        }
        let mut item = if kind == MissionType::Fence { item.fence_normalized() } else { item };
        item.mission_type = kind;
        up.items.push(item);
        up.retries = 0;
        up.last_request_s = link_s;
        if up.items.len() == usize::from(up.count) {
            let up = self.upload.take().expect("upload in progress");
            if kind == MissionType::Fence {
                if let Err(result) = check_fence_plan(&up.items) {
                    out.push(Reply::to(client, mission_ack(result, kind, 0, target(client))));
                    return Change::None;
                }
            }
            let (opaque_id, change) = self.replace(kind, up.items);
            out.push(Reply::to(client, mission_ack(MissionResult::Accepted, kind, opaque_id, target(client))));
            return change;
        }
        out.push(Reply::to(client, mission_request_int(up.items.len() as u16, kind, target(client))));
        Change::None
    }

    /// Retries of an upload that stalled (call every tick).
    pub fn tick(&mut self, link_s: f64, out: &mut Vec<Reply>) {
        let Some(up) = self.upload.as_mut() else { return };
        let timeout = if up.items.is_empty() { FIRST_RETRY_S } else { ITEM_RETRY_S };
        if link_s - up.last_request_s < timeout {
            return;
        }
        let kind = up.mission_type;
        if up.retries >= MAX_RETRIES {
            let client = up.client;
            self.upload = None;
            out.push(Reply::to(client, mission_ack(MissionResult::OperationCancelled, kind, 0, target(client))));
            return;
        }
        up.retries += 1;
        up.last_request_s = link_s;
        out.push(Reply::to(up.client, mission_request_int(up.items.len() as u16, kind, target(up.client))));
    }

    /// MISSION_REQUEST_LIST: start a download (a type not stored has no items).
    pub fn on_request_list(&self, client: Client, mission_type: MissionType, out: &mut Vec<Reply>) {
        let (count, opaque_id) = self.plan(mission_type).map_or((0, 0), |(items, id)| (items.len() as u16, id));
        out.push(Reply::to(client, mission_count(count, mission_type, opaque_id, target(client))));
    }

    /// MISSION_REQUEST(_INT) during a download.
    pub fn on_request(&self, client: Client, seq: u16, mission_type: MissionType, out: &mut Vec<Reply>) {
        match self.plan(mission_type).and_then(|(items, _)| items.get(usize::from(seq))) {
            Some(item) => out.push(Reply::to(client, mission_item_int(item, target(client)))),
            None => out
                .push(Reply::to(client, mission_ack(MissionResult::InvalidSequence, mission_type, 0, target(client)))),
        }
    }

    /// MISSION_CLEAR_ALL of `mission_type` (All: every stored plan); what changed (the mission
    /// when All: the rally points and the fence are read by their opaque ids).
    pub fn clear(&mut self, client: Client, mission_type: MissionType, out: &mut Vec<Reply>) -> Change {
        let (opaque_id, change) = if mission_type == MissionType::All {
            self.replace(MissionType::Rally, Vec::new());
            self.replace(MissionType::Fence, Vec::new());
            self.replace(MISSION, Vec::new())
        } else {
            self.replace(mission_type, Vec::new())
        };
        out.push(Reply::to(client, mission_ack(MissionResult::Accepted, mission_type, opaque_id, target(client))));
        change
    }

    pub fn upload_in_progress(&self) -> bool {
        self.upload.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::MissionCommand;
    use crate::link::wire::frames_in_datagram;
    use crate::link::PeerId;

    const GCS: Client = Client { peer: PeerId { link: 0, peer: 1 }, sysid: 255, compid: 190 };

    fn waypoint(seq: u16) -> MissionItem {
        let command = MissionCommand::Waypoint { hold_s: 0.0, accept_radius_m: Some(1.0), yaw_deg: None };
        MissionItem::new(seq, command, 6, 473_977_420 + i32::from(seq) * 100, 85_455_940, 10.0)
    }

    fn ids(out: &[Reply]) -> Vec<u32> {
        out.iter().map(|r| r.payload.message_id).collect()
    }

    #[test]
    fn upload_requests_each_item_then_acks_and_replaces_atomically() {
        let mut store = MissionStore::default();
        let mut out = Vec::new();
        store.on_count(GCS, 3, MISSION, 0.0, &mut out);
        assert_eq!(ids(&out), [51]);
        for seq in 0..3 {
            out.clear();
            assert!(store.items.is_empty(), "old mission kept until the end");
            let change = store.on_item(GCS, waypoint(seq), 0.1, &mut out);
            assert_eq!(change == Change::Replaced, seq == 2);
        }
        assert_eq!(ids(&out), [47]);
        assert_eq!(store.items.len(), 3);
    }

    #[test]
    fn out_of_sequence_items_are_re_requested_and_stalls_retried_then_cancelled() {
        let mut store = MissionStore::default();
        let mut out = Vec::new();
        store.on_count(GCS, 2, MISSION, 0.0, &mut out);
        out.clear();
        store.on_item(GCS, waypoint(1), 0.1, &mut out);
        assert_eq!(ids(&out), [51], "asks for 0 again");
        out.clear();
        store.on_item(GCS, waypoint(0), 0.2, &mut out);
        out.clear();
        let mut t = 0.2;
        for _ in 0..5 {
            t += 0.26;
            store.tick(t, &mut out);
        }
        assert_eq!(ids(&out), [51; 5]);
        out.clear();
        store.tick(t + 0.26, &mut out);
        assert_eq!(ids(&out), [47]);
        assert!(!store.upload_in_progress());
        let ack = frames_in_datagram(&crate::link::wire::encode_v2(
            crate::link::wire::Sender { system_id: 1, component_id: 1 },
            0,
            &out[0].payload,
            None,
        ));
        assert_eq!(ack[0].payload[2], MissionResult::OperationCancelled.code());
    }

    #[test]
    fn rally_points_are_a_plan_of_their_own() {
        let mut store = MissionStore::default();
        let mut out = Vec::new();
        let rally = MissionType::Rally;
        store.on_count(GCS, 1, rally, 0.0, &mut out);
        assert_eq!(out[0].payload.bytes.last(), Some(&2), "MISSION_REQUEST_INT for the rally plan");
        out.clear();
        let point = MissionItem::new(0, MissionCommand::Unsupported(5100), 6, 473_977_420, 85_455_940, 0.0);
        assert_eq!(store.on_item(GCS, point, 0.1, &mut out), Change::Rally);
        assert_eq!((store.rally.len(), store.items.len()), (1, 0), "the mission is untouched");
        assert_eq!(out[0].payload.bytes[2..4], [MissionResult::Accepted.code(), 2]);
        out.clear();
        store.on_request_list(GCS, rally, &mut out);
        assert_eq!(u16::from_le_bytes([out[0].payload.bytes[0], out[0].payload.bytes[1]]), 1);
        // A waypoint is no rally point.
        out.clear();
        store.on_count(GCS, 1, rally, 0.2, &mut out);
        out.clear();
        store.on_item(GCS, waypoint(0), 0.3, &mut out);
        assert_eq!(out[0].payload.bytes[2], MissionResult::Unsupported.code());
        assert_eq!(store.rally.len(), 1);
        out.clear();
        assert_eq!(store.clear(GCS, rally, &mut out), Change::Rally);
        assert!(store.rally.is_empty());
    }

    /// A fence item of command `id` at (lat, lon)·1e7 with param1 `p1`, frame GLOBAL_INT.
    fn fence_item(seq: u16, id: u16, p1: f32, lat: i32, lon: i32) -> MissionItem {
        let mut item = MissionItem::new(seq, MissionCommand::Unsupported(id), 5, lat, lon, 0.0);
        item.params[0] = p1;
        item
    }

    /// Uploads `items` as the fence; the final MISSION_ACK's result and what changed.
    fn upload_fence(store: &mut MissionStore, items: &[MissionItem]) -> (u8, Change) {
        let mut out = Vec::new();
        store.on_count(GCS, items.len() as u16, MissionType::Fence, 0.0, &mut out);
        let mut change = Change::None;
        for item in items {
            out.clear();
            change = store.on_item(GCS, *item, 0.1, &mut out);
            if out[0].payload.message_id == 47 {
                break;
            }
        }
        assert_eq!(out[0].payload.message_id, 47, "the upload ends with MISSION_ACK");
        assert_eq!(out[0].payload.bytes[3], 1, "for the fence plan");
        (out[0].payload.bytes[2], change)
    }

    #[test]
    fn fences_are_a_plan_of_their_own_checked_item_by_item_and_as_a_whole() {
        let mut store = MissionStore::default();
        let (lat, lon) = (473_977_420, 85_455_940);
        let square: Vec<MissionItem> = (0..4)
            .map(|k| {
                fence_item(
                    k,
                    5001,
                    4.0,
                    lat + [1, 1, -1, -1][k as usize] * 5000,
                    lon + [-1, 1, 1, -1][k as usize] * 5000,
                )
            })
            .collect();
        let mut plan = square.clone();
        plan.push(fence_item(4, 5004, 20.0, lat + 1000, lon));
        plan.push(fence_item(5, 5000, 0.0, lat, lon));
        assert_eq!(upload_fence(&mut store, &plan), (MissionResult::Accepted.code(), Change::Fence));
        assert_eq!((store.fence.len(), store.items.len(), store.rally.len()), (6, 0, 0));
        let id = store.fence_opaque_id;
        assert!(id > 0);
        let mut out = Vec::new();
        store.on_request_list(GCS, MissionType::Fence, &mut out);
        assert_eq!(u16::from_le_bytes([out[0].payload.bytes[0], out[0].payload.bytes[1]]), 6);
        out.clear();
        store.on_request(GCS, 4, MissionType::Fence, &mut out);
        let b = &out[0].payload.bytes;
        let (p1, command, mission_type) =
            (f32::from_le_bytes([b[0], b[1], b[2], b[3]]), u16::from_le_bytes([b[30], b[31]]), b[37]);
        assert_eq!((p1, command, mission_type), (20.0, 5004, 1), "MISSION_ITEM_INT as uploaded");

        // Refused, the stored fence kept: a polygon of two vertices, a count the run does not
        // keep, a run cut short, a zero radius, a local frame, a mission command.
        let two: Vec<MissionItem> = (0..2).map(|k| fence_item(k, 5001, 2.0, lat + k as i32, lon)).collect();
        let mut short = square[..3].to_vec();
        let mut mixed = square.clone();
        mixed[2] = fence_item(2, 5002, 4.0, lat, lon);
        let mut recount = square.clone();
        recount[1].params[0] = 5.0;
        short[2].seq = 2;
        let mut local = fence_item(0, 5003, 10.0, 0, 0);
        local.frame = 1;
        for (items, result) in [
            (two, MissionResult::InvalidParam(1)),
            (short, MissionResult::InvalidParam(1)),
            (mixed, MissionResult::InvalidParam(1)),
            (recount, MissionResult::InvalidParam(1)),
            (vec![fence_item(0, 5003, 0.0, lat, lon)], MissionResult::InvalidParam(1)),
            (vec![fence_item(0, 5003, f32::NAN, lat, lon)], MissionResult::InvalidParam(1)),
            (vec![local], MissionResult::UnsupportedFrame),
            (vec![waypoint(0)], MissionResult::Unsupported),
        ] {
            assert_eq!(upload_fence(&mut store, &items), (result.code(), Change::None), "{items:?}");
            assert_eq!((store.fence.len(), store.fence_opaque_id), (6, id), "the old fence stays");
        }
        out.clear();
        assert_eq!(store.clear(GCS, MissionType::Fence, &mut out), Change::Fence);
        assert!(store.fence.is_empty() && store.fence_opaque_id != id);
        upload_fence(&mut store, &plan);
        out.clear();
        store.clear(GCS, MissionType::All, &mut out);
        assert!(store.fence.is_empty(), "clear all clears the fence too");
    }

    #[test]
    fn unsupported_items_cancel_the_upload() {
        let mut store = MissionStore::default();
        let mut out = Vec::new();
        store.on_count(GCS, 1, MISSION, 0.0, &mut out);
        out.clear();
        let item = MissionItem::new(0, MissionCommand::Unsupported(31000), 6, 0, 0, 10.0);
        store.on_item(GCS, item, 0.1, &mut out);
        assert_eq!(ids(&out), [47]);
        assert_eq!(out[0].payload.bytes[2], MissionResult::Unsupported.code());
        assert!(!store.upload_in_progress());
    }
}

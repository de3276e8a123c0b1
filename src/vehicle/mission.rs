//! The mission protocol (upload, download, clear) as a pure state machine, and the stored mission.
//! Retry timing of design/mavlink.md §3.4: re-request an item after 250 ms (the first after
//! 1500 ms), at most 5 times, then cancel. The retry clock is passed in (`link_s`, the wall clock:
//! it paces a conversation with a client that lives in wall time).

use super::reply::{Client, Reply};
use crate::link::codec::{self, mission_result, MissionItem};

/// The mission items the vehicle flies (multicopter subset of PX4).
pub const SUPPORTED_ITEMS: [u16; 10] = [16, 17, 19, 20, 21, 22, 93, 177, 178, 115];
/// Most items accepted in one mission.
pub const MAX_ITEMS: u16 = 1000;
const FIRST_RETRY_S: f64 = 1.5;
const ITEM_RETRY_S: f64 = 0.25;
const MAX_RETRIES: u32 = 5;

#[derive(Debug, Clone)]
struct Upload {
    client: Client,
    count: u16,
    items: Vec<MissionItem>,
    last_request_s: f64,
    retries: u32,
}

/// The stored mission and an upload in progress (the old mission stays until the final ACK).
#[derive(Debug, Clone, Default)]
pub struct MissionStore {
    pub items: Vec<MissionItem>,
    /// Changes with every accepted upload or clear (MISSION_ACK/COUNT opaque_id).
    pub opaque_id: u32,
    upload: Option<Upload>,
}

/// What an accepted mission change means for execution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    None,
    Replaced,
}

fn target(c: Client) -> (u8, u8) {
    (c.sysid, c.compid)
}

impl MissionStore {
    /// MISSION_COUNT: start an upload (count 0 = clear).
    pub fn on_count(
        &mut self,
        client: Client,
        count: u16,
        mission_type: u8,
        link_s: f64,
        out: &mut Vec<Reply>,
    ) -> Change {
        if mission_type != 0 {
            out.push(Reply::to(
                client,
                codec::mission_ack(mission_result::UNSUPPORTED, mission_type, 0, target(client)),
            ));
            return Change::None;
        }
        if count > MAX_ITEMS {
            out.push(Reply::to(client, codec::mission_ack(mission_result::NO_SPACE, 0, 0, target(client))));
            return Change::None;
        }
        if count == 0 {
            self.upload = None;
            return self.clear(client, out);
        }
        self.upload =
            Some(Upload { client, count, items: Vec::with_capacity(count.into()), last_request_s: link_s, retries: 0 });
        out.push(Reply::to(client, codec::mission_request_int(0, 0, target(client))));
        Change::None
    }

    /// MISSION_ITEM(_INT) during an upload.
    pub fn on_item(&mut self, client: Client, item: MissionItem, link_s: f64, out: &mut Vec<Reply>) -> Change {
        let Some(up) = self.upload.as_mut().filter(|u| u.client == client) else {
            return Change::None; // no upload from this client: ignore (spec)
        };
        let expected = up.items.len() as u16;
        if item.seq != expected {
            // Out of sequence: drop it and ask again for the expected one (not an error).
            if item.seq < expected {
                return Change::None;
            }
            out.push(Reply::to(client, codec::mission_request_int(expected, 0, target(client))));
            return Change::None;
        }
        if let Some(result) = validate(&item) {
            self.upload = None;
            out.push(Reply::to(client, codec::mission_ack(result, 0, 0, target(client))));
            return Change::None;
        }
        up.items.push(item);
        up.retries = 0;
        up.last_request_s = link_s;
        if up.items.len() == usize::from(up.count) {
            let up = self.upload.take().expect("upload in progress");
            self.items = up.items;
            self.opaque_id = self.opaque_id.wrapping_add(1).max(1);
            out.push(Reply::to(
                client,
                codec::mission_ack(mission_result::ACCEPTED, 0, self.opaque_id, target(client)),
            ));
            return Change::Replaced;
        }
        out.push(Reply::to(client, codec::mission_request_int(up.items.len() as u16, 0, target(client))));
        Change::None
    }

    /// Retries of an upload that stalled (call every tick).
    pub fn tick(&mut self, link_s: f64, out: &mut Vec<Reply>) {
        let Some(up) = self.upload.as_mut() else { return };
        let timeout = if up.items.is_empty() { FIRST_RETRY_S } else { ITEM_RETRY_S };
        if link_s - up.last_request_s < timeout {
            return;
        }
        if up.retries >= MAX_RETRIES {
            let client = up.client;
            self.upload = None;
            out.push(Reply::to(client, codec::mission_ack(mission_result::OPERATION_CANCELLED, 0, 0, target(client))));
            return;
        }
        up.retries += 1;
        up.last_request_s = link_s;
        out.push(Reply::to(up.client, codec::mission_request_int(up.items.len() as u16, 0, target(up.client))));
    }

    /// MISSION_REQUEST_LIST: start a download.
    pub fn on_request_list(&self, client: Client, mission_type: u8, out: &mut Vec<Reply>) {
        let count = if mission_type == 0 { self.items.len() as u16 } else { 0 };
        out.push(Reply::to(client, codec::mission_count(count, mission_type, self.opaque_id, target(client))));
    }

    /// MISSION_REQUEST(_INT) during a download.
    pub fn on_request(&self, client: Client, seq: u16, mission_type: u8, out: &mut Vec<Reply>) {
        match self.items.get(usize::from(seq)).filter(|_| mission_type == 0) {
            Some(item) => out.push(Reply::to(client, codec::mission_item_int(item, target(client)))),
            None => out.push(Reply::to(
                client,
                codec::mission_ack(mission_result::INVALID_SEQUENCE, mission_type, 0, target(client)),
            )),
        }
    }

    /// MISSION_CLEAR_ALL.
    pub fn clear(&mut self, client: Client, out: &mut Vec<Reply>) -> Change {
        self.items.clear();
        self.opaque_id = self.opaque_id.wrapping_add(1).max(1);
        out.push(Reply::to(client, codec::mission_ack(mission_result::ACCEPTED, 0, self.opaque_id, target(client))));
        Change::Replaced
    }

    pub fn upload_in_progress(&self) -> bool {
        self.upload.is_some()
    }
}

/// Why an item is refused at upload (None: accepted).
fn validate(item: &MissionItem) -> Option<u8> {
    if !SUPPORTED_ITEMS.contains(&item.command) {
        return Some(mission_result::UNSUPPORTED);
    }
    if !matches!(item.frame, 0 | 1 | 2 | 3 | 5 | 6 | 10 | 11) {
        return Some(mission_result::UNSUPPORTED_FRAME);
    }
    let finite_z = item.z.is_finite() || matches!(item.command, 17 | 19 | 20 | 21 | 22 | 93 | 115 | 177 | 178);
    let sane_ll = (-900_000_000..=900_000_000).contains(&item.x) && (-1_800_000_000..=1_800_000_000).contains(&item.y);
    if !finite_z || (codec::is_global_frame(item.frame) && !sane_ll) || item.z.abs() > 1e5 {
        return Some(mission_result::INVALID);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::wire::frames_in_datagram;

    const GCS: Client = Client { peer: 1, sysid: 255, compid: 190 };

    fn waypoint(seq: u16) -> MissionItem {
        MissionItem {
            seq,
            command: 16,
            frame: 6,
            current: 0,
            autocontinue: 1,
            params: [0.0, 1.0, 0.0, f32::NAN],
            x: 473_977_420 + i32::from(seq) * 100,
            y: 85_455_940,
            z: 10.0,
            mission_type: 0,
        }
    }

    fn ids(out: &[Reply]) -> Vec<u32> {
        out.iter().map(|r| r.payload.message_id).collect()
    }

    #[test]
    fn upload_requests_each_item_then_acks_and_replaces_atomically() {
        let mut store = MissionStore::default();
        let mut out = Vec::new();
        store.on_count(GCS, 3, 0, 0.0, &mut out);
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
        store.on_count(GCS, 2, 0, 0.0, &mut out);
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
        assert_eq!(ack[0].payload[2], mission_result::OPERATION_CANCELLED);
    }

    #[test]
    fn unsupported_items_cancel_the_upload() {
        let mut store = MissionStore::default();
        let mut out = Vec::new();
        store.on_count(GCS, 1, 0, 0.0, &mut out);
        out.clear();
        let mut item = waypoint(0);
        item.command = 31000;
        store.on_item(GCS, item, 0.1, &mut out);
        assert_eq!(ids(&out), [47]);
        assert_eq!(out[0].payload.bytes[2], mission_result::UNSUPPORTED);
        assert!(!store.upload_in_progress());
    }
}

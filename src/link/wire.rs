//! MAVLink framing: datagram -> CRC-valid frames, payload -> frame bytes, and MAVLink 2 signing
//! (sign outgoing, verify incoming with per-stream replay protection). PURE: the signing clock is
//! an argument (`now_10us`, units of 10 µs since 2015-01-01 UTC, as the signing spec counts).
//!
//! rust-mavlink finds the frames and checks their CRC; the vehicle keeps the rest so that it can
//! (a) tell unsigned, badly signed and replayed frames apart in its counters, (b) accept command
//! ids the generated enums do not know (they must still be answered UNSUPPORTED), and (c) decide a
//! peer's address only after a frame has verified (rust-mavlink's own `udpin` takes it before, so any
//! datagram could redirect the replies).

use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavlinkReader, MavlinkVersion, Message};
use std::collections::HashMap;

/// Seconds between 1970-01-01 and 2015-01-01 (the signing epoch).
pub const SIGNING_EPOCH_UNIX_S: u64 = 1_420_070_400;
/// A new signing stream may start at most one minute behind local time (10 µs units).
const NEW_STREAM_MAX_AGE_10US: u64 = 60 * 100_000;
const IFLAG_SIGNED: u8 = 0x01;
const STX_V2: u8 = 0xFD;

/// One CRC-valid frame of a datagram.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub version: MavlinkVersion,
    pub sequence: u8,
    pub system_id: u8,
    pub component_id: u8,
    pub message_id: u32,
    /// The payload as sent (MAVLink 2 may truncate trailing zeros; decoders zero-fill).
    pub payload: Vec<u8>,
    /// `(link_id, timestamp_10us)` of a signed MAVLink 2 frame.
    pub signature: Option<(u8, u64)>,
    /// The frame's bytes as received (what forwarding passes on, unchanged).
    pub raw: Vec<u8>,
    raw_v2: Option<Box<MAVLinkV2MessageRaw>>,
}

impl Frame {
    /// The frame decoded as a `common` dialect message (fails on enum values the dialect does not
    /// know; commands and mission items are therefore decoded from `payload` by `codec`).
    pub fn message(&self) -> Result<MavMessage, mavlink::error::ParserError> {
        MavMessage::parse(self.version, self.message_id, &self.payload)
    }

    /// The (target_system, target_component) the frame is addressed to; 0 where the message has
    /// no such field (broadcast). Commands and mission items whose enums the dialect does not know
    /// are read at their fields' offsets.
    pub fn targets(&self) -> (u8, u8) {
        if let Ok(message) = self.message() {
            return (message.target_system_id().unwrap_or(0), message.target_component_id().unwrap_or(0));
        }
        let at = |i: usize| self.payload.get(i).copied().unwrap_or(0);
        match self.message_id {
            // COMMAND_INT, COMMAND_LONG: target_system at 30, target_component at 31.
            75 | 76 => (at(30), at(31)),
            // MISSION_ITEM, MISSION_ITEM_INT: at 32 and 33.
            39 | 73 => (at(32), at(33)),
            _ => (0, 0),
        }
    }
}

/// Every CRC-valid frame in one datagram (each datagram is parsed on its own, so bytes of one
/// sender can never complete a frame of another). Bytes that are not frames are skipped.
pub fn frames_in_datagram(datagram: &[u8]) -> Vec<Frame> {
    let mut reader = MavlinkReader::new(datagram);
    let mut frames = Vec::new();
    while let Ok(raw) = reader.read_any_raw_message::<MavMessage>() {
        let (version, raw_v2, bytes) = match &raw {
            MAVLinkMessageRaw::V1(v1) => (MavlinkVersion::V1, None, v1.raw_bytes().to_vec()),
            MAVLinkMessageRaw::V2(v2) => (MavlinkVersion::V2, Some(Box::new(*v2)), v2.raw_bytes().to_vec()),
        };
        let Ok(system_id) = u8::try_from(raw.system_id()) else { continue };
        let signature = raw_v2
            .as_ref()
            .filter(|v2| v2.incompatibility_flags() & IFLAG_SIGNED != 0)
            .map(|v2| (v2.signature_link_id(), v2.signature_timestamp()));
        frames.push(Frame {
            version,
            sequence: raw.sequence(),
            system_id,
            component_id: raw.component_id(),
            message_id: raw.message_id(),
            payload: raw.payload().to_vec(),
            signature,
            raw: bytes,
            raw_v2,
        });
    }
    frames
}

/// Why a frame failed signature verification.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// Unsigned MAVLink 2, or MAVLink 1 (which cannot be signed).
    Unsigned,
    /// The signature does not match the key.
    BadSignature,
    /// The timestamp is not newer than the last one of its stream, or a new stream is too old.
    Replayed,
}

/// The shared secret of a link and its signing state (outgoing timestamp, incoming streams).
#[derive(Debug, Clone)]
pub struct Signing {
    key: [u8; 32],
    link_id: u8,
    last_sent_10us: u64,
    /// Last accepted timestamp per (link_id, sysid, compid).
    streams: HashMap<(u8, u8, u8), u64>,
    newest_seen_10us: u64,
}

impl Signing {
    pub fn new(key: [u8; 32], link_id: u8) -> Self {
        Signing { key, link_id, last_sent_10us: 0, streams: HashMap::new(), newest_seen_10us: 0 }
    }

    /// Checks a frame; on success the stream's timestamp advances (never on failure).
    pub fn verify(&mut self, frame: &Frame, now_10us: u64) -> Result<(), Rejection> {
        let (Some((link_id, timestamp)), Some(raw)) = (frame.signature, frame.raw_v2.as_ref()) else {
            return Err(Rejection::Unsigned);
        };
        let mut expected = [0u8; 6];
        raw.calculate_signature(&self.key, &mut expected);
        if expected != raw.signature_value() {
            return Err(Rejection::BadSignature);
        }
        let stream = (link_id, frame.system_id, frame.component_id);
        let local = now_10us.max(self.newest_seen_10us);
        match self.streams.get(&stream) {
            Some(&last) if timestamp <= last => return Err(Rejection::Replayed),
            None if timestamp + NEW_STREAM_MAX_AGE_10US < local => return Err(Rejection::Replayed),
            _ => {}
        }
        self.streams.insert(stream, timestamp);
        self.newest_seen_10us = self.newest_seen_10us.max(timestamp);
        Ok(())
    }

    /// The next outgoing timestamp: the clock, but always at least one past the previous one.
    fn next_timestamp(&mut self, now_10us: u64) -> u64 {
        self.last_sent_10us = now_10us.max(self.last_sent_10us + 1);
        self.last_sent_10us
    }
}

/// The signing clock from a Unix time in microseconds.
pub fn signing_time_10us(unix_us: u128) -> u64 {
    (unix_us.saturating_sub(u128::from(SIGNING_EPOCH_UNIX_S) * 1_000_000) / 10) as u64
}

/// A message body ready to frame: id, CRC extra and payload bytes (untruncated).
#[derive(Debug, Clone, PartialEq)]
pub struct Payload {
    pub message_id: u32,
    pub crc_extra: u8,
    pub bytes: Vec<u8>,
}

impl Payload {
    /// A generated message's payload.
    pub fn of(message: &MavMessage) -> Self {
        let mut buf = [0u8; 255];
        let len = message.ser(MavlinkVersion::V2, &mut buf);
        let message_id = message.message_id();
        Payload { message_id, crc_extra: MavMessage::extra_crc(message_id), bytes: buf[..len].to_vec() }
    }

    /// A payload built by hand (for fields the generated enums cannot carry, e.g. an unknown
    /// command id in COMMAND_ACK).
    pub fn raw(message_id: u32, bytes: Vec<u8>) -> Self {
        Payload { message_id, crc_extra: MavMessage::extra_crc(message_id), bytes }
    }
}

/// Who sends: the vehicle's ids and the link's sequence counter.
#[derive(Debug, Clone, Copy)]
pub struct Sender {
    pub system_id: u8,
    pub component_id: u8,
}

/// A MAVLink 2 frame for `payload` (trailing zeros truncated, as the spec requires), signed when
/// `signing` is given.
pub fn encode_v2(sender: Sender, sequence: u8, payload: &Payload, signing: Option<(&mut Signing, u64)>) -> Vec<u8> {
    let mut body = payload.bytes.clone();
    while body.len() > 1 && body.last() == Some(&0) {
        body.pop();
    }
    let len = body.len();
    let mut frame = Vec::with_capacity(12 + len + 13);
    let id = payload.message_id.to_le_bytes();
    let flags = if signing.is_some() { IFLAG_SIGNED } else { 0 };
    frame.extend_from_slice(&[STX_V2, len as u8, flags, 0, sequence, sender.system_id, sender.component_id]);
    frame.extend_from_slice(&id[..3]);
    frame.extend_from_slice(&body);
    let crc = mavlink::calculate_crc(&frame[1..], payload.crc_extra);
    frame.extend_from_slice(&crc.to_le_bytes());
    if let Some((signing, now_10us)) = signing {
        let timestamp = signing.next_timestamp(now_10us);
        let mut raw = MAVLinkV2MessageRaw::new();
        let buf = raw.as_mut_slice();
        buf[..frame.len()].copy_from_slice(&frame);
        let trailer = frame.len();
        buf[trailer] = signing.link_id;
        buf[trailer + 1..trailer + 7].copy_from_slice(&timestamp.to_le_bytes()[..6]);
        let mut signature = [0u8; 6];
        raw.calculate_signature(&signing.key, &mut signature);
        frame.push(signing.link_id);
        frame.extend_from_slice(&timestamp.to_le_bytes()[..6]);
        frame.extend_from_slice(&signature);
    }
    frame
}

/// The key of `--signing-key`: 64 hex digits.
pub fn parse_key(hex: &str) -> Result<[u8; 32], String> {
    let hex = hex.trim();
    if hex.len() != 64 {
        return Err(format!("--signing-key: expected 64 hex digits (32 bytes), got {} characters", hex.len()));
    }
    let mut key = [0u8; 32];
    for (i, byte) in key.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).map_err(|_| {
            format!("--signing-key: '{}' at position {} is not a hex byte", &hex[2 * i..2 * i + 2], 2 * i)
        })?;
    }
    Ok(key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA};

    fn heartbeat() -> Payload {
        Payload::of(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 3 << 16,
            mavtype: MavType::MAV_TYPE_OCTOROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        }))
    }

    const ME: Sender = Sender { system_id: 7, component_id: 1 };

    #[test]
    fn unsigned_frame_round_trips() {
        let bytes = encode_v2(ME, 42, &heartbeat(), None);
        let frames = frames_in_datagram(&bytes);
        assert_eq!(frames.len(), 1);
        let f = &frames[0];
        assert_eq!((f.system_id, f.component_id, f.sequence, f.message_id), (7, 1, 42, 0));
        assert!(f.signature.is_none());
        assert!(matches!(f.message().unwrap(), MavMessage::HEARTBEAT(h) if h.custom_mode == 3 << 16));
    }

    #[test]
    fn signed_frames_verify_and_replays_are_rejected() {
        let now = 1_000_000_000;
        let mut tx = Signing::new([42; 32], 3);
        let mut rx = Signing::new([42; 32], 0);
        let bytes = encode_v2(ME, 0, &heartbeat(), Some((&mut tx, now)));
        let frame = frames_in_datagram(&bytes).remove(0);
        assert_eq!(rx.verify(&frame, now), Ok(()));
        assert_eq!(rx.verify(&frame, now), Err(Rejection::Replayed), "same timestamp twice");
        let later = frames_in_datagram(&encode_v2(ME, 1, &heartbeat(), Some((&mut tx, now)))).remove(0);
        assert_eq!(rx.verify(&later, now), Ok(()), "timestamps advance by one per frame");
        let mut wrong = Signing::new([43; 32], 0);
        let other = frames_in_datagram(&encode_v2(ME, 2, &heartbeat(), Some((&mut tx, now)))).remove(0);
        assert_eq!(wrong.verify(&other, now), Err(Rejection::BadSignature));
        let unsigned = frames_in_datagram(&encode_v2(ME, 3, &heartbeat(), None)).remove(0);
        assert_eq!(rx.verify(&unsigned, now), Err(Rejection::Unsigned));
    }

    #[test]
    fn a_new_stream_older_than_a_minute_is_rejected() {
        let now = 10_000_000_000;
        let mut tx = Signing::new([1; 32], 0);
        let stale = frames_in_datagram(&encode_v2(ME, 0, &heartbeat(), Some((&mut tx, now - 7_000_000)))).remove(0);
        let mut rx = Signing::new([1; 32], 0);
        assert_eq!(rx.verify(&stale, now), Err(Rejection::Replayed));
    }

    #[test]
    fn corrupted_and_truncated_frames_are_skipped() {
        let good = encode_v2(ME, 0, &heartbeat(), None);
        let mut bad_crc = good.clone();
        let last = bad_crc.len() - 1;
        bad_crc[last] ^= 0xFF;
        assert!(frames_in_datagram(&bad_crc).is_empty());
        assert!(frames_in_datagram(&good[..good.len() - 3]).is_empty());
        let mut two = bad_crc.clone();
        two.extend_from_slice(&good);
        assert_eq!(frames_in_datagram(&two).len(), 1, "a bad frame does not hide the next one");
    }

    #[test]
    fn key_parsing_names_the_problem() {
        assert_eq!(parse_key(&"2a".repeat(32)).unwrap(), [42; 32]);
        assert!(parse_key("abc").unwrap_err().contains("64 hex digits"));
        assert!(parse_key(&"zz".repeat(32)).unwrap_err().contains("'zz'"));
    }

    proptest::proptest! {
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..600)) {
            for frame in frames_in_datagram(&bytes) {
                let _ = frame.message();
                let _ = crate::link::codec::decode(&frame, 1, 1);
            }
        }

        #[test]
        fn mutated_frames_never_panic(pos in 0usize..40, byte in proptest::prelude::any::<u8>()) {
            let mut bytes = encode_v2(ME, 0, &heartbeat(), None);
            let i = pos % bytes.len();
            bytes[i] = byte;
            for frame in frames_in_datagram(&bytes) {
                let _ = crate::link::codec::decode(&frame, 7, 1);
            }
        }
    }
}

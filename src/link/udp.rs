//! The UDP side of a link: an owned tokio socket, its peer table, sequence counter, signing state,
//! stream intervals and counters. The one place that touches sockets.
//!
//! A peer is an address that sent a frame that decoded (and, with signing, verified). Peers that
//! fall silent for [`PEER_EXPIRY`] (wall clock: it is the OS-level conversation) are dropped; the
//! fixed remote of a `udpout` link is always a peer.

use super::wire::{self, Frame, Payload, Rejection, Sender, Signing};
use super::{LinkSpec, PeerId};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;

/// How long a peer that sends nothing keeps receiving telemetry.
pub const PEER_EXPIRY: Duration = Duration::from_secs(10);
/// Most peers per link (a flood of source addresses cannot grow the table without bound).
pub const MAX_PEERS: usize = 16;
/// Largest datagram the telemetry packs its frames into: an Ethernet MTU less the IP and UDP
/// headers, so a datagram to a ground station across a network is not fragmented.
pub const MAX_DATAGRAM_BYTES: usize = 1472;

#[derive(Debug, Clone)]
pub struct Peer {
    /// This peer's number on its link (never reused while the link lives).
    pub id: u32,
    pub addr: SocketAddr,
    pub last_heard: Instant,
    pub fixed: bool,
}

/// What happened to received datagrams, for the log and the tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    pub datagrams: u64,
    pub frames: u64,
    /// Datagrams with no CRC-valid frame in them.
    pub garbage: u64,
    pub unsigned: u64,
    pub bad_signature: u64,
    pub replayed: u64,
    pub sent: u64,
    /// Sends the socket refused (full buffer, unreachable).
    pub send_errors: u64,
    /// Frames of other systems or components passed on to this link's peers.
    pub forwarded: u64,
}

/// A telemetry stream on this link: message id, interval in simulated seconds, next due time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stream {
    pub message_id: u32,
    pub interval_s: f64,
    pub next_s: f64,
}

/// What one datagram brought: its sender (when a frame was accepted) and the frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Accepted {
    pub from: Option<PeerId>,
    pub frames: Vec<Frame>,
}

pub struct Link {
    pub spec: LinkSpec,
    /// Position in the vehicle's list of links (and the signing link id).
    pub index: usize,
    pub socket: Arc<UdpSocket>,
    pub peers: Vec<Peer>,
    pub signing: Option<Signing>,
    pub counters: Counters,
    pub streams: Vec<Stream>,
    /// Frames waiting to leave together as one datagram ([`Link::queue`], [`Link::flush`]).
    outbox: Vec<u8>,
    sequence: u8,
    next_peer_id: u32,
}

impl Link {
    /// Binds link number `index` (its signing link id too) at `spec`'s local address.
    pub async fn bind(spec: LinkSpec, signing_key: Option<[u8; 32]>, index: usize) -> std::io::Result<Link> {
        let socket = UdpSocket::bind(spec.local())
            .await
            .map_err(|e| std::io::Error::new(e.kind(), format!("bind {}: {e}", spec.local())))?;
        let peers = match &spec {
            LinkSpec::UdpOut { remote, .. } => {
                vec![Peer { id: 0, addr: *remote, last_heard: Instant::now(), fixed: true }]
            }
            LinkSpec::UdpIn { .. } => Vec::new(),
        };
        Ok(Link {
            spec,
            index,
            socket: Arc::new(socket),
            next_peer_id: peers.len() as u32,
            peers,
            outbox: Vec::with_capacity(MAX_DATAGRAM_BYTES),
            signing: signing_key.map(|k| Signing::new(k, index as u8)),
            counters: Counters::default(),
            streams: Vec::new(),
            sequence: 0,
        })
    }

    /// The address the socket is bound to (the port the OS chose for port 0).
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The frames of one datagram that may steer the vehicle; registers the sender as a peer only
    /// when at least one frame was accepted.
    pub fn accept(&mut self, from: SocketAddr, datagram: &[u8], now_10us: u64) -> Accepted {
        self.counters.datagrams += 1;
        let frames = wire::frames_in_datagram(datagram);
        if frames.is_empty() {
            self.counters.garbage += 1;
            return Accepted { from: None, frames };
        }
        let mut accepted = Vec::with_capacity(frames.len());
        for frame in frames {
            if let Some(signing) = self.signing.as_mut() {
                match signing.verify(&frame, now_10us) {
                    Ok(()) => {}
                    Err(Rejection::Unsigned) => {
                        self.counters.unsigned += 1;
                        continue;
                    }
                    Err(Rejection::BadSignature) => {
                        self.counters.bad_signature += 1;
                        continue;
                    }
                    Err(Rejection::Replayed) => {
                        self.counters.replayed += 1;
                        continue;
                    }
                }
            }
            self.counters.frames += 1;
            accepted.push(frame);
        }
        let from = (!accepted.is_empty()).then(|| self.touch_peer(from)).flatten();
        Accepted { from: from.map(|peer| PeerId { link: self.index, peer }), frames: accepted }
    }

    /// The id of the peer at `addr`, added (or refreshed) now.
    fn touch_peer(&mut self, addr: SocketAddr) -> Option<u32> {
        let now = Instant::now();
        if let Some(peer) = self.peers.iter_mut().find(|p| p.addr == addr) {
            peer.last_heard = now;
            return Some(peer.id);
        }
        self.peers.retain(|p| p.fixed || now.duration_since(p.last_heard) < PEER_EXPIRY);
        if self.peers.len() >= MAX_PEERS {
            // Replace the longest-silent non-fixed peer.
            if let Some(i) = self
                .peers
                .iter()
                .enumerate()
                .filter(|(_, p)| !p.fixed)
                .min_by_key(|(_, p)| p.last_heard)
                .map(|(i, _)| i)
            {
                self.peers.remove(i);
            } else {
                return None;
            }
        }
        let id = self.next_peer_id;
        self.next_peer_id = self.next_peer_id.wrapping_add(1);
        self.peers.push(Peer { id, addr, last_heard: now, fixed: false });
        Some(id)
    }

    /// Frames `payload` (signed when the link signs) and sends it to peer `peer` after what is
    /// queued (the order on the wire is the order of framing); returns the bytes, or None when
    /// that peer has left the table.
    pub fn send_to(&mut self, sender: Sender, payload: &Payload, peer: u32, now_10us: u64) -> Option<Vec<u8>> {
        let addr = self.peers.iter().find(|p| p.id == peer)?.addr;
        self.flush();
        let bytes = self.frame(sender, payload, now_10us);
        self.transmit(&bytes, addr);
        Some(bytes)
    }

    /// Frames `payload` onto the end of the outgoing datagram, which leaves for every live peer
    /// at the next [`Link::flush`], or first when this frame would take it past
    /// [`MAX_DATAGRAM_BYTES`]; returns the frame.
    pub fn queue(&mut self, sender: Sender, payload: &Payload, now_10us: u64) -> Vec<u8> {
        let bytes = self.frame(sender, payload, now_10us);
        if self.outbox.len() + bytes.len() > MAX_DATAGRAM_BYTES {
            self.flush();
        }
        self.outbox.extend_from_slice(&bytes);
        bytes
    }

    /// Sends the queued frames, if any, as one datagram to every live peer.
    pub fn flush(&mut self) {
        if !self.outbox.is_empty() {
            let datagram = std::mem::take(&mut self.outbox);
            self.send_to_peers(&datagram);
            self.outbox = datagram;
            self.outbox.clear();
        }
    }

    /// Sends another system's frame, unchanged, to every live peer after what is queued (MAVLink
    /// forwarding).
    pub fn forward(&mut self, raw: &[u8]) {
        self.flush();
        self.send_to_peers(raw);
        self.counters.forwarded += 1;
    }

    /// Sends one datagram (one frame or several back to back) to every live peer.
    fn send_to_peers(&mut self, datagram: &[u8]) {
        let now = Instant::now();
        self.peers.retain(|p| p.fixed || now.duration_since(p.last_heard) < PEER_EXPIRY);
        for i in 0..self.peers.len() {
            let addr = self.peers[i].addr;
            self.transmit(datagram, addr);
        }
    }

    /// `payload` as this link's next frame (its sequence number; signed when the link signs).
    fn frame(&mut self, sender: Sender, payload: &Payload, now_10us: u64) -> Vec<u8> {
        let seq = self.sequence;
        self.sequence = self.sequence.wrapping_add(1);
        wire::encode_v2(sender, seq, payload, self.signing.as_mut().map(|s| (s, now_10us)))
    }

    fn transmit(&mut self, bytes: &[u8], addr: SocketAddr) {
        match self.socket.try_send_to(bytes, addr) {
            Ok(_) => self.counters.sent += 1,
            Err(_) => self.counters.send_errors += 1,
        }
    }

    pub fn has_peers(&self) -> bool {
        !self.peers.is_empty()
    }
}

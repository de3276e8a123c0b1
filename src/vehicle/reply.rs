//! Replies of the vehicle logic and where they go; the runner maps them to peers.

use crate::link::wire::Payload;

/// A client of the protocol, with its MAVLink ids (for target fields) and an opaque peer key that
/// the runner uses to route replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Client {
    pub peer: u64,
    pub sysid: u8,
    pub compid: u8,
}

/// A reply: to the one client or to every peer.
#[derive(Debug, Clone, PartialEq)]
pub enum Dest {
    To(Client),
    All,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Reply {
    pub dest: Dest,
    pub payload: Payload,
}

impl Reply {
    pub fn to(client: Client, payload: Payload) -> Self {
        Reply { dest: Dest::To(client), payload }
    }
    pub fn all(payload: Payload) -> Self {
        Reply { dest: Dest::All, payload }
    }
}

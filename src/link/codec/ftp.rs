//! MAVLink FTP (FILE_TRANSFER_PROTOCOL, 110) framing: the 251-byte payload's header and data as
//! the vehicle understands them ([`FtpRequest`], [`FtpOp`]), and the ACK/NAK it answers with.
//! The layout and the numbers are the MAVLink FTP microservice's (mavlink.io, "File Transfer
//! Protocol"): seq_number u16, session u8, opcode u8, size u8, req_opcode u8, burst_complete u8,
//! padding u8, offset u32, then up to [`MAX_DATA`] bytes of data.

use crate::link::wire::Payload;
use mavlink::dialects::common::{MavMessage, FILE_TRANSFER_PROTOCOL_DATA};

/// Data bytes of one FTP payload (251 − the 12-byte header).
pub const MAX_DATA: usize = 239;

/// What an FTP request asks, by its opcode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FtpOp {
    TerminateSession,
    ResetSessions,
    ListDirectory,
    OpenFileRo,
    ReadFile,
    CreateFile,
    WriteFile,
    RemoveFile,
    CreateDirectory,
    RemoveDirectory,
    OpenFileWo,
    TruncateFile,
    Rename,
    CalcFileCrc32,
    BurstReadFile,
    /// An opcode the protocol does not define (or `None`, 0): answered with UnknownCommand.
    Unknown(u8),
}

impl FtpOp {
    pub fn from_wire(opcode: u8) -> Self {
        match opcode {
            1 => FtpOp::TerminateSession,
            2 => FtpOp::ResetSessions,
            3 => FtpOp::ListDirectory,
            4 => FtpOp::OpenFileRo,
            5 => FtpOp::ReadFile,
            6 => FtpOp::CreateFile,
            7 => FtpOp::WriteFile,
            8 => FtpOp::RemoveFile,
            9 => FtpOp::CreateDirectory,
            10 => FtpOp::RemoveDirectory,
            11 => FtpOp::OpenFileWo,
            12 => FtpOp::TruncateFile,
            13 => FtpOp::Rename,
            14 => FtpOp::CalcFileCrc32,
            15 => FtpOp::BurstReadFile,
            other => FtpOp::Unknown(other),
        }
    }

    pub fn code(self) -> u8 {
        match self {
            FtpOp::TerminateSession => 1,
            FtpOp::ResetSessions => 2,
            FtpOp::ListDirectory => 3,
            FtpOp::OpenFileRo => 4,
            FtpOp::ReadFile => 5,
            FtpOp::CreateFile => 6,
            FtpOp::WriteFile => 7,
            FtpOp::RemoveFile => 8,
            FtpOp::CreateDirectory => 9,
            FtpOp::RemoveDirectory => 10,
            FtpOp::OpenFileWo => 11,
            FtpOp::TruncateFile => 12,
            FtpOp::Rename => 13,
            FtpOp::CalcFileCrc32 => 14,
            FtpOp::BurstReadFile => 15,
            FtpOp::Unknown(code) => code,
        }
    }
}

/// Why a request failed: the first data byte of a NAK.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FtpError {
    Fail,
    InvalidDataSize,
    InvalidSession,
    NoSessionsAvailable,
    /// Reading or listing past the end.
    Eof,
    UnknownCommand,
    /// The file system is read-only (except the parameter file).
    FileProtected,
    FileNotFound,
}

impl FtpError {
    pub fn code(self) -> u8 {
        match self {
            FtpError::Fail => 1,
            FtpError::InvalidDataSize => 3,
            FtpError::InvalidSession => 4,
            FtpError::NoSessionsAvailable => 5,
            FtpError::Eof => 6,
            FtpError::UnknownCommand => 7,
            FtpError::FileProtected => 9,
            FtpError::FileNotFound => 10,
        }
    }
}

/// One FTP request, its header decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FtpRequest {
    pub seq: u16,
    pub session: u8,
    pub op: FtpOp,
    pub offset: u32,
    /// The request's size field (bytes wanted, for reads).
    pub size: u8,
    /// The first `size` data bytes (at most [`MAX_DATA`]).
    pub data: Vec<u8>,
}

impl FtpRequest {
    /// Decodes the FILE_TRANSFER_PROTOCOL payload (zero-filled when MAVLink 2 truncated it).
    pub fn from_payload(payload: &[u8]) -> Self {
        let mut p = [0u8; 12 + MAX_DATA];
        let n = payload.len().min(p.len());
        p[..n].copy_from_slice(&payload[..n]);
        let size = p[4];
        let data_len = usize::from(size).min(MAX_DATA);
        FtpRequest {
            seq: u16::from_le_bytes([p[0], p[1]]),
            session: p[2],
            op: FtpOp::from_wire(p[3]),
            size,
            offset: u32::from_le_bytes([p[8], p[9], p[10], p[11]]),
            data: p[12..12 + data_len].to_vec(),
        }
    }

    /// The data as a path: up to the first NUL.
    pub fn path(&self) -> String {
        let end = self.data.iter().position(|&b| b == 0).unwrap_or(self.data.len());
        String::from_utf8_lossy(&self.data[..end]).into_owned()
    }
}

/// One FTP response, before framing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FtpResponse {
    pub seq: u16,
    pub session: u8,
    /// The request this answers.
    pub req_op: FtpOp,
    pub offset: u32,
    pub burst_complete: bool,
    /// ACK with data, or NAK with the error.
    pub body: Result<Vec<u8>, FtpError>,
}

impl FtpResponse {
    /// FILE_TRANSFER_PROTOCOL addressed to `target` (system, component).
    pub fn payload(&self, target: (u8, u8)) -> Payload {
        const ACK: u8 = 128;
        const NAK: u8 = 129;
        let mut p = [0u8; 251];
        p[0..2].copy_from_slice(&self.seq.to_le_bytes());
        p[2] = self.session;
        p[5] = self.req_op.code();
        p[6] = u8::from(self.burst_complete);
        p[8..12].copy_from_slice(&self.offset.to_le_bytes());
        match &self.body {
            Ok(data) => {
                let n = data.len().min(MAX_DATA);
                p[3] = ACK;
                p[4] = n as u8;
                p[12..12 + n].copy_from_slice(&data[..n]);
            }
            Err(error) => {
                p[3] = NAK;
                p[4] = 1;
                p[12] = error.code();
            }
        }
        Payload::of(&MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: target.0,
            target_component: target.1,
            payload: p,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_decodes_from_a_truncated_payload() {
        let mut p = vec![7, 0, 1, 4, 5, 0, 0, 0, 0, 1, 0, 0];
        p.extend_from_slice(b"/a\0b\0");
        let r = FtpRequest::from_payload(&p);
        assert_eq!((r.seq, r.session, r.op, r.offset, r.size), (7, 1, FtpOp::OpenFileRo, 256, 5));
        assert_eq!(r.path(), "/a");
        // A size beyond the payload cannot read past it.
        let r = FtpRequest::from_payload(&[0, 0, 0, 5, 255]);
        assert_eq!(r.data.len(), MAX_DATA);
        assert_eq!(FtpOp::from_wire(200), FtpOp::Unknown(200));
        for code in 1..=15 {
            assert_eq!(FtpOp::from_wire(code).code(), code);
        }
    }
}

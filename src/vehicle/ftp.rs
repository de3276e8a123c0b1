//! The MAVLink FTP server, as PX4 serves it to QGroundControl, MAVProxy and MAVSDK: a small
//! virtual file system whose one file is `@PARAM/param.pck` ([`param_pck`]: the parameter table,
//! packed when the file is opened, so a download is one consistent snapshot).
//!
//! Read-only, except for the parameter file: listing, open, read, burst read, CRC32 and the
//! session commands work; writing `@PARAM/param.pck` (create, write, terminate) sets the
//! parameters it holds, as PX4 does; every other write is refused (FileProtected). Errors are the
//! protocol's NAKs (FileNotFound, InvalidSession, EOF, …). A repeated request (same sequence
//! number, the client's retry after a lost answer) gets the same answer again without doing the
//! work twice.

use super::param_pck::{self, Entry, Query};
use super::params::Params;
use crate::link::codec::ftp::{FtpError, FtpOp, FtpRequest, FtpResponse, MAX_DATA};

/// Sessions open at once (PX4 has a handful; a client that vanishes mid-transfer holds one until
/// ResetSessions).
pub const MAX_SESSIONS: usize = 4;
/// The parameter file, as clients name it (a `?query` may follow).
pub const PARAM_FILE: &str = "@PARAM/param.pck";
/// Largest upload of the parameter file that is buffered.
const MAX_UPLOAD: usize = 64 * 1024;

#[derive(Debug, Clone)]
enum Session {
    Read(Vec<u8>),
    /// Writing the parameter file.
    WriteParams(Vec<u8>),
}

/// What a request did: the answers to send (in order), and a finished upload of the parameter
/// file for the caller to apply (its entries, already checked to be a well-formed file).
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    pub responses: Vec<FtpResponse>,
    pub params_uploaded: Option<Vec<Entry>>,
}

#[derive(Debug, Clone, Default)]
pub struct FtpServer {
    sessions: [Option<Session>; MAX_SESSIONS],
    /// The last request's (client, sequence number) and its answers.
    last: Option<((u8, u8), u16, Vec<FtpResponse>)>,
}

/// The path without a leading '/', and its query.
fn split(path: &str) -> (&str, Option<&str>) {
    let path = path.trim_start_matches('/');
    match path.split_once('?') {
        Some((p, q)) => (p, Some(q)),
        None => (path, None),
    }
}

impl FtpServer {
    /// Answers one request from `client` (system, component); `params` is the table a download
    /// packs.
    pub fn handle(&mut self, client: (u8, u8), request: &FtpRequest, params: &Params) -> Outcome {
        if let Some((c, seq, responses)) = &self.last {
            if *c == client && *seq == request.seq && request.op != FtpOp::BurstReadFile {
                return Outcome { responses: responses.clone(), params_uploaded: None };
            }
        }
        let mut params_uploaded = None;
        let reply = |body: Result<Vec<u8>, FtpError>, session: u8| FtpResponse {
            seq: request.seq.wrapping_add(1),
            session,
            req_op: request.op,
            offset: request.offset,
            burst_complete: false,
            body,
        };
        let responses = match request.op {
            FtpOp::ResetSessions => {
                self.sessions = Default::default();
                vec![reply(Ok(Vec::new()), request.session)]
            }
            FtpOp::TerminateSession => {
                let body = match self.take(request.session) {
                    None => Err(FtpError::InvalidSession),
                    Some(Session::Read(_)) => Ok(Vec::new()),
                    Some(Session::WriteParams(data)) => match param_pck::unpack(&data) {
                        Ok(entries) => {
                            params_uploaded = Some(entries);
                            Ok(Vec::new())
                        }
                        Err(_) => Err(FtpError::Fail),
                    },
                };
                vec![reply(body, request.session)]
            }
            FtpOp::ListDirectory => vec![reply(self.list(&request.path(), request.offset, params), request.session)],
            FtpOp::OpenFileRo => {
                let opened = self.file(&request.path(), params).and_then(|data| {
                    let size = data.len() as u32;
                    self.open(Session::Read(data)).map(|s| (s, size))
                });
                vec![match opened {
                    Ok((session, size)) => reply(Ok(size.to_le_bytes().to_vec()), session),
                    Err(e) => reply(Err(e), request.session),
                }]
            }
            FtpOp::ReadFile => {
                vec![reply(self.read(request.session, request.offset, usize::from(request.size)), request.session)]
            }
            FtpOp::BurstReadFile => self.burst(request),
            FtpOp::CreateFile | FtpOp::OpenFileWo => {
                let path = request.path();
                let (file, _) = split(&path);
                // The one writable file; the rest of the file system is read-only.
                let opened = if file == PARAM_FILE {
                    self.open(Session::WriteParams(Vec::new()))
                } else {
                    Err(FtpError::FileProtected)
                };
                vec![match opened {
                    Ok(session) => reply(Ok(Vec::new()), session),
                    Err(e) => reply(Err(e), request.session),
                }]
            }
            FtpOp::WriteFile => vec![reply(self.write(request), request.session)],
            FtpOp::CalcFileCrc32 => {
                let body = self.file(&request.path(), params).map(|data| {
                    let mut crc = crc_any::CRCu32::crc32();
                    crc.digest(&data);
                    crc.get_crc().to_le_bytes().to_vec()
                });
                vec![reply(body, request.session)]
            }
            FtpOp::RemoveFile
            | FtpOp::CreateDirectory
            | FtpOp::RemoveDirectory
            | FtpOp::TruncateFile
            | FtpOp::Rename => vec![reply(Err(FtpError::FileProtected), request.session)],
            FtpOp::Unknown(_) => vec![reply(Err(FtpError::UnknownCommand), request.session)],
        };
        self.last = Some((client, request.seq, responses.clone()));
        Outcome { responses, params_uploaded }
    }

    /// Sessions in use.
    pub fn open_sessions(&self) -> usize {
        self.sessions.iter().filter(|s| s.is_some()).count()
    }

    fn open(&mut self, session: Session) -> Result<u8, FtpError> {
        let free = self.sessions.iter().position(Option::is_none).ok_or(FtpError::NoSessionsAvailable)?;
        self.sessions[free] = Some(session);
        Ok(free as u8)
    }

    fn take(&mut self, session: u8) -> Option<Session> {
        self.sessions.get_mut(usize::from(session)).and_then(Option::take)
    }

    /// The contents of the (read-only) file at `path`.
    fn file(&self, path: &str, params: &Params) -> Result<Vec<u8>, FtpError> {
        match split(path) {
            (PARAM_FILE, query) => {
                let query = Query::parse(query.unwrap_or("")).ok_or(FtpError::Fail)?;
                param_pck::pack(params, query, MAX_DATA).ok_or(FtpError::Fail)
            }
            _ => Err(FtpError::FileNotFound),
        }
    }

    /// Directory entries from number `from`: "D<name>" for directories, "F<name>\t<size>" for
    /// files, each NUL-terminated, as many as fit; EOF past the last.
    fn list(&self, path: &str, from: u32, params: &Params) -> Result<Vec<u8>, FtpError> {
        let entries = match split(path).0.trim_end_matches('/') {
            "" | "." => vec!["D@PARAM".to_string()],
            "@PARAM" => {
                let size = self.file(PARAM_FILE, params).map_or(0, |d| d.len());
                vec![format!("Fparam.pck\t{size}")]
            }
            _ => return Err(FtpError::FileNotFound),
        };
        let from = from as usize;
        if from >= entries.len() {
            return Err(FtpError::Eof);
        }
        let mut data = Vec::new();
        for entry in &entries[from..] {
            if data.len() + entry.len() + 1 > MAX_DATA {
                break;
            }
            data.extend_from_slice(entry.as_bytes());
            data.push(0);
        }
        Ok(data)
    }

    fn read(&self, session: u8, offset: u32, size: usize) -> Result<Vec<u8>, FtpError> {
        let Some(Some(Session::Read(data))) = self.sessions.get(usize::from(session)) else {
            return Err(FtpError::InvalidSession);
        };
        let offset = offset as usize;
        if offset >= data.len() {
            return Err(FtpError::Eof);
        }
        let n = size.clamp(1, MAX_DATA).min(data.len() - offset);
        Ok(data[offset..offset + n].to_vec())
    }

    /// Burst read: the file from the request's offset to its end, one ACK per block with rising
    /// sequence numbers, the last flagged burst_complete.
    fn burst(&self, request: &FtpRequest) -> Vec<FtpResponse> {
        let nak = |e| FtpResponse {
            seq: request.seq.wrapping_add(1),
            session: request.session,
            req_op: request.op,
            offset: request.offset,
            burst_complete: true,
            body: Err(e),
        };
        let Some(Some(Session::Read(data))) = self.sessions.get(usize::from(request.session)) else {
            return vec![nak(FtpError::InvalidSession)];
        };
        let start = request.offset as usize;
        if start >= data.len() {
            return vec![nak(FtpError::Eof)];
        }
        let block = usize::from(request.size).clamp(1, MAX_DATA);
        let mut out = Vec::new();
        let mut offset = start;
        let mut seq = request.seq;
        while offset < data.len() {
            let n = block.min(data.len() - offset);
            seq = seq.wrapping_add(1);
            out.push(FtpResponse {
                seq,
                session: request.session,
                req_op: request.op,
                offset: offset as u32,
                burst_complete: offset + n >= data.len(),
                body: Ok(data[offset..offset + n].to_vec()),
            });
            offset += n;
        }
        out
    }

    fn write(&mut self, request: &FtpRequest) -> Result<Vec<u8>, FtpError> {
        let Some(Some(Session::WriteParams(data))) = self.sessions.get_mut(usize::from(request.session)) else {
            return Err(FtpError::InvalidSession);
        };
        let offset = request.offset as usize;
        let end = offset + request.data.len();
        if end > MAX_UPLOAD {
            return Err(FtpError::InvalidDataSize);
        }
        if data.len() < end {
            data.resize(end, 0);
        }
        data[offset..end].copy_from_slice(&request.data);
        Ok(Vec::new())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CLIENT: (u8, u8) = (245, 190);

    fn request(seq: u16, session: u8, op: FtpOp, offset: u32, data: &[u8]) -> FtpRequest {
        FtpRequest { seq, session, op, offset, size: data.len() as u8, data: data.to_vec() }
    }

    fn path(p: &str) -> Vec<u8> {
        let mut d = p.as_bytes().to_vec();
        d.push(0);
        d
    }

    #[test]
    fn the_parameter_file_downloads_by_reads_and_by_bursts_alike() {
        let params = Params::new(1, Vec::new());
        let mut ftp = FtpServer::default();
        let open =
            ftp.handle(CLIENT, &request(1, 0, FtpOp::OpenFileRo, 0, &path("@PARAM/param.pck?withdefaults=1")), &params);
        let r = &open.responses[0];
        let size = u32::from_le_bytes(r.body.clone().unwrap()[..4].try_into().unwrap()) as usize;
        let session = r.session;
        assert_eq!(r.seq, 2);
        let mut by_reads = Vec::new();
        let mut seq = 3;
        loop {
            let mut req = request(seq, session, FtpOp::ReadFile, by_reads.len() as u32, &[]);
            req.size = MAX_DATA as u8;
            match ftp.handle(CLIENT, &req, &params).responses[0].body.clone() {
                Ok(data) => by_reads.extend(data),
                Err(e) => {
                    assert_eq!(e, FtpError::Eof);
                    break;
                }
            }
            seq += 1;
        }
        assert_eq!(by_reads.len(), size);
        let mut burst = request(seq, session, FtpOp::BurstReadFile, 0, &[]);
        burst.size = MAX_DATA as u8;
        let responses = ftp.handle(CLIENT, &burst, &params).responses;
        let by_burst: Vec<u8> = responses.iter().flat_map(|r| r.body.clone().unwrap()).collect();
        assert_eq!(by_burst, by_reads);
        assert!(responses.last().unwrap().burst_complete && responses.iter().rev().skip(1).all(|r| !r.burst_complete));
        assert_eq!(param_pck::unpack(&by_reads).unwrap().len(), params.len());
        let end = ftp.handle(CLIENT, &request(seq + 1, session, FtpOp::TerminateSession, 0, &[]), &params);
        assert!(end.responses[0].body.is_ok());
        assert_eq!(ftp.open_sessions(), 0);
    }

    #[test]
    fn errors_are_naks() {
        let params = Params::new(1, Vec::new());
        let mut ftp = FtpServer::default();
        let nak =
            |ftp: &mut FtpServer, r: FtpRequest| ftp.handle(CLIENT, &r, &params).responses[0].body.clone().unwrap_err();
        assert_eq!(nak(&mut ftp, request(1, 0, FtpOp::OpenFileRo, 0, &path("/etc/passwd"))), FtpError::FileNotFound);
        assert_eq!(nak(&mut ftp, request(2, 3, FtpOp::ReadFile, 0, &[])), FtpError::InvalidSession);
        assert_eq!(
            nak(&mut ftp, request(3, 0, FtpOp::RemoveFile, 0, &path("@PARAM/param.pck"))),
            FtpError::FileProtected
        );
        assert_eq!(nak(&mut ftp, request(4, 0, FtpOp::CreateFile, 0, &path("x.txt"))), FtpError::FileProtected);
        assert_eq!(nak(&mut ftp, request(5, 0, FtpOp::Unknown(99), 0, &[])), FtpError::UnknownCommand);
        assert_eq!(nak(&mut ftp, request(6, 0, FtpOp::TerminateSession, 0, &[])), FtpError::InvalidSession);
        assert_eq!(nak(&mut ftp, request(7, 0, FtpOp::ListDirectory, 1, &path("/"))), FtpError::Eof);
        for seq in 0..MAX_SESSIONS as u16 {
            ftp.handle(CLIENT, &request(10 + seq, 0, FtpOp::OpenFileRo, 0, &path(PARAM_FILE)), &params);
        }
        assert_eq!(
            nak(&mut ftp, request(20, 0, FtpOp::OpenFileRo, 0, &path(PARAM_FILE))),
            FtpError::NoSessionsAvailable
        );
        ftp.handle(CLIENT, &request(21, 0, FtpOp::ResetSessions, 0, &[]), &params);
        assert_eq!(ftp.open_sessions(), 0);
    }

    #[test]
    fn a_retried_request_is_answered_again_without_a_second_session() {
        let params = Params::new(1, Vec::new());
        let mut ftp = FtpServer::default();
        let open = request(9, 0, FtpOp::OpenFileRo, 0, &path(PARAM_FILE));
        let first = ftp.handle(CLIENT, &open, &params).responses;
        assert_eq!(ftp.handle(CLIENT, &open, &params).responses, first);
        assert_eq!(ftp.open_sessions(), 1);
    }

    #[test]
    fn an_uploaded_parameter_file_is_handed_over_when_its_session_ends() {
        let mut params = Params::new(1, Vec::new());
        let i = params.index_of("MPC_XY_P").unwrap();
        params.set_index(i, 1.5).unwrap();
        let file = param_pck::pack(&params, Query { start: i, count: 1, with_defaults: false }, MAX_DATA).unwrap();
        let mut ftp = FtpServer::default();
        let create = ftp.handle(CLIENT, &request(1, 0, FtpOp::CreateFile, 0, &path("@PARAM/param.pck")), &params);
        let session = create.responses[0].session;
        let (a, b) = file.split_at(5);
        assert!(ftp.handle(CLIENT, &request(2, session, FtpOp::WriteFile, 0, a), &params).responses[0].body.is_ok());
        assert!(ftp.handle(CLIENT, &request(3, session, FtpOp::WriteFile, 5, b), &params).responses[0].body.is_ok());
        let done = ftp.handle(CLIENT, &request(4, session, FtpOp::TerminateSession, 0, &[]), &params);
        let entries = done.params_uploaded.unwrap();
        assert_eq!(entries.len(), 1);
        assert_eq!((entries[0].name.as_str(), entries[0].bits), ("MPC_XY_P", 1.5f32.to_bits()));
        // A broken file is refused as a whole.
        let create = ftp.handle(CLIENT, &request(5, 0, FtpOp::CreateFile, 0, &path("@PARAM/param.pck")), &params);
        let session = create.responses[0].session;
        ftp.handle(CLIENT, &request(6, session, FtpOp::WriteFile, 0, &[1, 2, 3]), &params);
        let done = ftp.handle(CLIENT, &request(7, session, FtpOp::TerminateSession, 0, &[]), &params);
        assert_eq!(done.responses[0].body, Err(FtpError::Fail));
        assert!(done.params_uploaded.is_none());
    }
}

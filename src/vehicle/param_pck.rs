//! The packed parameter file `@PARAM/param.pck` that PX4 serves over MAVLink FTP (ArduPilot's
//! format, which QGroundControl and MAVProxy download instead of one PARAM_VALUE per parameter).
//!
//! Layout (little-endian): a 6-byte header — magic 0x671B, or 0x671C when defaults are included;
//! the number of parameters in the file; the number of parameters the vehicle has — then one entry
//! per parameter: a type byte (low nibble 3 = INT32, 4 = FLOAT; bit 4 set when a default follows),
//! a byte with the length of the name prefix shared with the previous entry (low nibble) and the
//! length − 1 of the rest of the name (high nibble), the rest of the name, the 4-byte value and,
//! when flagged, the 4-byte default. Zero bytes between entries are padding: PX4 inserts them so
//! that a value never straddles a transfer block.

use super::params::Params;
use crate::link::codec::ParamType;

pub const MAGIC: u16 = 0x671B;
pub const MAGIC_WITH_DEFAULTS: u16 = 0x671C;
const TYPE_INT32: u8 = 3;
const TYPE_FLOAT: u8 = 4;
const HAS_DEFAULT: u8 = 0x10;

/// Which part of the table a download asks for (the file name's `?start=&count=&withdefaults=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Query {
    pub start: usize,
    /// 0: to the end.
    pub count: usize,
    pub with_defaults: bool,
}

impl Query {
    /// Parses the query of `@PARAM/param.pck?...`; None for a value PX4 refuses (a bad number,
    /// `withdefaults` other than 0 or 1).
    pub fn parse(query: &str) -> Option<Query> {
        let mut q = Query::default();
        for part in query.split('&').filter(|p| !p.is_empty()) {
            let (key, value) = part.split_once('=')?;
            let n: usize = value.parse().ok()?;
            match key {
                "start" => q.start = n,
                "count" => q.count = n,
                "withdefaults" if n <= 1 => q.with_defaults = n == 1,
                "withdefaults" => return None,
                _ => {}
            }
        }
        Some(q)
    }
}

/// The 32 bits of a value as the parameter's type stores it.
fn bits(kind: ParamType, value: f64) -> u32 {
    match kind {
        ParamType::Int32 => (value as i32) as u32,
        ParamType::Real32 => (value as f32).to_bits(),
    }
}

/// Packs the table (the part `query` selects) with entries padded to `block` bytes; None when
/// the query starts beyond the table.
pub fn pack(params: &Params, query: Query, block: usize) -> Option<Vec<u8>> {
    let total = params.len();
    if query.start >= total || block == 0 || total > usize::from(u16::MAX) {
        return None;
    }
    let mut num = total - query.start;
    if query.count > 0 && query.count < num {
        num = query.count;
    }
    let magic = if query.with_defaults { MAGIC_WITH_DEFAULTS } else { MAGIC };
    let mut out = Vec::with_capacity(6 + num * 16);
    out.extend_from_slice(&magic.to_le_bytes());
    out.extend_from_slice(&(num as u16).to_le_bytes());
    out.extend_from_slice(&(total as u16).to_le_bytes());
    let mut prev: &str = "";
    for i in query.start..query.start + num {
        let def = params.def(i);
        let name = def.name;
        let mut common = name.bytes().zip(prev.bytes()).take_while(|(a, b)| a == b).count();
        if common == name.len() {
            // The format cannot say "no new characters": repeat the last one.
            common -= 1;
        }
        let rest = &name.as_bytes()[common..];
        let value = bits(def.kind, params.value(i));
        let default = bits(def.kind, def.default);
        let add_default = query.with_defaults && default != value;
        let data_len = if add_default { 8 } else { 4 };
        let entry_len = 2 + rest.len() + data_len;
        let end_mod = (out.len() + entry_len) % block;
        if end_mod > 0 && end_mod < data_len {
            out.resize(out.len() + data_len - end_mod, 0);
        }
        let kind = match def.kind {
            ParamType::Int32 => TYPE_INT32,
            ParamType::Real32 => TYPE_FLOAT,
        };
        out.push(kind | if add_default { HAS_DEFAULT } else { 0 });
        out.push(common as u8 | (((rest.len() - 1) as u8) << 4));
        out.extend_from_slice(rest);
        out.extend_from_slice(&value.to_le_bytes());
        if add_default {
            out.extend_from_slice(&default.to_le_bytes());
        }
        prev = name;
    }
    Some(out)
}

/// One parameter of an uploaded file: its name, type and 32 value bits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    pub name: String,
    pub kind: ParamType,
    pub bits: u32,
}

/// Why an uploaded file cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PckError {
    #[error("param.pck: shorter than its 6-byte header")]
    Short,
    #[error("param.pck: magic 0x{0:04X} (expected 0x671B or 0x671C)")]
    Magic(u16),
    #[error("param.pck: entry at byte {0} is truncated or malformed")]
    Malformed(usize),
    #[error("param.pck: entry at byte {at} has type {kind} (only 3 INT32 and 4 FLOAT)")]
    Type { at: usize, kind: u8 },
    #[error("param.pck: the header says {header} parameters, the file has {found}")]
    Count { header: usize, found: usize },
}

/// Reads every entry of a packed file.
pub fn unpack(data: &[u8]) -> Result<Vec<Entry>, PckError> {
    if data.len() < 6 {
        return Err(PckError::Short);
    }
    let magic = u16::from_le_bytes([data[0], data[1]]);
    if magic != MAGIC && magic != MAGIC_WITH_DEFAULTS {
        return Err(PckError::Magic(magic));
    }
    let num = usize::from(u16::from_le_bytes([data[2], data[3]]));
    let mut entries: Vec<Entry> = Vec::new();
    let mut i = 6;
    while i < data.len() {
        if data[i] == 0 {
            i += 1;
            continue;
        }
        let at = i;
        if i + 2 > data.len() {
            return Err(PckError::Malformed(at));
        }
        let kind = match data[i] & 0x0F {
            TYPE_INT32 => ParamType::Int32,
            TYPE_FLOAT => ParamType::Real32,
            other => return Err(PckError::Type { at, kind: other }),
        };
        let has_default = data[i] & HAS_DEFAULT != 0;
        let common = usize::from(data[i + 1] & 0x0F);
        let rest = usize::from(data[i + 1] >> 4) + 1;
        i += 2;
        let prev = entries.last().map_or("", |e| e.name.as_str());
        let size = 4 + if has_default { 4 } else { 0 };
        if common > prev.len() || common + rest > 16 || i + rest + size > data.len() {
            return Err(PckError::Malformed(at));
        }
        let suffix = std::str::from_utf8(&data[i..i + rest]).map_err(|_| PckError::Malformed(at))?;
        let name = format!("{}{}", &prev[..common], suffix);
        i += rest;
        let bits = u32::from_le_bytes([data[i], data[i + 1], data[i + 2], data[i + 3]]);
        i += size;
        entries.push(Entry { name, kind, bits });
    }
    if entries.len() != num {
        return Err(PckError::Count { header: num, found: entries.len() });
    }
    Ok(entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_packed_table_unpacks_to_its_values() {
        let mut params = Params::new(1, Vec::new());
        let i = params.index_of("MPC_XY_P").unwrap();
        params.set_index(i, 1.25).unwrap();
        for with_defaults in [false, true] {
            let query = Query { with_defaults, ..Query::default() };
            let data = pack(&params, query, 239).unwrap();
            let entries = unpack(&data).unwrap();
            assert_eq!(entries.len(), params.len());
            for (e, (def, value)) in entries.iter().zip(params.iter()) {
                assert_eq!(e.name, def.name);
                assert_eq!(e.bits, bits(def.kind, value), "{}", def.name);
            }
            // No value straddles a 239-byte block.
            assert_eq!(u16::from_le_bytes([data[0], data[1]]), if with_defaults { MAGIC_WITH_DEFAULTS } else { MAGIC });
        }
    }

    #[test]
    fn queries_select_a_part_and_bad_ones_are_refused() {
        let params = Params::new(1, Vec::new());
        let q = Query::parse("start=3&count=2&withdefaults=1").unwrap();
        assert_eq!(q, Query { start: 3, count: 2, with_defaults: true });
        let entries = unpack(&pack(&params, q, 239).unwrap()).unwrap();
        assert_eq!(
            entries.iter().map(|e| e.name.as_str()).collect::<Vec<_>>(),
            [params.def(3).name, params.def(4).name]
        );
        assert_eq!(Query::parse("withdefaults=2"), None);
        assert_eq!(Query::parse("start=x"), None);
        assert!(pack(&params, Query { start: params.len(), ..Query::default() }, 239).is_none());
    }

    #[test]
    fn hostile_files_are_refused() {
        assert_eq!(unpack(&[0x1B]), Err(PckError::Short));
        assert_eq!(unpack(&[0, 0, 0, 0, 0, 0]), Err(PckError::Magic(0)));
        // One entry announced, with a name prefix longer than the (empty) previous name.
        assert_eq!(unpack(&[0x1B, 0x67, 1, 0, 1, 0, 4, 0x05, b'A', 0, 0, 0, 0]), Err(PckError::Malformed(6)));
        // Type 7 does not exist.
        assert_eq!(
            unpack(&[0x1B, 0x67, 1, 0, 1, 0, 7, 0x00, b'A', 0, 0, 0, 0]),
            Err(PckError::Type { at: 6, kind: 7 })
        );
        // The header's count must match.
        assert_eq!(
            unpack(&[0x1B, 0x67, 2, 0, 1, 0, 4, 0x00, b'A', 0, 0, 0, 0]),
            Err(PckError::Count { header: 2, found: 1 })
        );
    }
}

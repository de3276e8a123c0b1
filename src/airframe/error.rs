//! The one error type of airframe files.

/// A bad airframe file: where (file, line) and what (field, reason).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {field}: {message}")]
pub struct AirframeError {
    pub file: String,
    /// 1-based line; 0 when the problem is not tied to a line (the file could not be read).
    pub line: usize,
    /// The dotted field path, e.g. `body.mass_kg`, or `file` for a syntax error.
    pub field: String,
    pub message: String,
}

impl AirframeError {
    pub(crate) fn io(path: &std::path::Path, err: &std::io::Error) -> Self {
        AirframeError {
            file: path.display().to_string(),
            line: 0,
            field: "file".into(),
            message: format!("cannot read: {err}"),
        }
    }

    /// From a TOML syntax or shape error (unknown key, missing field, wrong type).
    pub(crate) fn from_toml(file: &str, source: &str, err: &toml::de::Error) -> Self {
        let line = err.span().map(|span| line_of_offset(source, span.start)).unwrap_or(0);
        let message = err.message().trim().to_string();
        let field = field_from_message(&message).unwrap_or_else(|| "file".into());
        AirframeError { file: file.into(), line, field, message }
    }
}

fn line_of_offset(source: &str, offset: usize) -> usize {
    source[..offset.min(source.len())].matches('\n').count() + 1
}

/// Pulls the field name out of serde's "unknown field `x`" / "missing field `x`" messages.
fn field_from_message(message: &str) -> Option<String> {
    let start = message.find('`')? + 1;
    let end = start + message[start..].find('`')?;
    Some(message[start..end].to_string())
}

/// The 1-based line where `key` is set inside table `table` (a dotted path; `""` is the root;
/// `rotors.arm#2` is the third `[[rotors.arm]]`), for errors found after parsing. Falls back to the
/// table's header line, then to line 1.
pub(crate) fn line_of_field(source: &str, table: &str, key: &str) -> usize {
    let (table_name, index) = match table.split_once('#') {
        Some((name, index)) => (name, index.parse::<usize>().unwrap_or(0)),
        None => (table, 0),
    };
    let mut current = String::new();
    let mut seen_index: Option<usize> = None;
    let mut header_line = None;
    for (number, raw) in source.lines().enumerate() {
        let line = raw.trim();
        if let Some(header) = line.strip_prefix("[[").and_then(|l| l.split(']').next()) {
            current = header.trim().to_string();
            if current == table_name {
                seen_index = Some(seen_index.map_or(0, |i| i + 1));
                if seen_index == Some(index) {
                    header_line = Some(number + 1);
                }
            }
            continue;
        }
        if let Some(header) = line.strip_prefix('[').and_then(|l| l.split(']').next()) {
            current = header.trim().to_string();
            if current == table_name {
                header_line = Some(number + 1);
            }
            continue;
        }
        let in_table = current == table_name && (!table.contains('#') || seen_index == Some(index));
        let assigned = line.split('=').next().map(str::trim);
        if in_table && assigned == Some(key) {
            return number + 1;
        }
        // Inline tables: `inertia_kgm2 = { xx = ... }` holds `body.inertia_kgm2.xx`.
        if let Some((parent, child)) = table_name.rsplit_once('.') {
            if current == parent && assigned == Some(child) && line.contains(&format!("{key} =")) {
                return number + 1;
            }
        }
    }
    header_line.unwrap_or(1)
}

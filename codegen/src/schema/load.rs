//! The one module that reads YAML. serde_yaml is archived upstream; swapping
//! in a maintained fork with the same serde API is a change to this file (and
//! Cargo.toml) alone.

use super::position::PositionIndex;
use super::raw::RawModel;
use crate::diag::Diagnostic;

/// Parses `source` into the raw model and builds the position index. A YAML
/// or type error becomes a diagnostic at serde_yaml's location.
pub fn load(file: &str, source: &str) -> Result<(RawModel, PositionIndex), Diagnostic> {
    match serde_yaml::from_str::<RawModel>(source) {
        Ok(raw) => Ok((raw, PositionIndex::build(source))),
        Err(e) => {
            let (line, column) = e.location().map_or((1, 1), |l| (l.line(), l.column()));
            let mut message = e.to_string();
            // serde_yaml appends " at line L column C"; the diagnostic has its own.
            if let Some(cut) = message.find(" at line ") {
                message.truncate(cut);
            }
            if message.starts_with("missing field") && line == 1 && column == 1 {
                message = format!("{message} at the top level of the model");
            }
            // serde_yaml places a duplicate at the start of its mapping; the
            // index knows the second occurrence (a later key wins there).
            for marker in [": duplicate name `", ": duplicate field `"] {
                if let Some((path, rest)) = message.split_once(marker) {
                    if let Some(name) = rest.split('`').next() {
                        let pos = PositionIndex::build(source).key(&format!("{path}.{name}"));
                        return Err(Diagnostic::new(file, pos.line, pos.column, message));
                    }
                }
            }
            if let Some(name) = message.strip_prefix("duplicate field `").and_then(|r| r.split('`').next()) {
                let pos = PositionIndex::build(source).key(name);
                return Err(Diagnostic::new(file, pos.line, pos.column, message));
            }
            Err(Diagnostic::new(file, line, column, message))
        }
    }
}

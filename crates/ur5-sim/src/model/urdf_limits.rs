//! Bounds on URDF input, checked before `urdf-rs` parses it.
//!
//! `urdf-rs` builds (and drops) a recursive XML element tree, so deeply nested elements
//! overflow the stack (an abort, not an error); and reading a file without a bound lets
//! `--urdf /dev/zero` grow until memory runs out. The nesting depth is measured here with a
//! streaming reader (`quick-xml`, which keeps no tree) and the file is read up to a size
//! limit.

use std::io::Read;
use std::path::Path;

/// Deepest element nesting accepted. A URDF needs 4 (`robot` > `link` > `inertial` > `mass`);
/// the margin leaves room for vendor extensions (`gazebo`, `transmission`).
pub const MAX_XML_DEPTH: usize = 32;

/// Largest URDF file accepted [bytes] (the shipped UR5 URDF is 6 kB).
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// `Err` (one line with the line number) when elements nest deeper than [`MAX_XML_DEPTH`] or
/// the text is not well-formed XML.
pub fn check_xml_depth(text: &str) -> Result<(), String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let line_at = |pos: u64| {
        let end = usize::try_from(pos).unwrap_or(usize::MAX).min(text.len());
        1 + text.as_bytes()[..end]
            .iter()
            .filter(|b| **b == b'\n')
            .count()
    };
    let mut depth = 0usize;
    loop {
        match reader.read_event() {
            Ok(Event::Start(e)) => {
                depth += 1;
                if depth > MAX_XML_DEPTH {
                    return Err(format!(
                        "XML elements nested {depth} deep at line {} (element `{}`), more than the {MAX_XML_DEPTH} accepted (a URDF needs 4)",
                        line_at(reader.buffer_position()),
                        String::from_utf8_lossy(e.name().as_ref())
                    ));
                }
            }
            Ok(Event::End(_)) => depth = depth.saturating_sub(1),
            Ok(Event::Eof) => return Ok(()),
            Ok(_) => {}
            Err(e) => {
                return Err(format!(
                    "not well-formed XML at line {}: {e}",
                    line_at(reader.error_position())
                ))
            }
        }
    }
}

/// Reads a URDF file of at most [`MAX_URDF_BYTES`].
pub fn read_urdf_file(path: &Path) -> Result<String, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read: {e}"))?;
    let mut text = String::new();
    file.take(MAX_URDF_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| format!("cannot read: {e}"))?;
    if text.len() as u64 > MAX_URDF_BYTES {
        return Err(format!(
            "larger than the {MAX_URDF_BYTES} bytes accepted for a URDF"
        ));
    }
    Ok(text)
}

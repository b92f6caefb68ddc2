//! Bounds on URDF input, checked before `urdf-rs` parses it.
//!
//! `urdf-rs` builds (and drops) a recursive XML element tree, so deeply nested elements
//! overflow the stack (an abort, not an error); reading a file without a bound lets
//! `--urdf /dev/zero` grow until memory runs out; and the model allocates n × n matrices for
//! n joints (30 000 joints in a 2.6 MB file: 7.2 GB). The nesting depth and the numbers of
//! links and joints are measured here with a streaming reader (`quick-xml`, which keeps no
//! tree), and the file is read through [`crate::input::read_bounded`] (a regular file of at
//! most [`MAX_URDF_BYTES`]).

use std::path::Path;

/// Deepest element nesting accepted. A URDF needs 4 (`robot` > `link` > `inertial` > `mass`);
/// the margin leaves room for vendor extensions (`gazebo`, `transmission`).
pub const MAX_XML_DEPTH: usize = 32;

/// Largest URDF file accepted [bytes] (the shipped UR5 URDF is 6 kB).
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// Most `<joint>` elements of a robot accepted (the UR5 URDF has 10, 6 of them moving); the
/// model's matrices grow with its square.
pub const MAX_URDF_JOINTS: usize = 64;

/// Most `<link>` elements of a robot accepted (a tree of [`MAX_URDF_JOINTS`] joints has one
/// link more).
pub const MAX_URDF_LINKS: usize = MAX_URDF_JOINTS + 1;

/// `Err` (one line with the line number) when elements nest deeper than [`MAX_XML_DEPTH`], the
/// robot has more than [`MAX_URDF_JOINTS`] joints or [`MAX_URDF_LINKS`] links (children of the
/// root element), or the text is not well-formed XML. Checked before `urdf-rs` parses it.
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
    let (mut joints, mut links) = (0usize, 0usize);
    // Counts a direct child of the root element (`<link>` or `<joint>`, with or without
    // content; a transmission's `<joint>` is deeper and not counted). Counting keeps nothing,
    // so the whole text is counted and the error gives the totals.
    let count = |name: &[u8], depth: usize, joints: &mut usize, links: &mut usize| {
        if depth == 1 {
            match name {
                b"joint" => *joints += 1,
                b"link" => *links += 1,
                _ => {}
            }
        }
    };
    let counts = |joints: usize, links: usize| {
        for (n, max, what) in [
            (joints, MAX_URDF_JOINTS, "joints"),
            (links, MAX_URDF_LINKS, "links"),
        ] {
            if n > max {
                return Err(format!(
                    "the robot has {n} {what}, more than the {max} accepted (the shipped UR5 has 7 joints and 8 links)"
                ));
            }
        }
        Ok(())
    };
    loop {
        match reader.read_event() {
            Ok(Event::Empty(e)) => count(e.name().as_ref(), depth, &mut joints, &mut links),
            Ok(Event::Start(e)) => {
                count(e.name().as_ref(), depth, &mut joints, &mut links);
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
            Ok(Event::Eof) => return counts(joints, links),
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

/// Reads a URDF file: a regular file of at most [`MAX_URDF_BYTES`], UTF-8 text.
pub fn read_urdf_file(path: &Path) -> Result<String, String> {
    let bytes = crate::input::read_bounded(path, MAX_URDF_BYTES)
        .map_err(|e| format!("cannot read the URDF: {e}"))?;
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "not UTF-8 text at byte {} (a URDF is an XML text file)",
            e.utf8_error().valid_up_to()
        )
    })
}

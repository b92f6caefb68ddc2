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

/// Why a URDF text or file is refused before `urdf-rs` parses it.
#[derive(Debug, thiserror::Error)]
pub enum UrdfLimitError {
    /// More `<joint>` or `<link>` children of the root than accepted.
    #[error(
        "the robot has {count} {what}, more than the {max} accepted (the shipped UR5 has 7 joints and 8 links)"
    )]
    TooMany {
        /// How many there are.
        count: usize,
        /// "joints" or "links".
        what: &'static str,
        /// The limit.
        max: usize,
    },
    /// Elements nested deeper than [`MAX_XML_DEPTH`].
    #[error(
        "XML elements nested {depth} deep at line {line} (element `{element}`), more than the {MAX_XML_DEPTH} accepted (a URDF needs 4)"
    )]
    TooDeep {
        /// The depth reached.
        depth: usize,
        /// 1-based line of the element.
        line: usize,
        /// Its name.
        element: String,
    },
    /// quick-xml's error.
    #[error("not well-formed XML at line {line}: {error}")]
    Xml {
        /// 1-based line of the error.
        line: usize,
        /// The reader's error.
        #[source]
        error: quick_xml::Error,
    },
    /// The file could not be read or was refused.
    #[error("cannot read the URDF: {0}")]
    Read(#[source] crate::input::ReadError),
    /// The file is not UTF-8.
    #[error("not UTF-8 text at byte {valid_up_to} (a URDF is an XML text file)")]
    NotUtf8 {
        /// Length of the valid prefix.
        valid_up_to: usize,
    },
}

/// `Err` (one line with the line number) when elements nest deeper than [`MAX_XML_DEPTH`], the
/// robot has more than [`MAX_URDF_JOINTS`] joints or [`MAX_URDF_LINKS`] links (children of the
/// root element), or the text is not well-formed XML. Checked before `urdf-rs` parses it.
pub fn check_xml_depth(text: &str) -> Result<(), UrdfLimitError> {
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
                return Err(UrdfLimitError::TooMany {
                    count: n,
                    what,
                    max,
                });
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
                    return Err(UrdfLimitError::TooDeep {
                        depth,
                        line: line_at(reader.buffer_position()),
                        element: String::from_utf8_lossy(e.name().as_ref()).into_owned(),
                    });
                }
            }
            Ok(Event::End(_)) => depth = depth.saturating_sub(1),
            Ok(Event::Eof) => return counts(joints, links),
            Ok(_) => {}
            Err(error) => {
                return Err(UrdfLimitError::Xml {
                    line: line_at(reader.error_position()),
                    error,
                })
            }
        }
    }
}

/// Reads a URDF file: a regular file of at most [`MAX_URDF_BYTES`], UTF-8 text.
pub fn read_urdf_file(path: &Path) -> Result<String, UrdfLimitError> {
    let bytes = crate::input::read_bounded(path, MAX_URDF_BYTES).map_err(UrdfLimitError::Read)?;
    String::from_utf8(bytes).map_err(|e| UrdfLimitError::NotUtf8 {
        valid_up_to: e.utf8_error().valid_up_to(),
    })
}

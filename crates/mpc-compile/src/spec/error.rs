//! Spec errors: every error names the file, the position (line and column, 1-based,
//! column counted in characters) and the dotted field path it concerns.

use std::fmt;
use std::ops::Range;

/// What class of problem a [`SpecError`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SpecErrorKind {
    /// The file could not be read.
    Io,
    /// The text is not valid TOML.
    Syntax,
    /// A key is unknown, a required key is missing, or a value has the wrong TOML type.
    Schema,
    /// A value is out of its allowed range (including NaN/inf and `lower > upper`).
    Value,
    /// Sizes do not agree (matrix shapes, vertex counts, vector lengths).
    Dimension,
    /// A set is empty, unbounded or otherwise geometrically unusable.
    Geometry,
}

/// A validation error of a problem spec.
///
/// Display form: `file:line:column: path: message`, or `file: path: message` when no
/// position is known (I/O errors).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.render())]
pub struct SpecError {
    /// Error class.
    pub kind: SpecErrorKind,
    /// File name as given by the caller.
    pub file: String,
    /// 1-based line and column (in characters) of the offending item, when known.
    pub position: Option<(usize, usize)>,
    /// Dotted field path, e.g. `system.A[1]`; `(file)` for whole-file problems.
    pub path: String,
    /// Human-readable description.
    pub message: String,
}

impl SpecError {
    /// The 1-based line, when known.
    pub fn line(&self) -> Option<usize> {
        self.position.map(|p| p.0)
    }

    fn render(&self) -> String {
        match self.position {
            Some((line, col)) => {
                format!(
                    "{}:{}:{}: {}: {}",
                    self.file, line, col, self.path, self.message
                )
            }
            None => format!("{}: {}: {}", self.file, self.path, self.message),
        }
    }
}

/// Converts a byte offset into 1-based (line, column); the column counts characters.
pub(crate) fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(src.len());
    while !src.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = src[line_start..offset].chars().count() + 1;
    (line, col)
}

/// Source text plus file name: the factory of positioned errors.
#[derive(Clone, Copy)]
pub(crate) struct Ctx<'a> {
    pub file: &'a str,
    pub src: &'a str,
}

impl Ctx<'_> {
    /// An error located at the start of `span`.
    pub(crate) fn err(
        &self,
        kind: SpecErrorKind,
        span: &Range<usize>,
        path: impl fmt::Display,
        message: impl Into<String>,
    ) -> SpecError {
        SpecError {
            kind,
            file: self.file.to_string(),
            position: Some(line_col(self.src, span.start)),
            path: path.to_string(),
            message: message.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_lines_and_chars() {
        let s = "ab\ncθd\n";
        assert_eq!(line_col(s, 0), (1, 1));
        assert_eq!(line_col(s, 2), (1, 3));
        assert_eq!(line_col(s, 3), (2, 1));
        // 'θ' is two bytes; 'd' is the third character of line 2
        assert_eq!(line_col(s, 6), (2, 3));
        // offset inside a multi-byte char rounds down
        assert_eq!(line_col(s, 5), (2, 2));
        assert_eq!(line_col(s, 100), (3, 1));
    }

    #[test]
    fn display_format() {
        let ctx = Ctx {
            file: "x.toml",
            src: "a\nbc = 1\n",
        };
        let e = ctx.err(SpecErrorKind::Value, &(5..6), "p.bc", "too big");
        assert_eq!(e.to_string(), "x.toml:2:4: p.bc: too big");
        assert_eq!(e.line(), Some(2));
    }
}

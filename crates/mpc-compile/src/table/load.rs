//! Reading a stored table back: the bytes of a table file (refused early when they are
//! not a table) and their validation by the runtime's parser. Every table tool loads
//! through here, so each reports a missing or damaged file the same way: the error
//! names the file, the defect and what to do.

use std::io::Read;
use std::path::Path;

use mpc_runtime::format::MAGIC;
use mpc_runtime::{Table, TableError};

use crate::input::InputError;

/// Largest table file the tools read (1 GiB; the largest stored table is a few MB).
pub(crate) const MAX_TABLE_FILE: u64 = 1 << 30;

/// Why a table file could not be loaded. The underlying error is part of the message
/// (not a `source`), so that a printed error chain says it once.
#[derive(Debug, thiserror::Error)]
pub enum TableLoadError {
    /// The file could not be read.
    #[error("cannot read table '{path}': {io} ({fix})")]
    Read {
        /// The file.
        path: String,
        /// What the system said.
        io: std::io::Error,
        /// What to check.
        fix: &'static str,
    },
    /// The bytes are not a valid table.
    #[error("'{path}' is not a valid table: {defect} ({fix})")]
    Invalid {
        /// The file.
        path: String,
        /// What the parser found.
        defect: TableError,
        /// What to do.
        fix: &'static str,
    },
    /// The file is larger than [`MAX_TABLE_FILE`].
    #[error("'{path}' has {size} bytes, more than the {MAX_TABLE_FILE} bytes of a table the tools read (give a table written by `mpc-compile build`)")]
    TooLarge {
        /// The file.
        path: String,
        /// Its size (at least `MAX_TABLE_FILE + 1` when found while reading).
        size: u64,
    },
}

/// Reads a table file through the one bounded reader's rules ([`crate::input`]): only a
/// regular file is opened (a FIFO, which would block, a device such as `/dev/zero`, or a
/// directory is refused), its size is checked against [`MAX_TABLE_FILE`] before a byte is
/// read (a 3 GB sparse file is refused at once), the magic is checked on the first 8 bytes
/// before the rest is read, and at most [`MAX_TABLE_FILE`] bytes are read (a file that grows
/// meanwhile). A file shorter than the magic is returned as it is (the parser names it).
pub fn read_table_bytes(path: &Path) -> Result<Vec<u8>, TableLoadError> {
    let err = |io: std::io::Error| {
        let fix = match io.kind() {
            std::io::ErrorKind::NotFound => "check the path",
            std::io::ErrorKind::PermissionDenied => "check the file permissions",
            _ => "check that it is a readable file",
        };
        TableLoadError::Read {
            path: path.display().to_string(),
            io,
            fix,
        }
    };
    let mut f = crate::input::open_regular(path).map_err(|e| match e {
        InputError::Io { source } => err(source),
        other => TableLoadError::Read {
            path: path.display().to_string(),
            io: std::io::Error::other(other.to_string()),
            fix: "give a table file",
        },
    })?;
    let size = f.metadata().map_err(err)?.len();
    if size > MAX_TABLE_FILE {
        return Err(TableLoadError::TooLarge {
            path: path.display().to_string(),
            size,
        });
    }
    let mut bytes = Vec::with_capacity(size as usize);
    (&mut f)
        .take(MAGIC.len() as u64)
        .read_to_end(&mut bytes)
        .map_err(err)?;
    if bytes.len() < MAGIC.len() {
        return Ok(bytes);
    }
    if bytes != MAGIC {
        return Err(TableLoadError::Invalid {
            path: path.display().to_string(),
            defect: TableError::BadMagic,
            fix: "give a table written by `mpc-compile build`",
        });
    }
    f.take(MAX_TABLE_FILE + 1 - bytes.len() as u64)
        .read_to_end(&mut bytes)
        .map_err(err)?;
    if bytes.len() as u64 > MAX_TABLE_FILE {
        return Err(TableLoadError::TooLarge {
            path: path.display().to_string(),
            size: bytes.len() as u64,
        });
    }
    Ok(bytes)
}

/// Validates table bytes read from `path` with the runtime's parser.
pub fn parse_table<'a>(path: &Path, bytes: &'a [u8]) -> Result<Table<'a>, TableLoadError> {
    Table::parse(bytes).map_err(|defect| {
        let fix = match defect {
            TableError::BadMagic | TableError::TooShort { .. } => {
                "give a table written by `mpc-compile build`"
            }
            TableError::ChecksumMismatch { .. } | TableError::LengthMismatch { .. } => {
                "the file is damaged or truncated; rebuild it with `mpc-compile build`"
            }
            TableError::UnsupportedVersion { .. } | TableError::BigEndian => {
                "rebuild it from its spec with this version of `mpc-compile build`"
            }
            TableError::TooLarge { .. } => "the table exceeds this runtime's compile-time limits",
            _ => "the file is damaged; rebuild it with `mpc-compile build`",
        };
        TableLoadError::Invalid {
            path: path.display().to_string(),
            defect,
            fix,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_file(name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let path = std::env::temp_dir().join(format!("mpc-load-{}-{name}", std::process::id()));
        std::fs::write(&path, bytes).unwrap();
        path
    }

    #[test]
    fn refuses_a_missing_file_and_a_wrong_magic_naming_the_file() {
        let missing = Path::new("/nonexistent/t.bin");
        let e = read_table_bytes(missing).unwrap_err().to_string();
        assert!(
            e.starts_with("cannot read table '/nonexistent/t.bin': ")
                && e.ends_with("(check the path)"),
            "{e}"
        );
        let path = temp_file("magic", b"NOTATABLE and more bytes");
        let e = read_table_bytes(&path).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("'{}' is not a valid table: ", path.display())),
            "{e}"
        );
        assert!(
            e.ends_with("(give a table written by `mpc-compile build`)"),
            "{e}"
        );
        std::fs::remove_file(path).unwrap();
    }

    #[test]
    fn a_short_file_is_read_and_refused_by_the_parser() {
        let path = temp_file("short", b"MP");
        let bytes = read_table_bytes(&path).unwrap();
        assert_eq!(bytes, b"MP");
        let e = parse_table(&path, &bytes).unwrap_err();
        assert!(matches!(e, TableLoadError::Invalid { .. }), "{e}");
        std::fs::remove_file(path).unwrap();
    }
}

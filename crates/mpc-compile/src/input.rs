//! Bounded reading of every input file the tools take (specs, tables, keys, mpLP inputs,
//! trajectories, checkpoints): the one place that decides what may be read and how much.
//!
//! The path is resolved (links followed) and must name a regular file: a FIFO would block
//! the reader until some writer appears, and a device such as `/dev/zero` never ends. Its
//! size is checked against the caller's limit before a byte is read (a 3 GB sparse file is
//! refused at once), and the read itself stops at the limit, so a file that grows while it
//! is read cannot exceed it either.

use std::io::Read;
use std::path::Path;

/// Why an input file was not read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The operating system refused (missing, no permission, ...).
    #[error("{source}")]
    Io {
        /// What the system said.
        #[from]
        source: std::io::Error,
    },
    /// Not a regular file: a directory, FIFO, socket or device.
    #[error("it is {kind}, not a regular file")]
    NotRegular {
        /// "a directory", "a FIFO", ...
        kind: &'static str,
    },
    /// Larger than the limit of its kind.
    #[error("it has {size} bytes, more than the {limit} bytes this input may have")]
    TooLarge {
        /// Size found (at least `limit + 1` when found while reading).
        size: u64,
        /// The limit.
        limit: u64,
    },
}

impl InputError {
    /// What the user should check or do.
    pub fn fix(&self) -> &'static str {
        match self {
            InputError::Io { source } => match source.kind() {
                std::io::ErrorKind::NotFound => "check the path",
                std::io::ErrorKind::PermissionDenied => "check the file permissions",
                _ => "check that it is a readable file",
            },
            InputError::NotRegular { .. } => "give a regular file",
            InputError::TooLarge { .. } => "give the right file",
        }
    }
}

/// What a non-regular file is, for the error.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
    }
    "not a regular file"
}

/// Opens `path` for reading after checking that it names a regular file (links followed).
pub(crate) fn open_regular(path: &Path) -> Result<std::fs::File, InputError> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(InputError::NotRegular {
            kind: kind_of(&meta),
        });
    }
    let file = std::fs::File::open(path)?;
    // The path may have been replaced between the two calls: check what was opened.
    let opened = file.metadata()?;
    if !opened.is_file() {
        return Err(InputError::NotRegular {
            kind: kind_of(&opened),
        });
    }
    Ok(file)
}

/// Reads the whole regular file `path`, refusing it before reading when it has more than
/// `limit` bytes.
pub(crate) fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, InputError> {
    let file = open_regular(path)?;
    let size = file.metadata()?.len();
    if size > limit {
        return Err(InputError::TooLarge { size, limit });
    }
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(InputError::TooLarge {
            size: bytes.len() as u64,
            limit,
        });
    }
    Ok(bytes)
}

/// [`read_bounded`] of UTF-8 text.
pub fn read_bounded_text(path: &Path, limit: u64) -> Result<String, InputError> {
    let bytes = read_bounded(path, limit)?;
    String::from_utf8(bytes).map_err(|_| InputError::Io {
        source: std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "the file is not UTF-8 text",
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_fifos_are_refused_before_reading() {
        let e = read_bounded(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(
            matches!(e, InputError::NotRegular { kind: "a device" }),
            "{e}"
        );
        let e = read_bounded(Path::new("/"), 1 << 20).unwrap_err();
        assert!(
            matches!(
                e,
                InputError::NotRegular {
                    kind: "a directory"
                }
            ),
            "{e}"
        );
        #[cfg(unix)]
        {
            let fifo = std::env::temp_dir().join(format!("mpc-input-fifo-{}", std::process::id()));
            let _ = std::fs::remove_file(&fifo);
            let made = std::process::Command::new("mkfifo").arg(&fifo).status();
            if made.map(|s| s.success()).unwrap_or(false) {
                // Opening a FIFO for reading would block forever without a writer.
                let e = read_bounded(&fifo, 1 << 20).unwrap_err();
                assert!(
                    matches!(e, InputError::NotRegular { kind: "a FIFO" }),
                    "{e}"
                );
                std::fs::remove_file(&fifo).unwrap();
            }
        }
    }

    #[test]
    fn a_sparse_file_beyond_the_limit_is_refused_by_its_size() {
        let path = std::env::temp_dir().join(format!("mpc-input-sparse-{}", std::process::id()));
        let f = std::fs::File::create(&path).unwrap();
        f.set_len(3 << 30).unwrap(); // 3 GiB, no blocks written
        let e = read_bounded(&path, 1 << 20).unwrap_err();
        assert!(
            matches!(e, InputError::TooLarge { size, limit } if size == 3 << 30 && limit == 1 << 20),
            "{e}"
        );
        std::fs::remove_file(&path).unwrap();
        let small = std::env::temp_dir().join(format!("mpc-input-small-{}", std::process::id()));
        std::fs::write(&small, b"abc").unwrap();
        assert_eq!(read_bounded(&small, 3).unwrap(), b"abc");
        assert!(matches!(
            read_bounded(&small, 2),
            Err(InputError::TooLarge { size: 3, limit: 2 })
        ));
        std::fs::remove_file(&small).unwrap();
    }
}

//! Bounded reading of `ur5-sim`'s input files: the stored tables (`--tables DIR`) and a URDF
//! (`--urdf`).
//!
//! The path is resolved (links followed) and must name a regular file: a FIFO would block the
//! reader until some writer appears, and a device such as `/dev/zero` never ends. Its size is
//! checked against the caller's limit before a byte is read (a 3 GB sparse file is refused at
//! once), and the read itself stops at the limit, so a file that grows meanwhile cannot exceed
//! it either.
//!
//! This is a small equivalent of `mpc_compile::input::read_bounded`, not a use of it:
//! `ur5-sim` uses `mpc-runtime` exactly as an embedded user would and does not depend on the
//! offline compiler (it runs the `mpc-compile` binary only for `ur5-sim sweep`).

use std::io::Read;
use std::path::Path;

/// Largest table file read [bytes] (the tools' limit, 1 GiB; the stored UR5 tables have a few
/// hundred kB).
pub const MAX_TABLE_BYTES: u64 = 1 << 30;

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
    "a special file"
}

/// Why [`read_bounded`] refused or could not read a file; one line without the path (the
/// caller names the file).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The system's error.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A directory, FIFO, socket, device or other special file.
    #[error("it is {kind}, not a regular file (give a regular file)")]
    NotRegular {
        /// "a directory", "a FIFO", "a socket", "a device" or "a special file".
        kind: &'static str,
    },
    /// More bytes than the caller's limit.
    #[error("it has {size} bytes, more than the {limit} accepted")]
    TooLarge {
        /// Its size (or the bytes read past the limit).
        size: u64,
        /// The limit.
        limit: u64,
    },
}

/// Reads the whole regular file `path`, refusing it before reading when it has more than
/// `limit` bytes.
pub fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    let too_large = |size: u64| ReadError::TooLarge { size, limit };
    let not_regular = |meta: &std::fs::Metadata| ReadError::NotRegular {
        kind: kind_of(meta),
    };
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(not_regular(&meta));
    }
    let file = std::fs::File::open(path)?;
    // The path may have been replaced between the two calls: check what was opened.
    let opened = file.metadata()?;
    if !opened.is_file() {
        return Err(not_regular(&opened));
    }
    if opened.len() > limit {
        return Err(too_large(opened.len()));
    }
    let mut bytes = Vec::with_capacity(opened.len() as usize);
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_large_files_are_refused_before_reading() {
        let e = read_bounded(Path::new("/dev/zero"), 1 << 20)
            .unwrap_err()
            .to_string();
        assert!(e.contains("a device, not a regular file"), "{e}");
        let e = read_bounded(Path::new("/"), 1 << 20)
            .unwrap_err()
            .to_string();
        assert!(e.contains("a directory, not a regular file"), "{e}");
        let path = std::env::temp_dir().join(format!("ur5-input-sparse-{}", std::process::id()));
        let f = std::fs::File::create(&path).unwrap();
        f.set_len(3 << 30).unwrap(); // 3 GiB, no blocks written
        let e = read_bounded(&path, 1 << 20).unwrap_err();
        assert!(
            matches!(
                e,
                ReadError::TooLarge {
                    size: 3221225472,
                    limit: 1048576
                }
            ),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            "it has 3221225472 bytes, more than the 1048576 accepted"
        );
        f.set_len(3).unwrap();
        assert_eq!(read_bounded(&path, 3).unwrap(), vec![0, 0, 0]);
        std::fs::remove_file(&path).unwrap();
    }
}

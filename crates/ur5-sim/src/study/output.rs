//! Output files written whole or not at all.
//!
//! Each file is written to a temporary file in the same directory (`.NAME.tmp.PID`), synced,
//! and renamed over the target, so a reader never sees a partial file and a failed or
//! interrupted write leaves the old file in place (a `kill -9` between write and rename can
//! leave the temporary file behind; its name says which process wrote it). A target that
//! exists but is not a regular file (a symbolic link, a device such as /dev/null, a FIFO, a
//! directory) is refused: renaming over it would replace the link or the device, and writing
//! through it would write where the link points.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically; an existing regular file keeps its permissions.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let permissions = match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.file_type().is_file() => Some(meta.permissions()),
        Ok(meta) => {
            let what = if meta.file_type().is_symlink() {
                "a symbolic link"
            } else if meta.is_dir() {
                "a directory"
            } else {
                "a special file (device, FIFO or socket)"
            };
            return Err(std::io::Error::other(format!(
                "it is {what}, not a regular file; refusing to replace it"
            )));
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(e),
    };
    let tmp = temporary_path(path)?;
    // A stale temporary file of a killed process with the same id is removed (if it is a
    // symbolic link, the link itself goes, not its target); `create_new` then refuses anything
    // that appears in between.
    let _ = std::fs::remove_file(&tmp);
    let result = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        if let Some(p) = permissions {
            f.set_permissions(p)?;
        }
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// The one-line message of a failed [`write_atomically`], with a hint when permissions are the
/// cause.
pub fn write_error(path: &Path, e: &std::io::Error) -> String {
    let hint = if e.kind() == std::io::ErrorKind::PermissionDenied {
        " (check that the directory is writable)"
    } else {
        ""
    };
    format!("cannot write {}: {e}{hint}", path.display())
}

/// `DIR/.NAME.tmp.PID` next to `path`.
fn temporary_path(path: &Path) -> std::io::Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other("the path has no file name"))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp.{}", std::process::id()));
    Ok(dir.join(tmp_name))
}

//! File helpers of the command line: specs and text inputs read (bounded), outputs checked
//! against inputs ([`Paths`], the one output rule) and written atomically; every error names
//! the file and the fix.
//! (Tables load through [`mpc_compile::table::read_table_bytes`] and
//! [`mpc_compile::table::parse_table`].)

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use mpc_compile::input::InputError;

/// What to check for an I/O error on a path the user gave.
fn io_fix(e: &std::io::Error, path: &Path) -> &'static str {
    mpc_compile::spec::io_hint(e, path)
}

/// Reads and validates a problem spec through [`Problem::from_file`](mpc_compile::spec::Problem::from_file),
/// so that every error, reading included, has the `file:line:column: field: message` or
/// `file: (file): message` form of docs/spec.md.
pub(super) fn load_spec(path: &Path) -> anyhow::Result<mpc_compile::spec::Problem> {
    Ok(mpc_compile::spec::Problem::from_file(path)?)
}

/// Reads a UTF-8 input file of at most `limit` bytes through the one bounded reader
/// ([`mpc_compile::input::read_bounded_text`]: a regular file only, its size checked before
/// a byte is read); `what` names it in the error ("mpLP input", "secret key").
pub(super) fn read_text(path: &Path, what: &str, limit: u64) -> anyhow::Result<String> {
    mpc_compile::input::read_bounded_text(path, limit).map_err(|e| {
        let fix = match &e {
            InputError::Io { source } => io_fix(source, path),
            other => other.fix(),
        };
        anyhow!("cannot read {what} '{}': {e} ({fix})", path.display())
    })
}

/// What a path names, to tell whether two paths are one file: the device and inode of an
/// existing file (links followed, so a symbolic or hard link is its target), otherwise the
/// path it would be created at (its directory resolved, so `d/./f` and `d/f` are one).
#[derive(Debug, PartialEq, Eq)]
enum FileId {
    Inode(u64, u64),
    Path(PathBuf),
}

fn file_id(path: &Path) -> FileId {
    if let Ok(m) = std::fs::metadata(path) {
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            return FileId::Inode(m.dev(), m.ino());
        }
        #[cfg(not(unix))]
        {
            let _ = m;
            if let Ok(c) = path.canonicalize() {
                return FileId::Path(c);
            }
        }
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match (path.file_name(), std::fs::canonicalize(parent)) {
        (Some(name), Ok(dir)) => FileId::Path(dir.join(name)),
        _ => FileId::Path(path.to_path_buf()),
    }
}

/// Every file a command reads and writes, with the flag (or argument) that names it, checked
/// together by [`Paths::check`] before anything is read or written. This is the one output
/// rule of every subcommand (README, "Output files"):
///
/// * an output naming an input file is refused (same device and inode, through symbolic and
///   hard links; an input is never overwritten);
/// * two outputs naming one file are refused (also when it does not exist yet);
/// * an output that is an existing key file (secret or public, `keygen`'s format) is refused;
/// * with a work directory, its checkpoints are inputs, and an output named like a
///   checkpoint (`*.ckpt`) inside it is refused.
///
/// Commands without an output file (inspect, check, verify, eval, diff-tables,
/// verify-signature, plan, run-part: stdout, or the work directory that `dp::checkpoint`
/// manages) have nothing to check.
#[derive(Default)]
pub(super) struct Paths {
    inputs: Vec<(String, PathBuf)>,
    outputs: Vec<(String, PathBuf)>,
    work_dir: Option<PathBuf>,
}

impl Paths {
    pub(super) fn new() -> Self {
        Self::default()
    }

    /// An input file (`-`, standard input, is no file and is skipped).
    pub(super) fn input(mut self, flag: &str, path: &Path) -> Self {
        if path.as_os_str() != "-" {
            self.inputs.push((flag.to_string(), path.to_path_buf()));
        }
        self
    }

    /// An output file.
    pub(super) fn output(mut self, flag: &str, path: &Path) -> Self {
        self.outputs.push((flag.to_string(), path.to_path_buf()));
        self
    }

    /// An optional output file.
    pub(super) fn output_opt(self, flag: &str, path: Option<&Path>) -> Self {
        match path {
            Some(p) => self.output(flag, p),
            None => self,
        }
    }

    /// The work directory of checkpoints (read and written by the build itself).
    pub(super) fn work_dir(mut self, dir: Option<&Path>) -> Self {
        self.work_dir = dir.map(Path::to_path_buf);
        self
    }

    /// Applies the rule (see [`Paths`]); the error names the output, its flag and the file it
    /// would overwrite.
    pub(super) fn check(mut self) -> anyhow::Result<()> {
        let work_dir = self.work_dir.as_ref().map(|d| (d.clone(), file_id(d)));
        if let Some((dir, _)) = &work_dir {
            // Its checkpoints are read by --resume, run-part and merge.
            if let Ok(entries) = std::fs::read_dir(dir) {
                for e in entries.flatten() {
                    let path = e.path();
                    if path.extension().is_some_and(|x| x == "ckpt") {
                        self.inputs.push(("--work-dir checkpoint".into(), path));
                    }
                }
            }
        }
        let inputs: Vec<(&str, &Path, FileId)> = self
            .inputs
            .iter()
            .filter(|(_, p)| std::fs::metadata(p).is_ok())
            .map(|(f, p)| (f.as_str(), p.as_path(), file_id(p)))
            .collect();
        let mut seen: Vec<(&str, &Path, FileId)> = Vec::with_capacity(self.outputs.len());
        for (flag, out) in &self.outputs {
            let id = file_id(out);
            if let Some((in_flag, input, _)) = inputs.iter().find(|(_, _, i)| *i == id) {
                anyhow::bail!(
                    "output '{}' ({flag}) is the input file '{}' ({in_flag}); give another output path (an input is never overwritten)",
                    out.display(),
                    input.display()
                );
            }
            if let Some((other_flag, other, _)) = seen.iter().find(|(_, _, i)| *i == id) {
                anyhow::bail!(
                    "{other_flag} '{}' and {flag} '{}' are the same file; give two paths",
                    other.display(),
                    out.display()
                );
            }
            if let Some(kind) = mpc_compile::table::sign::key_file_kind(out) {
                anyhow::bail!(
                    "output '{}' ({flag}) is a {kind} file; a key is never overwritten: give another output path",
                    out.display()
                );
            }
            if let Some((dir, dir_id)) = &work_dir {
                let parent = match out.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p,
                    _ => Path::new("."),
                };
                if out.extension().is_some_and(|x| x == "ckpt") && file_id(parent) == *dir_id {
                    anyhow::bail!(
                        "output '{}' ({flag}) is a checkpoint of --work-dir '{}'; give a path outside its checkpoints",
                        out.display(),
                        dir.display()
                    );
                }
            }
            seen.push((flag.as_str(), out.as_path(), id));
        }
        Ok(())
    }
}

/// Writes an output file atomically; the error names the file and the fix (once, without
/// repeating the OS message).
pub(super) fn write_output(bytes: &[u8], path: &Path) -> anyhow::Result<()> {
    mpc_compile::table::write_bytes_atomically(bytes, path).map_err(|e| {
        let os = match &e {
            mpc_compile::table::TableWriteError::Io { source, .. } => {
                if source.raw_os_error().is_none() {
                    // The writer's own refusal already says what to do.
                    return anyhow!("cannot write '{}': {source}", path.display());
                }
                source.to_string()
            }
            other => other.to_string(),
        };
        let fix = if path.is_dir() {
            "it is a directory; give a file name"
        } else {
            "check that the directory exists and is writable"
        };
        anyhow!("cannot write '{}': {os} ({fix})", path.display())
    })
}

/// Creates an output directory; the error names it and the fix.
pub(super) fn create_output_dir(dir: &Path, flag: &str) -> anyhow::Result<()> {
    if dir.exists() && !dir.is_dir() {
        anyhow::bail!(
            "cannot create output directory '{}' ({flag}): a file of that name exists; give a directory",
            dir.display()
        );
    }
    std::fs::create_dir_all(dir).map_err(|e| {
        anyhow!(
            "cannot create output directory '{}' ({flag}): {e} (check the path and permissions)",
            dir.display()
        )
    })
}

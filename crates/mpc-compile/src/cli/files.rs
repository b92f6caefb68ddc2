//! File helpers of the command line: specs and text inputs read, outputs written
//! atomically, inputs never overwritten; every error names the file and the fix.
//! (Tables load through [`mpc_compile::table::read_table_bytes`] and
//! [`mpc_compile::table::parse_table`].)

use std::path::Path;

use anyhow::anyhow;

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

/// Reads a UTF-8 input file; `what` names it in the error ("spec", "mpLP input").
pub(super) fn read_text(path: &Path, what: &str) -> anyhow::Result<String> {
    std::fs::read_to_string(path).map_err(|e| {
        anyhow!(
            "cannot read {what} '{}': {e} ({})",
            path.display(),
            io_fix(&e, path)
        )
    })
}

/// True when `a` and `b` name the same existing file (through links too).
pub(super) fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        ma.dev() == mb.dev() && ma.ino() == mb.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (ma, mb);
        matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
    }
}

/// Refuses an output path (`flag`) that names the input file: an input is never overwritten.
pub(super) fn refuse_same_file(input: &Path, output: &Path, flag: &str) -> anyhow::Result<()> {
    if same_file(input, output) {
        anyhow::bail!(
            "output '{}' ({flag}) is the input file '{}'; give another output path (an input is never overwritten)",
            output.display(),
            input.display()
        );
    }
    Ok(())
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

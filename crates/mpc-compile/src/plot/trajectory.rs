//! Closed-loop trajectories to draw over a partition.
//!
//! `mpc-compile closed-loop` reports costs, not state sequences, so the overlay reads a
//! plain file: CSV with one state `z1,z2,...,z_nz` per line (blank lines and lines starting
//! with `#` skipped; a first line that is not numeric is a header), or JSON, either an array
//! of states `[[z1, z2, ...], ...]` or an object with such an array under `"states"`.

use std::path::Path;

use super::PlotError;

/// What is wrong with the contents of a trajectory file.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// A CSV line past the first that is not a list of numbers.
    #[error("line {line}: not a list of numbers: {text:?}")]
    NotNumbers {
        /// 1-based line number.
        line: usize,
        /// The line, trimmed.
        text: String,
    },
    /// JSON of neither accepted form.
    #[error("expected [[z1, z2, ...], ...] or {{\"states\": [...]}}: {0}")]
    Json(#[source] serde_json::Error),
    /// No state at all.
    #[error("no state in the file")]
    Empty,
    /// A state of another dimension than the table's.
    #[error("state {state} has {found} coordinates, the table has nz = {nz}")]
    Dimension {
        /// 1-based index of the state.
        state: usize,
        /// Its coordinates.
        found: usize,
        /// The table's nz.
        nz: usize,
    },
    /// A NaN or an infinity.
    #[error("state {state} has a non-finite coordinate")]
    NotFinite {
        /// 1-based index of the state.
        state: usize,
    },
}

/// Largest trajectory file read (bytes): `closed-loop --trajectory-out` writes about 50 bytes
/// per state.
pub(crate) const MAX_TRAJECTORY_FILE: u64 = 256 << 20;

/// Reads a trajectory of states of dimension `nz` (the format follows the extension:
/// `.json` is JSON, anything else CSV): a regular file of at most [`MAX_TRAJECTORY_FILE`]
/// bytes ([`crate::input::read_bounded_text`]).
pub fn read_trajectory(path: &Path, nz: usize) -> Result<Vec<Vec<f64>>, PlotError> {
    let text = crate::input::read_bounded_text(path, MAX_TRAJECTORY_FILE).map_err(|e| {
        PlotError::Trajectory(format!(
            "cannot read '{}': {e} ({})",
            path.display(),
            e.fix()
        ))
    })?;
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let states = if is_json {
        parse_json(&text)
    } else {
        parse_csv(&text)
    }
    .and_then(|states| check(&states, nz).map(|()| states))
    .map_err(|error| PlotError::TrajectoryFile {
        path: path.display().to_string(),
        error,
    })?;
    Ok(states)
}

fn check(states: &[Vec<f64>], nz: usize) -> Result<(), TrajectoryError> {
    if states.is_empty() {
        return Err(TrajectoryError::Empty);
    }
    for (i, s) in states.iter().enumerate() {
        if s.len() != nz {
            return Err(TrajectoryError::Dimension {
                state: i + 1,
                found: s.len(),
                nz,
            });
        }
        if s.iter().any(|v| !v.is_finite()) {
            return Err(TrajectoryError::NotFinite { state: i + 1 });
        }
    }
    Ok(())
}

/// Parses the CSV form (see the module docs).
pub(crate) fn parse_csv(text: &str) -> Result<Vec<Vec<f64>>, TrajectoryError> {
    let mut states = Vec::new();
    let mut first = true;
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let row: Result<Vec<f64>, _> = line.split(',').map(|f| f.trim().parse::<f64>()).collect();
        match row {
            Ok(r) => states.push(r),
            Err(_) if first => {}
            Err(_) => {
                return Err(TrajectoryError::NotNumbers {
                    line: n + 1,
                    text: line.to_string(),
                })
            }
        }
        first = false;
    }
    Ok(states)
}

/// Parses the JSON form (see the module docs).
pub(crate) fn parse_json(text: &str) -> Result<Vec<Vec<f64>>, TrajectoryError> {
    #[derive(serde::Deserialize)]
    #[serde(untagged)]
    enum Form {
        States(Vec<Vec<f64>>),
        Object { states: Vec<Vec<f64>> },
    }
    match serde_json::from_str::<Form>(text) {
        Ok(Form::States(s)) | Ok(Form::Object { states: s }) => Ok(s),
        Err(e) => Err(TrajectoryError::Json(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_with_header_comments_and_blank_lines() {
        let s = parse_csv("z1,z2\n# start\n1, 2\n\n3.5,-4e-1\n").unwrap();
        assert_eq!(s, vec![vec![1.0, 2.0], vec![3.5, -0.4]]);
        assert!(parse_csv("1,2\nx,y\n").is_err());
        assert!(check(&parse_csv("1,2\n3\n").unwrap(), 2).is_err());
        assert!(check(&[], 2).is_err());
    }

    #[test]
    fn json_forms() {
        assert_eq!(parse_json("[[1,2],[3,4]]").unwrap().len(), 2);
        assert_eq!(
            parse_json("{\"states\": [[1,2]]}").unwrap(),
            vec![vec![1.0, 2.0]]
        );
        assert!(parse_json("{\"z\": 1}").is_err());
    }
}

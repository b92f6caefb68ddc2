//! Closed-loop trajectories to draw over a partition.
//!
//! `mpc-compile closed-loop` reports costs, not state sequences, so the overlay reads a
//! plain file: CSV with one state `z1,z2,...,z_nz` per line (blank lines and lines starting
//! with `#` skipped; a first line that is not numeric is a header), or JSON, either an array
//! of states `[[z1, z2, ...], ...]` or an object with such an array under `"states"`.

use std::path::Path;

use super::PlotError;

/// Largest trajectory file read (bytes): `closed-loop --trajectory-out` writes about 50 bytes
/// per state.
pub const MAX_TRAJECTORY_FILE: u64 = 256 << 20;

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
    .map_err(|e| PlotError::Trajectory(format!("'{}': {e}", path.display())))?;
    check(&states, nz).map_err(|e| PlotError::Trajectory(format!("'{}': {e}", path.display())))?;
    Ok(states)
}

fn check(states: &[Vec<f64>], nz: usize) -> Result<(), String> {
    if states.is_empty() {
        return Err("no state in the file".into());
    }
    for (i, s) in states.iter().enumerate() {
        if s.len() != nz {
            return Err(format!(
                "state {} has {} coordinates, the table has nz = {nz}",
                i + 1,
                s.len()
            ));
        }
        if s.iter().any(|v| !v.is_finite()) {
            return Err(format!("state {} has a non-finite coordinate", i + 1));
        }
    }
    Ok(())
}

/// Parses the CSV form (see the module docs).
pub fn parse_csv(text: &str) -> Result<Vec<Vec<f64>>, String> {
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
            Err(_) => return Err(format!("line {}: not a list of numbers: {line:?}", n + 1)),
        }
        first = false;
    }
    Ok(states)
}

/// Parses the JSON form (see the module docs).
pub fn parse_json(text: &str) -> Result<Vec<Vec<f64>>, String> {
    #[derive(serde::Deserialize)]
    #[serde(untagged)]
    enum Form {
        States(Vec<Vec<f64>>),
        Object { states: Vec<Vec<f64>> },
    }
    match serde_json::from_str::<Form>(text) {
        Ok(Form::States(s)) | Ok(Form::Object { states: s }) => Ok(s),
        Err(e) => Err(format!(
            "expected [[z1, z2, ...], ...] or {{\"states\": [...]}}: {e}"
        )),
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

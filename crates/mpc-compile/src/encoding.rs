//! How bytes are printed for people: spec hashes, key ids.

/// Lower-case hex of bytes (how spec hashes and key ids are printed).
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

//! Byte-level edits of stored tables for the tests that forge them: the section directory
//! read by hand (offset, length) and the CRC re-fixed, as a hostile user would.

use mpc_runtime::format::{crc32, off2, CHECKSUM_START, DIR_ENTRY_LEN};

/// `(offset, length)` of directory entry `index` (either format version: both directories
/// start at byte 128 with 16-byte entries).
pub fn section(bytes: &[u8], index: usize) -> (usize, usize) {
    let at = off2::DIRECTORY + DIR_ENTRY_LEN * index;
    let o = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
    let l = u64::from_le_bytes(bytes[at + 8..at + 16].try_into().unwrap()) as usize;
    (o, l)
}

/// Swaps the `len`-byte blocks at `a` and `b`.
pub fn swap_blocks(bytes: &mut [u8], a: usize, b: usize, len: usize) {
    let first = bytes[a..a + len].to_vec();
    bytes.copy_within(b..b + len, a);
    bytes[b..b + len].copy_from_slice(&first);
}

/// Re-fixes the CRC-32 after an edit.
pub fn fix_crc(bytes: &mut [u8]) {
    let crc = crc32(&bytes[CHECKSUM_START..]);
    bytes[8..12].copy_from_slice(&crc.to_le_bytes());
}

//! Ed25519 verification of signed tables (cargo feature `signature`).
//!
//! A signed table (format version 2, header flag bit 2) carries a 104-byte signature section:
//! algorithm 1 (Ed25519), a 32-byte key id and a 64-byte signature over the signed message
//! (table bytes `12 ..` the signature section, see `docs/table-format.md`). The key id is the
//! signer's Ed25519 public key itself, so a table signed by another key is told apart from a
//! forged one without any hashing.
//!
//! The crate used is `ed25519-dalek` (2.x, default features off): maintained, pure Rust,
//! `no_std` without an allocator, and it builds for `thumbv7em-none-eabihf`. Verification is
//! `verify_strict` (rejects small-order keys and non-canonical signatures). Nothing here
//! allocates or panics; the checks are constant-time as far as the crate makes them.

use core::fmt;

use ed25519_dalek::{Signature, VerifyingKey};

use crate::{format, Table, TableError};

/// Why a table's signature was not accepted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SignatureError {
    /// The bytes are not a valid table at all (checksum, layout, ...).
    Table(TableError),
    /// The table has no signature section, but a key is required.
    Unsigned,
    /// The signature section names another key than the one given.
    WrongKey,
    /// The public key given is not a valid Ed25519 point (or a weak one).
    BadPublicKey,
    /// The signature does not verify: the table was changed after signing.
    Invalid,
}

impl fmt::Display for SignatureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SignatureError::Table(e) => write!(f, "not a valid table: {e}"),
            SignatureError::Unsigned => {
                write!(f, "table is not signed but a signature is required")
            }
            SignatureError::WrongKey => write!(f, "table is signed by another key"),
            SignatureError::BadPublicKey => write!(f, "public key is not a valid Ed25519 key"),
            SignatureError::Invalid => {
                write!(f, "signature does not verify: table changed after signing")
            }
        }
    }
}

impl core::error::Error for SignatureError {}

impl From<TableError> for SignatureError {
    fn from(e: TableError) -> Self {
        SignatureError::Table(e)
    }
}

impl<'a> Table<'a> {
    /// Checks that the table is signed by `public_key` (Ed25519, 32 bytes) and that the
    /// signature verifies over the signed message. An unsigned table is
    /// [`SignatureError::Unsigned`].
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_runtime::{SignatureError, Table};
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    /// let table = Table::parse(TABLE).unwrap();
    /// assert_eq!(table.verify_signature(&[7; 32]), Err(SignatureError::Unsigned));
    /// ```
    pub fn verify_signature(&self, public_key: &[u8; 32]) -> Result<(), SignatureError> {
        let view = self.signature().ok_or(SignatureError::Unsigned)?;
        if view.algorithm != format::SIGNATURE_ED25519 {
            return Err(SignatureError::Table(TableError::BadSignature));
        }
        if view.key_id != public_key {
            return Err(SignatureError::WrongKey);
        }
        let key = VerifyingKey::from_bytes(public_key).map_err(|_| SignatureError::BadPublicKey)?;
        if key.is_weak() {
            return Err(SignatureError::BadPublicKey);
        }
        let signature = Signature::from_bytes(view.signature);
        key.verify_strict(view.signed_bytes, &signature)
            .map_err(|_| SignatureError::Invalid)
    }

    /// [`Table::parse`] followed by [`Table::verify_signature`]: the table is accepted only
    /// when it is valid and signed by `public_key`. Use this where a key is compiled in.
    pub fn parse_signed(bytes: &'a [u8], public_key: &[u8; 32]) -> Result<Self, SignatureError> {
        let table = Table::parse(bytes)?;
        table.verify_signature(public_key)?;
        Ok(table)
    }
}

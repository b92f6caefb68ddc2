//! Ed25519 signing of tables: key files, the [`TableSigner`] of a secret key and the
//! re-encoding of a table as a signed version-2 table.
//!
//! Key files are one line of text after a header line, so they can be read, diffed and pasted
//! into firmware: the secret key file is `mpc-compile ed25519 secret key` then the 32-byte seed
//! in hex; the public key file is `mpc-compile ed25519 public key` then the 32-byte public key
//! in hex. The key id stored in a signed table is the public key itself
//! (`mpc_runtime::Table::verify_signature` compares it first, so "signed by another key" and
//! "changed after signing" are told apart).

use ed25519_dalek::{Signer, SigningKey};
use mpc_runtime::format::SIGNATURE_ED25519;
use mpc_runtime::Table;

use super::v2::{self, TableSigner, TailRecords, TailSections};
use super::{read_back, tree, ScheduledController, TableWriteError};

/// Header line of a secret key file.
pub(crate) const SECRET_KEY_HEADER: &str = "mpc-compile ed25519 secret key";
/// Header line of a public key file.
pub(crate) const PUBLIC_KEY_HEADER: &str = "mpc-compile ed25519 public key";

/// Largest key file read (bytes): `keygen` writes 96, so a larger one is not a key file (and
/// `--key /dev/zero` is never read without end).
pub const MAX_KEY_FILE: u64 = 4096;

/// `Some("secret key")` or `Some("public key")` when `path` names an existing regular file in
/// the key file format `keygen` writes (its first non-blank line is [`SECRET_KEY_HEADER`] or
/// [`PUBLIC_KEY_HEADER`]): the tools never write over one. Only a regular file of at most
/// [`MAX_KEY_FILE`] bytes is read; anything else is no key file.
pub fn key_file_kind(path: &std::path::Path) -> Option<&'static str> {
    let bytes = crate::input::read_bounded(path, MAX_KEY_FILE).ok()?;
    let text = String::from_utf8_lossy(&bytes);
    match text.lines().map(str::trim).find(|l| !l.is_empty())? {
        SECRET_KEY_HEADER => Some("secret key"),
        PUBLIC_KEY_HEADER => Some("public key"),
        _ => None,
    }
}

/// Why a key could not be made or a key file not be read.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum KeyError {
    /// The operating system gave no random bytes for a new key.
    #[error("no random source: {0}")]
    NoRandomSource(getrandom::Error),
    /// A key file of the other kind (`found` and `expected` are "secret key" or "public key").
    #[error("this is a {found} file, not a {expected} file")]
    OtherKind {
        /// The kind of the file given.
        found: &'static str,
        /// The kind asked for.
        expected: &'static str,
    },
    /// The first non-blank line is not the header.
    #[error("first line must be '{header}'")]
    Header {
        /// The header expected.
        header: &'static str,
    },
    /// More than one non-blank line after the header.
    #[error("more than one key line")]
    ExtraLines,
    /// The key line is not 64 hexadecimal digits.
    #[error("key line must be 64 hexadecimal digits (got {length} characters)")]
    KeyLine {
        /// Its length in bytes.
        length: usize,
    },
    /// A pair of digits did not parse as a byte.
    #[error(transparent)]
    Hex(#[from] std::num::ParseIntError),
}

/// An Ed25519 secret key that signs tables.
pub struct Ed25519Signer {
    key: SigningKey,
}

impl Ed25519Signer {
    /// The signer of a 32-byte secret seed.
    pub fn from_seed(seed: &[u8; 32]) -> Self {
        Self {
            key: SigningKey::from_bytes(seed),
        }
    }

    /// A new key from the operating system's random source.
    pub fn generate() -> Result<Self, KeyError> {
        let mut seed = [0u8; 32];
        getrandom::fill(&mut seed).map_err(KeyError::NoRandomSource)?;
        let s = Self::from_seed(&seed);
        seed.fill(0);
        Ok(s)
    }

    /// The public key (also the key id written into signed tables).
    pub fn public_key(&self) -> [u8; 32] {
        self.key.verifying_key().to_bytes()
    }

    /// Secret key file contents.
    pub fn secret_key_file(&self) -> String {
        format!(
            "{SECRET_KEY_HEADER}\n{}\n",
            crate::encoding::hex(&self.key.to_bytes())
        )
    }

    /// Parses a secret key file.
    pub fn from_secret_key_file(text: &str) -> Result<Self, KeyError> {
        Ok(Self::from_seed(&parse_key_file(text, SECRET_KEY_HEADER)?))
    }
}

impl TableSigner for Ed25519Signer {
    fn algorithm(&self) -> u32 {
        SIGNATURE_ED25519
    }
    fn key_id(&self) -> [u8; 32] {
        self.public_key()
    }
    fn sign(&self, message: &[u8]) -> Result<[u8; 64], String> {
        Ok(self.key.sign(message).to_bytes())
    }
}

/// Public key file contents.
pub fn public_key_file(key: &[u8; 32]) -> String {
    format!("{PUBLIC_KEY_HEADER}\n{}\n", crate::encoding::hex(key))
}

/// Parses a public key file.
pub fn parse_public_key_file(text: &str) -> Result<[u8; 32], KeyError> {
    parse_key_file(text, PUBLIC_KEY_HEADER)
}

fn parse_key_file(text: &str, header: &'static str) -> Result<[u8; 32], KeyError> {
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines.next().unwrap_or("");
    if first != header {
        let other = if header == SECRET_KEY_HEADER {
            PUBLIC_KEY_HEADER
        } else {
            SECRET_KEY_HEADER
        };
        // "mpc-compile ed25519 " is 20 bytes: the rest names the kind.
        return Err(if first == other {
            KeyError::OtherKind {
                found: &other[20..],
                expected: &header[20..],
            }
        } else {
            KeyError::Header { header }
        });
    }
    let body = lines.next().unwrap_or("");
    if lines.next().is_some() {
        return Err(KeyError::ExtraLines);
    }
    let mut out = [0u8; 32];
    if body.len() != 64 || !body.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(KeyError::KeyLine { length: body.len() });
    }
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(&body[2 * i..2 * i + 2], 16)?;
    }
    Ok(out)
}

/// Re-encodes a valid table (any version) as a version-3 table with a signature section
/// made by `signer`: pieces, laws, values, trees, the precision and the certificate section
/// are kept; an existing signature is replaced. The result is parsed back and must decode to the same
/// controller.
pub fn sign_table(bytes: &[u8], signer: &dyn TableSigner) -> Result<Vec<u8>, TableWriteError> {
    let t = Table::parse(bytes).map_err(TableWriteError::Input)?;
    let (controller, trees, records) = if t.format_version() == mpc_runtime::format::FORMAT_VERSION
    {
        let c = read_back(bytes).map_err(TableWriteError::Input)?;
        let tr = tree::read_tree(bytes).map_err(TableWriteError::Input)?;
        (
            ScheduledController::whole_simplex(c),
            vec![tr],
            TailRecords::default(),
        )
    } else {
        let d = v2::parse_and_decode(bytes).map_err(TableWriteError::Input)?;
        (d.controller, d.trees, d.tail)
    };
    let tail = TailSections {
        approximation: records.approximation.as_deref(),
        signer: Some(signer),
        precision: records.precision,
        rounding: records.rounding.as_deref(),
        stage_bounds: records.stage_bounds.as_ref(),
    };
    let signed = v2::encode_v3(&controller, &trees, &tail)?;
    Table::parse(&signed).map_err(TableWriteError::SelfCheck)?;
    let back = v2::parse_and_decode(&signed).map_err(TableWriteError::SelfCheck)?;
    if back.controller != controller || back.trees != trees {
        return Err(TableWriteError::Dimension(
            "signed table does not decode to the input table (writer bug)".into(),
        ));
    }
    Ok(signed)
}

//! SHA-256 checksums of what mvlift writes and reads back (dataset caches, checkpoints), so that a
//! file changed after it was written (flipped bytes, a bad copy, a disk error) is caught when it is
//! read instead of being used. SHA-256 rather than a CRC: `sha2` is already a dependency (export
//! hashes checkpoints with it), and it is fast enough (a 100 MB cache in well under a second).

use sha2::{Digest, Sha256};

/// Length of a digest in bytes.
pub const DIGEST_BYTES: usize = 32;

/// SHA-256 of `bytes`.
pub fn sha256(bytes: &[u8]) -> [u8; DIGEST_BYTES] {
    Sha256::digest(bytes).into()
}

/// Lower-case hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&sha256(bytes))
}

/// A running SHA-256 over several pieces, each framed by its length so that two different
/// sequences of pieces never hash alike (`"ab" + "c"` vs `"a" + "bc"`).
#[derive(Default)]
pub struct Framed(Sha256);

impl Framed {
    pub fn piece(&mut self, bytes: &[u8]) -> &mut Self {
        self.0.update((bytes.len() as u64).to_le_bytes());
        self.0.update(bytes);
        self
    }

    pub fn hex(self) -> String {
        hex(&self.0.finalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_digest_and_framing() {
        // FIPS 180-2 test vector
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let (mut a, mut b) = (Framed::default(), Framed::default());
        a.piece(b"ab").piece(b"c");
        b.piece(b"a").piece(b"bc");
        assert_ne!(a.hex(), b.hex());
    }
}

//! The payload codec: the only module that names `bincode`.
//!
//! bincode is unmaintained (RUSTSEC-2025-0141) and its 3.0.0 release is a placeholder that
//! does not compile, so it is pinned to exactly `=2.0.1` and kept behind this one module:
//! changing the payload encoding means adding a codec here, giving it a new [`CODEC_ID`]
//! (written into every header) and keeping the old decoder for files that name the old id.
//!
//! Codec id 1 is bincode 2.0.1 through serde with `config::standard()`,
//! `with_fixed_int_encoding()` and `with_little_endian()`: every integer has its natural
//! width (no varints), so the byte layout of a value does not depend on its magnitude and
//! a `Vec<f64>` of length N is an 8-byte length followed by N little-endian IEEE-754 words.
//! No size limit is configured: payloads are only decoded after their CRC has matched, so
//! the decoder never sees bytes Spate did not write.

use std::io::Write;

use bincode::config::{Config, Fixint, LittleEndian, NoLimit};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// Identifier of the payload encoding written by this build (stored in the header).
pub const CODEC_ID: u16 = 1;

/// Human-readable name of a codec id, for messages and `inspect`.
pub fn codec_name(id: u16) -> Option<&'static str> {
    match id {
        CODEC_ID => Some("bincode 2.0.1 (serde, fixed-width integers, little endian)"),
        _ => None,
    }
}

/// Whether this build can decode payloads written with codec `id`.
pub fn is_known(id: u16) -> bool {
    codec_name(id).is_some()
}

type Cfg = bincode::config::Configuration<LittleEndian, Fixint, NoLimit>;

fn config() -> Cfg {
    bincode::config::standard()
        .with_fixed_int_encoding()
        .with_little_endian()
}

// Compile-time reminder that the configuration really is the one documented above.
const _: fn() = || {
    fn is_config<C: Config>(_: C) {}
    is_config(config());
};

/// Why encoding failed: the writer failed (an I/O error, mapped to exit code 74 by the
/// worker), or the value cannot be represented (a programming error in the caller's type).
#[derive(Debug)]
pub enum EncodeFailure {
    /// The underlying writer returned this error.
    Io(std::io::Error),
    /// The value could not be encoded (e.g. a sequence of unknown length).
    Value(String),
}

/// Serializes `value` into `writer` with codec [`CODEC_ID`], streaming (no intermediate buffer).
pub fn encode_into<T, W>(value: &T, writer: &mut W) -> Result<(), EncodeFailure>
where
    T: Serialize + ?Sized,
    W: Write,
{
    match bincode::serde::encode_into_std_write(value, writer, config()) {
        Ok(_) => Ok(()),
        Err(bincode::error::EncodeError::Io { inner, .. }) => Err(EncodeFailure::Io(inner)),
        Err(other) => Err(EncodeFailure::Value(other.to_string())),
    }
}

/// Decodes a value written with codec `id` from exactly `bytes`.
///
/// Returns a message (not a bincode type, so no bincode type leaks out of this module) when
/// the bytes do not decode as `T`, when the codec is unknown, or when bytes are left over.
pub fn decode_exact<T: DeserializeOwned>(id: u16, bytes: &[u8]) -> Result<T, String> {
    if id != CODEC_ID {
        return Err(format!("unknown codec id {id}"));
    }
    match bincode::serde::decode_from_slice::<T, _>(bytes, config()) {
        Ok((value, used)) if used == bytes.len() => Ok(value),
        Ok((_, used)) => Err(format!(
            "the value ends after {used} of {} payload bytes",
            bytes.len()
        )),
        Err(e) => Err(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_fixed_width_little_endian() {
        let mut out = Vec::new();
        encode_into(&(1u32, vec![1.5f64], 7u64), &mut out).expect("encode");
        let mut expected = vec![1, 0, 0, 0];
        expected.extend_from_slice(&1u64.to_le_bytes());
        expected.extend_from_slice(&1.5f64.to_le_bytes());
        expected.extend_from_slice(&7u64.to_le_bytes());
        assert_eq!(out, expected);
        let back: (u32, Vec<f64>, u64) = decode_exact(CODEC_ID, &out).expect("decode");
        assert_eq!(back, (1, vec![1.5], 7));
    }

    #[test]
    fn trailing_bytes_are_rejected() {
        let mut out = Vec::new();
        encode_into(&5u32, &mut out).expect("encode");
        out.push(0);
        let err = decode_exact::<u32>(CODEC_ID, &out).expect_err("must fail");
        assert!(err.contains("ends after 4 of 5"), "{err}");
    }
}

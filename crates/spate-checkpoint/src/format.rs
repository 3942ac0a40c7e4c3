//! The on-disk header: encoding and validated parsing (layout in the crate documentation).
//!
//! The header is encoded by hand, not with the payload codec, so that reading it (for
//! `inspect`, for the scene/model checks) never depends on bincode and so that changing the
//! payload codec never changes the header.

use std::io::Read;
use std::path::Path;

use crate::codec;
use crate::error::CheckpointError;
use crate::CheckpointMeta;

/// The 8 bytes every checkpoint starts with.
pub const MAGIC: [u8; 8] = *b"SPATECK\0";

/// The newest format version this build writes and reads (it reads every version from 1).
///
/// * 1: the first format.
/// * 2: the same header layout; the payload (the solver's state) may end with fields that
///   version-1 payloads lack (the refinement ledger of particle splitting and merging). A
///   version-1 payload decodes as a version-2 one whose trailing optional fields are absent,
///   so version-1 files keep loading; a build that only knows version 1 refuses a version-2
///   file ("upgrade spate") instead of silently dropping state it cannot represent.
pub const FORMAT_VERSION: u32 = 2;

/// Magic + format version + header length: frozen for every format version.
pub(crate) const PREAMBLE_LEN: usize = 16;

/// Offset of the first variable-length field (solver version) in a version-1 header.
const FIXED_LEN: usize = 80;

/// Smallest valid version-1 header: fixed part, two empty strings, header CRC.
pub(crate) const MIN_HEADER_LEN: u32 = (FIXED_LEN + 2 + 2 + 4) as u32;

/// Largest header any version may have (frozen, so a damaged length never makes a reader
/// allocate much).
pub(crate) const MAX_HEADER_LEN: u32 = 1 << 20;

/// A parsed, CRC-verified header.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Header {
    pub format_version: u32,
    pub header_len: u32,
    pub codec: u16,
    pub meta: CheckpointMeta,
    pub payload_len: u64,
    pub payload_crc: u32,
}

fn string_len(what: &str, s: &str) -> Result<u16, CheckpointError> {
    u16::try_from(s.len()).map_err(|_| CheckpointError::InvalidMeta {
        reason: format!(
            "{what} is {} bytes long; at most {} bytes of UTF-8 are allowed",
            s.len(),
            u16::MAX
        ),
    })
}

/// Encodes a complete version-1 header (including its trailing CRC) for `meta`.
pub(crate) fn encode_header(
    meta: &CheckpointMeta,
    codec: u16,
    payload_len: u64,
    payload_crc: u32,
) -> Result<Vec<u8>, CheckpointError> {
    let sv_len = string_len("solver_version", &meta.solver_version)?;
    let tag_len = string_len("model_tag", &meta.model_tag)?;
    let total = FIXED_LEN + 2 + meta.solver_version.len() + 2 + meta.model_tag.len() + 4;
    let header_len = u32::try_from(total).unwrap_or(u32::MAX);
    let mut buf = Vec::with_capacity(total);
    buf.extend_from_slice(&MAGIC);
    buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    buf.extend_from_slice(&header_len.to_le_bytes());
    buf.extend_from_slice(&codec.to_le_bytes());
    buf.extend_from_slice(&0u16.to_le_bytes()); // reserved
    buf.extend_from_slice(&meta.scene_hash);
    buf.extend_from_slice(&meta.step.to_le_bytes());
    buf.extend_from_slice(&meta.time.to_bits().to_le_bytes());
    buf.extend_from_slice(&payload_len.to_le_bytes());
    buf.extend_from_slice(&payload_crc.to_le_bytes());
    debug_assert_eq!(buf.len(), FIXED_LEN);
    buf.extend_from_slice(&sv_len.to_le_bytes());
    buf.extend_from_slice(meta.solver_version.as_bytes());
    buf.extend_from_slice(&tag_len.to_le_bytes());
    buf.extend_from_slice(meta.model_tag.as_bytes());
    let crc = crc32fast::hash(&buf);
    buf.extend_from_slice(&crc.to_le_bytes());
    debug_assert_eq!(buf.len(), total);
    Ok(buf)
}

/// A little cursor over verified header bytes; every read is bounds-checked.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(n)?;
        let s = self.bytes.get(self.pos..end)?;
        self.pos = end;
        Some(s)
    }
    fn array<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.take(N).and_then(|s| s.try_into().ok())
    }
    fn u16(&mut self) -> Option<u16> {
        self.array().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Option<u32> {
        self.array().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> Option<u64> {
        self.array().map(u64::from_le_bytes)
    }
}

fn read_full<R: Read>(
    r: &mut R,
    buf: &mut [u8],
    path: &Path,
    action: &'static str,
) -> Result<(), CheckpointError> {
    r.read_exact(buf)
        .map_err(|e| CheckpointError::io(action, path, e))
}

/// Reads and validates the header at the start of `r` (a file of `file_len` bytes).
///
/// Order of checks: magic, length of the preamble, header length range, presence of the
/// whole header, header CRC, then format version (so a bit flip in the version field is
/// reported as damage, while a genuine newer file, whose CRC matches, is refused as newer),
/// then the fields and the codec.
pub(crate) fn read_header<R: Read>(
    path: &Path,
    r: &mut R,
    file_len: u64,
) -> Result<Header, CheckpointError> {
    let corrupt = |reason: String| CheckpointError::HeaderCorrupt {
        path: path.to_path_buf(),
        reason,
    };
    if file_len < PREAMBLE_LEN as u64 {
        // Short file: still say "not a checkpoint" when what is there is not the magic.
        let mut head = vec![0u8; usize::try_from(file_len).unwrap_or(0).min(MAGIC.len())];
        read_full(r, &mut head, path, "read checkpoint")?;
        if head[..] != MAGIC[..head.len()] {
            return Err(CheckpointError::BadMagic {
                path: path.to_path_buf(),
                found: head,
            });
        }
        return Err(CheckpointError::Truncated {
            path: path.to_path_buf(),
            what: "the preamble",
            expected: PREAMBLE_LEN as u64,
            actual: file_len,
        });
    }
    let mut pre = [0u8; PREAMBLE_LEN];
    read_full(r, &mut pre, path, "read checkpoint")?;
    if pre[..8] != MAGIC {
        return Err(CheckpointError::BadMagic {
            path: path.to_path_buf(),
            found: pre[..8].to_vec(),
        });
    }
    let mut c = Cursor {
        bytes: &pre,
        pos: 8,
    };
    let version = c.u32().unwrap_or(0);
    let header_len = c.u32().unwrap_or(0);
    if !(MIN_HEADER_LEN..=MAX_HEADER_LEN).contains(&header_len) {
        return Err(corrupt(format!(
            "header length {header_len} is outside the valid range {MIN_HEADER_LEN}..={MAX_HEADER_LEN}"
        )));
    }
    if file_len < u64::from(header_len) {
        return Err(CheckpointError::Truncated {
            path: path.to_path_buf(),
            what: "its header",
            expected: u64::from(header_len),
            actual: file_len,
        });
    }
    let hl = header_len as usize;
    let mut buf = vec![0u8; hl];
    buf[..PREAMBLE_LEN].copy_from_slice(&pre);
    read_full(r, &mut buf[PREAMBLE_LEN..], path, "read checkpoint header")?;
    let (body, crc_bytes) = buf.split_at(hl - 4);
    let stored = u32::from_le_bytes([crc_bytes[0], crc_bytes[1], crc_bytes[2], crc_bytes[3]]);
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(corrupt(format!(
            "header CRC-32 is {computed:08x} but the header records {stored:08x}"
        )));
    }
    if version == 0 {
        return Err(CheckpointError::UnsupportedFormat {
            path: path.to_path_buf(),
            found: version,
        });
    }
    if version > FORMAT_VERSION {
        return Err(CheckpointError::NewerFormat {
            path: path.to_path_buf(),
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    // Version 1 fields. The CRC matched, so a failure here means a writer bug, still
    // reported as damage rather than a panic.
    let mut c = Cursor {
        bytes: body,
        pos: PREAMBLE_LEN,
    };
    let short = || corrupt("header ends before its fields do".to_string());
    let codec = c.u16().ok_or_else(short)?;
    let _reserved = c.u16().ok_or_else(short)?;
    let scene_hash: [u8; 32] = c.array().ok_or_else(short)?;
    let step = c.u64().ok_or_else(short)?;
    let time = f64::from_bits(c.u64().ok_or_else(short)?);
    let payload_len = c.u64().ok_or_else(short)?;
    let payload_crc = c.u32().ok_or_else(short)?;
    let mut string = |what: &str| -> Result<String, CheckpointError> {
        let n = c.u16().ok_or_else(short)?;
        let bytes = c.take(usize::from(n)).ok_or_else(short)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| corrupt(format!("{what} is not UTF-8")))
    };
    let solver_version = string("solver_version")?;
    let model_tag = string("model_tag")?;
    // Bytes between here and the header CRC are reserved for fields appended by later
    // writers of the same format version; they are covered by the CRC and skipped.
    if !codec::is_known(codec) {
        return Err(CheckpointError::UnknownCodec {
            path: path.to_path_buf(),
            codec,
        });
    }
    Ok(Header {
        format_version: version,
        header_len,
        codec,
        meta: CheckpointMeta {
            solver_version,
            scene_hash,
            model_tag,
            step,
            time,
        },
        payload_len,
        payload_crc,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> CheckpointMeta {
        CheckpointMeta {
            solver_version: "0.1.0".into(),
            scene_hash: [7; 32],
            model_tag: "2d-av".into(),
            step: 42,
            time: 1.25,
        }
    }

    #[test]
    fn header_round_trips() {
        let bytes = encode_header(&meta(), codec::CODEC_ID, 10, 0xdead_beef).expect("encode");
        assert_eq!(bytes.len(), FIXED_LEN + 2 + 5 + 2 + 5 + 4);
        let h =
            read_header(Path::new("x"), &mut &bytes[..], bytes.len() as u64 + 10).expect("parse");
        assert_eq!(h.meta, meta());
        assert_eq!(h.payload_len, 10);
        assert_eq!(h.payload_crc, 0xdead_beef);
        assert_eq!(h.header_len as usize, bytes.len());
    }

    #[test]
    fn every_single_bit_flip_in_the_header_is_detected() {
        let bytes = encode_header(&meta(), codec::CODEC_ID, 0, 0).expect("encode");
        for i in 0..bytes.len() * 8 {
            let mut b = bytes.clone();
            b[i / 8] ^= 1 << (i % 8);
            let r = read_header(Path::new("x"), &mut &b[..], b.len() as u64);
            assert!(r.is_err(), "flip of bit {i} went unnoticed");
            let e = r.err().map(|e| e.is_damage());
            assert_eq!(e, Some(true), "flip of bit {i} not reported as damage");
        }
    }

    #[test]
    fn overlong_strings_are_refused() {
        let mut m = meta();
        m.model_tag = "x".repeat(70_000);
        let e = encode_header(&m, 1, 0, 0).expect_err("too long");
        assert!(e.to_string().contains("model_tag is 70000 bytes"), "{e}");
    }
}

//! TFRecord framing: `u64 length | u32 masked-crc32c(length) | payload | u32 masked-crc32c(payload)`,
//! all little-endian. Streaming: one record in memory at a time.
//!
//! Hand-written because the framing is twenty lines and the tfrecord crates pull in TensorFlow
//! bindings or async runtimes; the CRC itself comes from the `crc32c` crate.

use std::io::{self, Read, Write};

const MASK_DELTA: u32 = 0xa282_ead8;
/// Larger records are refused as corrupt rather than allocated: real scenarios are about 1 MB,
/// and prost can expand a crafted record about 50-fold in memory (an empty nested message costs
/// 2 bytes on the wire and ~100 in RAM), so this keeps one decode under a few GB.
pub const MAX_RECORD_BYTES: u64 = 64 << 20;
/// The payload buffer grows as bytes arrive, from at most this much: a header that claims a
/// large record in a short (truncated or crafted) file never allocates what is not there.
const INITIAL_PAYLOAD_BYTES: u64 = 1 << 20;

/// The CRC as TFRecord stores it: rotated and offset so that CRCs of CRCs stay well mixed.
pub fn masked_crc32c(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(MASK_DELTA)
}

/// What recoat reads, for errors about files that are neither.
pub const FORMATS_READ: &str = "recoat reads TFRecord files of WOMD Scenario protos (scenario/) \
    or of WOMD tf.Examples (tf_example/)";

/// A framing error, located by record index and the byte offset where that record starts. The
/// kind is part of the message, not a cause: after it comes the formats hint, last on the line.
#[derive(Debug, thiserror::Error)]
#[error("record {index} (byte offset {offset}): {kind}{}", formats_hint(*.index, .kind))]
pub struct RecordError {
    pub index: u64,
    pub offset: u64,
    pub kind: RecordErrorKind,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordErrorKind {
    #[error("truncated: the file ends inside the record's {0}")]
    Truncated(&'static str),
    #[error("length CRC mismatch (not a TFRecord file, or corrupt)")]
    LengthCrc,
    #[error("payload CRC mismatch (corrupt record)")]
    PayloadCrc,
    #[error("record length {0} is implausible (not a TFRecord file, or corrupt)")]
    Length(u64),
    #[error("read failed: {0}")]
    Io(io::Error),
}

/// The formats hint for a file whose first record is not TFRecord framing at all.
fn formats_hint(index: u64, kind: &RecordErrorKind) -> String {
    use RecordErrorKind::{Length, LengthCrc, Truncated};
    let not_a_tfrecord = matches!(kind, LengthCrc | Length(_) | Truncated("header"));
    if index == 0 && not_a_tfrecord {
        format!("; {FORMATS_READ}")
    } else {
        String::new()
    }
}

/// Reads records one by one. After a framing error (bad length CRC, truncation) it yields nothing
/// more; a payload CRC error skips just that record.
pub struct TfRecordReader<R> {
    inner: R,
    index: u64,
    offset: u64,
    failed: bool,
}

impl<R: Read> TfRecordReader<R> {
    pub fn new(inner: R) -> Self {
        Self {
            inner,
            index: 0,
            offset: 0,
            failed: false,
        }
    }

    /// Index of the next record.
    pub fn index(&self) -> u64 {
        self.index
    }

    /// Byte offset of the next record.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// A framing error: the stream cannot be resynchronised, so nothing more is read.
    fn error(&mut self, kind: RecordErrorKind) -> RecordError {
        self.failed = true;
        RecordError {
            index: self.index,
            offset: self.offset,
            kind,
        }
    }

    /// Fills `buf` completely; `Ok(false)` when the stream ended before the first byte.
    fn fill(
        &mut self,
        buf: &mut [u8],
        what: &'static str,
        eof_ok: bool,
    ) -> Result<bool, RecordError> {
        let mut filled = 0;
        while filled < buf.len() {
            match self.inner.read(&mut buf[filled..]) {
                Ok(0) if filled == 0 && eof_ok => return Ok(false),
                Ok(0) => return Err(self.error(RecordErrorKind::Truncated(what))),
                Ok(n) => filled += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.error(RecordErrorKind::Io(e))),
            }
        }
        Ok(true)
    }

    /// Reads the next record's payload into `payload` (replacing what it held, reusing its
    /// memory): `Ok(false)` at the end of the stream. Errors are those of the iterator, and
    /// after a framing error it reads nothing more.
    pub fn read_into(&mut self, payload: &mut Vec<u8>) -> Result<bool, RecordError> {
        payload.clear();
        if self.failed {
            return Ok(false);
        }
        let mut header = [0u8; 12];
        if !self.fill(&mut header, "header", true)? {
            return Ok(false);
        }
        let len_bytes: [u8; 8] = header[..8].try_into().expect("8 bytes");
        let len_crc = u32::from_le_bytes(header[8..].try_into().expect("4 bytes"));
        if masked_crc32c(&len_bytes) != len_crc {
            return Err(self.error(RecordErrorKind::LengthCrc));
        }
        let len = u64::from_le_bytes(len_bytes);
        if len > MAX_RECORD_BYTES {
            return Err(self.error(RecordErrorKind::Length(len)));
        }
        payload.reserve(len.min(INITIAL_PAYLOAD_BYTES) as usize);
        match (&mut self.inner).take(len).read_to_end(payload) {
            Ok(_) if payload.len() as u64 == len => {}
            Ok(_) => return Err(self.error(RecordErrorKind::Truncated("payload"))),
            Err(e) => return Err(self.error(RecordErrorKind::Io(e))),
        }
        let mut footer = [0u8; 4];
        self.fill(&mut footer, "payload CRC", false)?;
        let error = (masked_crc32c(payload) != u32::from_le_bytes(footer)).then(|| RecordError {
            index: self.index,
            offset: self.offset,
            kind: RecordErrorKind::PayloadCrc,
        });
        self.index += 1;
        self.offset += 16 + len;
        // The length was intact, so a corrupt payload leaves the framing in step: the caller may
        // skip this record and read on.
        match error {
            Some(e) => Err(e),
            None => Ok(true),
        }
    }
}

impl<R: Read> Iterator for TfRecordReader<R> {
    type Item = Result<Vec<u8>, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut payload = Vec::new();
        match self.read_into(&mut payload) {
            Ok(true) => Some(Ok(payload)),
            Ok(false) => None,
            Err(e) => Some(Err(e)),
        }
    }
}

/// Writes records with both CRCs.
pub struct TfRecordWriter<W> {
    inner: W,
}

impl<W: Write> TfRecordWriter<W> {
    pub fn new(inner: W) -> Self {
        Self { inner }
    }

    pub fn write_record(&mut self, payload: &[u8]) -> io::Result<()> {
        let len = (payload.len() as u64).to_le_bytes();
        self.inner.write_all(&len)?;
        self.inner.write_all(&masked_crc32c(&len).to_le_bytes())?;
        self.inner.write_all(payload)?;
        self.inner.write_all(&masked_crc32c(payload).to_le_bytes())
    }

    pub fn into_inner(self) -> W {
        self.inner
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode(records: &[&[u8]]) -> Vec<u8> {
        let mut writer = TfRecordWriter::new(Vec::new());
        for r in records {
            writer.write_record(r).unwrap();
        }
        writer.into_inner()
    }

    #[test]
    fn round_trip() {
        let bytes = encode(&[b"first", b"", b"third record"]);
        let read: Vec<Vec<u8>> = TfRecordReader::new(&bytes[..])
            .map(Result::unwrap)
            .collect();
        assert_eq!(
            read,
            vec![b"first".to_vec(), vec![], b"third record".to_vec()]
        );
    }

    #[test]
    fn crc_is_the_castagnoli_check_value_masked() {
        // crc32c("123456789") = 0xE3069283, the standard check value.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(
            masked_crc32c(b"123456789"),
            0xE306_9283u32.rotate_right(15).wrapping_add(0xa282_ead8)
        );
    }

    #[test]
    fn flipped_payload_bit_is_caught() {
        let mut bytes = encode(&[b"abc", b"defgh"]);
        let second_payload = 16 + 3 + 12;
        bytes[second_payload + 2] ^= 0x10;
        let mut reader = TfRecordReader::new(&bytes[..]);
        assert_eq!(reader.next().unwrap().unwrap(), b"abc");
        let err = reader.next().unwrap().unwrap_err();
        assert_eq!((err.index, err.offset), (1, 19));
        assert!(matches!(err.kind, RecordErrorKind::PayloadCrc));
        assert!(reader.next().is_none());
    }

    #[test]
    fn corrupt_payload_is_skipped_and_reading_goes_on() {
        let mut bytes = encode(&[b"abc", b"defgh", b"ij"]);
        bytes[16 + 3 + 12] ^= 0x01;
        let results: Vec<_> = TfRecordReader::new(&bytes[..]).collect();
        assert_eq!(results.len(), 3);
        assert!(matches!(
            results[1].as_ref().unwrap_err().kind,
            RecordErrorKind::PayloadCrc
        ));
        assert_eq!(results[2].as_ref().unwrap(), b"ij");
    }

    #[test]
    fn flipped_length_bit_is_caught() {
        let mut bytes = encode(&[b"abc"]);
        bytes[0] ^= 1;
        let err = TfRecordReader::new(&bytes[..]).next().unwrap().unwrap_err();
        assert!(matches!(err.kind, RecordErrorKind::LengthCrc));
    }

    #[test]
    fn truncated_file_yields_whole_records_then_error() {
        let bytes = encode(&[b"one", b"two", b"three"]);
        let cut = &bytes[..bytes.len() - 3];
        let results: Vec<_> = TfRecordReader::new(cut).collect();
        assert_eq!(results.len(), 3);
        assert_eq!(results[1].as_ref().unwrap(), b"two");
        let err = results[2].as_ref().unwrap_err();
        assert_eq!(err.index, 2);
        assert_eq!(err.offset, 2 * 16 + 6);
        assert!(err.to_string().contains("truncated"), "{err}");
    }

    /// A length field with a valid CRC claiming `len` bytes, followed by `body`.
    fn claimed(len: u64, body: &[u8]) -> Vec<u8> {
        let mut bytes = len.to_le_bytes().to_vec();
        bytes.extend_from_slice(&masked_crc32c(&len.to_le_bytes()).to_le_bytes());
        bytes.extend_from_slice(body);
        bytes
    }

    #[test]
    fn oversized_length_is_refused_before_allocating() {
        for len in [MAX_RECORD_BYTES + 1, 1 << 30, u64::MAX] {
            let err = TfRecordReader::new(&claimed(len, b"xy")[..])
                .next()
                .unwrap()
                .unwrap_err();
            assert!(
                matches!(err.kind, RecordErrorKind::Length(l) if l == len),
                "{err}"
            );
        }
    }

    #[test]
    fn large_claim_in_a_short_file_is_truncated_not_allocated() {
        let err = TfRecordReader::new(&claimed(MAX_RECORD_BYTES, b"only a few bytes")[..])
            .next()
            .unwrap()
            .unwrap_err();
        assert!(
            matches!(err.kind, RecordErrorKind::Truncated("payload")),
            "{err}"
        );
    }

    #[test]
    fn empty_input_has_no_records() {
        assert_eq!(TfRecordReader::new(&[][..]).count(), 0);
    }
}

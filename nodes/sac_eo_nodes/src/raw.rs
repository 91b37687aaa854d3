//! Raw CDR endpoints: samples travel as their serialized bytes, decoded (if at all) by the
//! caller with a message definition. This is how `topic echo` shows any type and how
//! `bag_replay` republishes a bag's messages without knowing their types at compile time.

use std::cell::Cell;
use std::convert::Infallible;
use std::time::Duration;

use futures::{Stream, StreamExt};
use ros2_client::dds::rustdds;
use rustdds::no_key::{self, Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::{
    bytes::Bytes, DataWriterStatus, RepresentationIdentifier, StatusEvented, Timestamp,
    TopicDescription,
};

/// The 4-byte encapsulation header rosbag2 and DDS put before a CDR body.
const LITTLE_ENDIAN_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
const BIG_ENDIAN_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

#[derive(Debug, thiserror::Error)]
pub enum RawCdrError {
    #[error("serialized message of {len} bytes is shorter than its 4-byte encapsulation header")]
    TooShort { len: usize },
    #[error("unsupported encapsulation {kind:02x?}: only plain CDR (00 00 or 00 01) is supported")]
    UnsupportedEncapsulation { kind: [u8; 2] },
    #[error("big-endian CDR cannot be published: RustDDS writers emit little-endian CDR only")]
    BigEndianWrite,
    #[error("cannot publish on {topic}: {reason}")]
    Write { topic: String, reason: String },
    #[error("cannot read from {topic}: {reason}")]
    Read { topic: String, reason: String },
    #[error("cannot serialize a message as CDR: {reason}")]
    Serialize { reason: String },
}

/// One serialized sample: the CDR body (alignment counts from its first byte) and its byte order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr {
    pub big_endian: bool,
    pub body: Vec<u8>,
}

impl RawCdr {
    pub fn little_endian(body: Vec<u8>) -> Self {
        Self {
            big_endian: false,
            body,
        }
    }

    /// Serializes a serde message as little-endian CDR, as ROS 2 publishers send it.
    pub fn serialize<M: serde::Serialize>(message: &M) -> Result<Self, RawCdrError> {
        rustdds::cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message)
            .map(Self::little_endian)
            .map_err(|error| RawCdrError::Serialize {
                reason: error.to_string(),
            })
    }

    /// Splits serialized bytes as rosbag2 stores them (header + body).
    pub fn from_serialized(bytes: &[u8]) -> Result<Self, RawCdrError> {
        let (header, body) = bytes
            .split_first_chunk::<4>()
            .ok_or(RawCdrError::TooShort { len: bytes.len() })?;
        let big_endian = match [header[0], header[1]] {
            [0x00, 0x01] => false,
            [0x00, 0x00] => true,
            kind => return Err(RawCdrError::UnsupportedEncapsulation { kind }),
        };
        Ok(Self {
            big_endian,
            body: body.to_vec(),
        })
    }

    /// Header + body, as rosbag2 stores a message and as dynamic decoders take it.
    pub fn to_serialized(&self) -> Vec<u8> {
        let header = if self.big_endian {
            BIG_ENDIAN_HEADER
        } else {
            LITTLE_ENDIAN_HEADER
        };
        let mut bytes = Vec::with_capacity(4 + self.body.len());
        bytes.extend_from_slice(&header);
        bytes.extend_from_slice(&self.body);
        bytes
    }
}

/// Connects [`RawCdr`] to RustDDS readers and writers without any serde step.
pub struct RawCdrAdapter;

#[derive(Clone)]
pub struct RawCdrDecoder;

impl<'de> Decode<'de, RawCdr> for RawCdrDecoder {
    type Error = Infallible;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, Infallible> {
        Ok(RawCdr {
            big_endian: encoding == RepresentationIdentifier::CDR_BE,
            body: input_bytes.to_vec(),
        })
    }
}

impl DeserializerAdapter<RawCdr> for RawCdrAdapter {
    type Error = Infallible;
    type Decoded = RawCdr;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }

    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl DefaultDecoder<RawCdr> for RawCdrAdapter {
    type Decoder = RawCdrDecoder;
    const DECODER: RawCdrDecoder = RawCdrDecoder;
}

impl SerializerAdapter<RawCdr> for RawCdrAdapter {
    type Error = RawCdrError;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &RawCdr) -> Result<Bytes, RawCdrError> {
        if value.big_endian {
            return Err(RawCdrError::BigEndianWrite);
        }
        Ok(Bytes::copy_from_slice(&value.body))
    }
}

/// A reader of undecoded samples.
pub struct RawReader {
    reader: no_key::SimpleDataReader<RawCdr, RawCdrAdapter>,
}

impl RawReader {
    pub(crate) fn new(reader: no_key::SimpleDataReader<RawCdr, RawCdrAdapter>) -> Self {
        Self { reader }
    }

    fn topic_name(&self) -> String {
        // The reader does not expose its topic; the GUID still names it in an error.
        format!("reader {:?}", self.reader.guid())
    }

    /// The next sample if one is waiting.
    pub fn take(&self) -> Result<Option<RawCdr>, RawCdrError> {
        self.reader.drain_read_notifications();
        self.reader
            .try_take_one()
            .map(|sample| sample.map(no_key::DeserializedCacheChange::into_value))
            .map_err(|error| RawCdrError::Read {
                topic: self.topic_name(),
                reason: error.to_string(),
            })
    }

    /// The next sample if one is waiting, with the time it was received.
    pub fn take_received(&self) -> Result<Option<(RawCdr, Timestamp)>, RawCdrError> {
        self.reader.drain_read_notifications();
        self.reader
            .try_take_one()
            .map(|sample| sample.map(|change| (change.sample, change.receive_instant)))
            .map_err(|error| RawCdrError::Read {
                topic: self.topic_name(),
                reason: error.to_string(),
            })
    }

    /// Samples as they arrive.
    pub fn stream(&self) -> impl Stream<Item = Result<RawCdr, RawCdrError>> + '_ {
        self.reader.as_async_stream().map(move |result| {
            result
                .map(no_key::DeserializedCacheChange::into_value)
                .map_err(|error| RawCdrError::Read {
                    topic: "raw reader".to_owned(),
                    reason: error.to_string(),
                })
        })
    }
}

/// A writer of already-serialized samples.
pub struct RawWriter {
    writer: no_key::DataWriter<RawCdr, RawCdrAdapter>,
    matched_readers: Cell<usize>,
}

impl RawWriter {
    pub(crate) fn new(writer: no_key::DataWriter<RawCdr, RawCdrAdapter>) -> Self {
        Self {
            writer,
            matched_readers: Cell::new(0),
        }
    }

    pub fn topic_name(&self) -> String {
        self.writer.topic().name()
    }

    /// Publishes one sample stamped with the current time.
    pub fn write(&self, sample: RawCdr) -> Result<(), RawCdrError> {
        self.writer
            .write(sample, Some(Timestamp::now()))
            .map_err(|error| RawCdrError::Write {
                topic: self.topic_name(),
                reason: error.to_string(),
            })
    }

    /// How many readers this writer is matched with now.
    pub fn matched_readers(&self) -> usize {
        // Each match event carries the current count, so the latest one is the state.
        while let Some(status) = self.writer.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { current, .. } = status {
                self.matched_readers
                    .set(usize::try_from(current.count()).unwrap_or(0));
            }
        }
        self.matched_readers.get()
    }

    /// Waits until every matched reliable reader acknowledged what was written, at most `max_wait`.
    pub fn wait_for_acknowledgments(&self, max_wait: Duration) -> Result<bool, RawCdrError> {
        self.writer
            .wait_for_acknowledgments(max_wait)
            .map_err(|error| RawCdrError::Write {
                topic: self.topic_name(),
                reason: error.to_string(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serialized_bytes_split_into_header_and_body() {
        let sample = RawCdr::from_serialized(&[0, 1, 0, 0, 7, 8]).unwrap();
        assert_eq!(sample, RawCdr::little_endian(vec![7, 8]));
        assert_eq!(sample.to_serialized(), vec![0, 1, 0, 0, 7, 8]);
        let big = RawCdr::from_serialized(&[0, 0, 0, 0, 1]).unwrap();
        assert!(big.big_endian);
        assert_eq!(big.to_serialized(), vec![0, 0, 0, 0, 1]);
    }

    #[test]
    fn malformed_serialized_bytes_are_rejected() {
        let error = RawCdr::from_serialized(&[0, 1]).unwrap_err();
        assert!(error.to_string().contains("2 bytes"), "{error}");
        let error = RawCdr::from_serialized(&[0, 0x11, 0, 0, 1]).unwrap_err();
        assert!(error.to_string().contains("00, 11"), "{error}");
        assert!(matches!(
            RawCdrAdapter::to_bytes(&RawCdr {
                big_endian: true,
                body: vec![]
            }),
            Err(RawCdrError::BigEndianWrite)
        ));
    }
}

//! One message read from a recording: [`MessageView`], borrowed from the reader's
//! decompressed chunk (reading without a copy), and [`LoggedMessage`], its owned form.

use std::path::Path;
use std::sync::Arc;

use crate::msg::{self, RosMessage};
use crate::{LogError, MESSAGE_ENCODING};

/// One message read from a recording, owning its payload.
#[derive(Debug, Clone)]
pub struct LoggedMessage {
    pub channel: Arc<mcap::Channel<'static>>,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub data: Vec<u8>,
    /// The file (part) it was read from.
    pub path: Arc<Path>,
}

impl LoggedMessage {
    /// The message as a view, for code that takes either form.
    pub fn view(&self) -> MessageView<'_> {
        MessageView {
            channel: &self.channel,
            path: &self.path,
            sequence: self.sequence,
            log_time_ns: self.log_time_ns,
            publish_time_ns: self.publish_time_ns,
            data: &self.data,
        }
    }

    pub fn topic(&self) -> &str {
        &self.channel.topic
    }

    /// The schema name (`pkg/msg/Type`), if the channel has a schema.
    pub fn schema_name(&self) -> Option<&str> {
        self.view().schema_name()
    }

    /// Decodes the message as `T`, checking first that its channel says it is one.
    pub fn decode<T: RosMessage>(&self) -> Result<T, LogError> {
        self.view().decode()
    }
}

/// One message read from a recording, borrowed from the reader: valid until the cursor that
/// gave it moves on. Neither allocates nor counts references.
#[derive(Debug, Clone, Copy)]
pub struct MessageView<'a> {
    channel: &'a Arc<mcap::Channel<'static>>,
    path: &'a Arc<Path>,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub data: &'a [u8],
}

impl<'a> MessageView<'a> {
    pub(super) fn new(
        channel: &'a Arc<mcap::Channel<'static>>,
        path: &'a Arc<Path>,
        header: &mcap::records::MessageHeader,
        data: &'a [u8],
    ) -> Self {
        Self {
            channel,
            path,
            sequence: header.sequence,
            log_time_ns: header.log_time,
            publish_time_ns: header.publish_time,
            data,
        }
    }

    pub fn channel(&self) -> &'a mcap::Channel<'static> {
        self.channel
    }

    pub fn topic(&self) -> &'a str {
        &self.channel.topic
    }

    /// The schema name (`pkg/msg/Type`), if the channel has a schema.
    pub fn schema_name(&self) -> Option<&'a str> {
        self.channel.schema.as_ref().map(|s| s.name.as_str())
    }

    /// The file (part) it was read from.
    pub fn path(&self) -> &'a Path {
        self.path
    }

    /// Decodes the message as `T`, checking first that its channel says it is one.
    pub fn decode<T: RosMessage>(&self) -> Result<T, LogError> {
        let found = self.schema_name().unwrap_or("");
        if found != T::TYPE_NAME || self.channel.message_encoding != MESSAGE_ENCODING {
            return Err(self.mismatch(
                T::TYPE_NAME,
                format!("{found} ({})", self.channel.message_encoding),
            ));
        }
        msg::decode(self.data).map_err(|source| self.undecodable(source))
    }

    /// Decodes the fields the message begins with as `T` (a `std_msgs/Header`, say),
    /// whatever its type, reading nothing after them; checks only that it is CDR.
    pub fn decode_leading<T: RosMessage>(&self) -> Result<T, LogError> {
        if self.channel.message_encoding != MESSAGE_ENCODING {
            return Err(self.mismatch(
                T::TYPE_NAME,
                format!("{} encoding", self.channel.message_encoding),
            ));
        }
        msg::decode_leading(self.data, T::TYPE_NAME).map_err(|source| self.undecodable(source))
    }

    fn mismatch(&self, expected: &'static str, found: String) -> LogError {
        LogError::SchemaMismatch {
            path: self.path.to_path_buf(),
            topic: self.topic().to_owned(),
            log_time_ns: self.log_time_ns,
            expected,
            found,
        }
    }

    fn undecodable(&self, source: msg::CdrError) -> LogError {
        LogError::Decode {
            path: self.path.to_path_buf(),
            topic: self.topic().to_owned(),
            log_time_ns: self.log_time_ns,
            source,
        }
    }

    /// The owned form (copies the payload).
    pub fn to_logged(&self) -> LoggedMessage {
        LoggedMessage {
            channel: Arc::clone(self.channel),
            sequence: self.sequence,
            log_time_ns: self.log_time_ns,
            publish_time_ns: self.publish_time_ns,
            data: self.data.to_vec(),
            path: Arc::clone(self.path),
        }
    }
}

//! What each chunk compression costs and saves on the messages of one channel: the messages
//! of a file written again by [`LogWriter`] alone into a file of their own with each
//! compression, timed, and the files' sizes.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use scanrig_log::{
    ChunkCompression, Filter, LogReader, LogWriter, LoggedMessage, MessageTimes, WriterOptions,
};

/// The compressions compared, in the order printed.
pub const CHOICES: [(&str, ChunkCompression); 4] = [
    ("none", ChunkCompression::None),
    ("lz4", ChunkCompression::Lz4),
    ("zstd1", ChunkCompression::Zstd(1)),
    ("zstd3", ChunkCompression::Zstd(3)),
];

/// One channel written with one compression.
pub struct Written {
    pub bytes: u64,
    pub time: Duration,
}

/// Every channel of `file`: its messages' bytes and, per [`CHOICES`], the file written.
pub fn per_channel(file: &Path, scratch: &Path) -> BTreeMap<String, (u64, Vec<Written>)> {
    let reader = LogReader::open(&[file]).expect("readable");
    let mut topics: BTreeMap<String, Vec<LoggedMessage>> = BTreeMap::new();
    for message in reader.messages(&Filter::default()) {
        let message = message.expect("intact");
        topics
            .entry(message.topic().to_owned())
            .or_default()
            .push(message);
    }
    topics
        .into_iter()
        .map(|(topic, messages)| {
            let payload: u64 = messages.iter().map(|m| m.data.len() as u64).sum();
            let written = CHOICES
                .iter()
                .map(|&(name, compression)| {
                    let path = scratch.join(format!("{}.{name}.mcap", topic.replace('/', "_")));
                    let time = super::best_of::best_of(3, || {
                        let _ = std::fs::remove_file(&path);
                        write(&path, compression, &messages);
                    });
                    let bytes = std::fs::metadata(&path).expect("written").len();
                    std::fs::remove_file(&path).expect("removed");
                    Written { bytes, time }
                })
                .collect();
            (topic, (payload, written))
        })
        .collect()
}

fn write(path: &Path, compression: ChunkCompression, messages: &[LoggedMessage]) {
    let writer = LogWriter::create(
        path,
        WriterOptions {
            compression,
            ..WriterOptions::default()
        },
    )
    .expect("created");
    let Some(first) = messages.first() else {
        return;
    };
    let schema = first.channel.schema.as_ref().expect("a schema");
    let channel = writer
        .add_raw_channel(
            &first.channel.topic,
            Some((&schema.name, &schema.encoding, &schema.data)),
            &first.channel.message_encoding,
            BTreeMap::new(),
        )
        .expect("channel");
    for m in messages {
        let times = MessageTimes {
            log_time_ns: m.log_time_ns,
            publish_time_ns: m.publish_time_ns,
        };
        writer
            .write_raw(channel, None, times, &m.data)
            .expect("written");
    }
    writer.finish().expect("finished");
}

//! Reading a file without a usable summary (a recording cut short, or one written without
//! chunk indexes): every record walked with [`crate::walk`], the wanted messages sorted by
//! log time in memory, and any damage reported after the messages before it.

use std::collections::{HashMap, VecDeque};
use std::path::Path;
use std::sync::Arc;

use mcap::records::Record;

use super::{Filter, LoggedMessage};
use crate::LogError;
use crate::walk::{Walked, Walker};

/// The wanted messages of `file` in log-time order, then its damage, each as an error.
pub(super) fn messages(
    path: &Arc<Path>,
    file: &[u8],
    filter: &Filter,
) -> VecDeque<Result<LoggedMessage, LogError>> {
    let Ok(walker) = Walker::new(file) else {
        return VecDeque::new();
    };
    let mut schemas: HashMap<u16, Arc<mcap::Schema<'static>>> = HashMap::new();
    let mut channels: HashMap<u16, Arc<mcap::Channel<'static>>> = HashMap::new();
    let mut messages = Vec::new();
    let mut damage = Vec::new();
    for walked in walker {
        let record = match walked {
            Walked::Record { record, .. } => record,
            Walked::Damage(d) => {
                damage.push(Err(LogError::Damaged {
                    path: path.to_path_buf(),
                    damage: d,
                }));
                continue;
            }
        };
        match record {
            Record::Schema { header, data } => {
                schemas.entry(header.id).or_insert_with(|| {
                    Arc::new(mcap::Schema {
                        id: header.id,
                        name: header.name,
                        encoding: header.encoding,
                        data,
                    })
                });
            }
            Record::Channel(c) => {
                let schema = schemas.get(&c.schema_id).cloned();
                channels.entry(c.id).or_insert_with(|| {
                    Arc::new(mcap::Channel {
                        id: c.id,
                        topic: c.topic,
                        schema,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                    })
                });
            }
            Record::Message { header, data } => {
                let Some(channel) = channels.get(&header.channel_id) else {
                    continue;
                };
                if filter.wants(&channel.topic, header.log_time) {
                    messages.push(LoggedMessage {
                        channel: Arc::clone(channel),
                        sequence: header.sequence,
                        log_time_ns: header.log_time,
                        publish_time_ns: header.publish_time,
                        data: data.into_owned(),
                        path: Arc::clone(path),
                    });
                }
            }
            _ => {}
        }
    }
    messages.sort_by_key(|m| m.log_time_ns);
    messages.into_iter().map(Ok).chain(damage).collect()
}

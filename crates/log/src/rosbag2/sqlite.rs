//! rosbag2's `sqlite3` storage: a `.db3` file with a `topics` table (id, name, type,
//! serialization format) and a `messages` table (topic id, receive time in ns, CDR bytes).
//!
//! Messages are read in pages ordered by `(timestamp, id)`, each page starting after the last
//! row of the one before, so a bag far larger than memory is read in bounded memory and the
//! order is total even among equal timestamps.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use rusqlite::{Connection, OpenFlags};

use crate::reader::{Filter, LoggedMessage};
use crate::{LogError, SCHEMA_ENCODING, msg};

/// Rows per page: large enough that a query's overhead vanishes, small enough that a page of
/// camera images stays a few hundred MB at most.
const PAGE_ROWS: usize = 256;

/// One opened `.db3` storage file.
pub struct Db3 {
    path: Arc<Path>,
    connection: Connection,
    /// Channels by topic id, as an MCAP file would declare them.
    channels: HashMap<i64, Arc<mcap::Channel<'static>>>,
}

impl std::fmt::Debug for Db3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Db3").field("path", &self.path).finish()
    }
}

impl Db3 {
    /// Opens `path` read-only and reads its topics.
    pub fn open(path: &Path) -> Result<Self, LogError> {
        let sqlite = |source| LogError::Sqlite {
            path: path.to_path_buf(),
            source,
        };
        let connection = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(sqlite)?;
        let mut channels = HashMap::new();
        {
            let mut statement = connection
                .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
                .map_err(sqlite)?;
            let rows = statement
                .query_map([], |row| {
                    Ok((
                        row.get::<_, i64>(0)?,
                        row.get::<_, String>(1)?,
                        row.get::<_, String>(2)?,
                        row.get::<_, String>(3)?,
                    ))
                })
                .map_err(sqlite)?;
            for row in rows {
                let (id, topic, type_name, encoding) = row.map_err(sqlite)?;
                let channel_id = u16::try_from(id).map_err(|_| LogError::BadBag {
                    path: path.to_path_buf(),
                    reason: format!("topic {topic} has id {id}, beyond the 65535 MCAP allows"),
                })?;
                channels.insert(
                    id,
                    Arc::new(channel(channel_id, topic, type_name, encoding)),
                );
            }
        }
        Ok(Self {
            path: Arc::from(path),
            connection,
            channels,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The topics, as MCAP channels.
    pub fn channels(&self) -> impl Iterator<Item = &mcap::Channel<'static>> {
        self.channels.values().map(|c| &**c)
    }

    /// The messages `filter` selects, page by page in `(timestamp, id)` order.
    pub(crate) fn pages(&self, filter: &Filter) -> Pages<'_> {
        let topic_ids: Vec<String> = self
            .channels
            .iter()
            .filter(|(_, c)| filter.wants_topic(&c.topic))
            .map(|(id, _)| id.to_string())
            .collect();
        let to_i64 = |t: u64| i64::try_from(t).unwrap_or(i64::MAX);
        Pages {
            db: self,
            sql: format!(
                "SELECT id, topic_id, timestamp, data FROM messages \
                 WHERE topic_id IN ({}) AND timestamp >= ?3 AND timestamp < ?4 \
                 AND (timestamp > ?1 OR (timestamp = ?1 AND id > ?2)) \
                 ORDER BY timestamp, id LIMIT {PAGE_ROWS}",
                topic_ids.join(",")
            ),
            start: filter.start_ns.map_or(i64::MIN, to_i64),
            end: filter.end_ns.map_or(i64::MAX, to_i64),
            after: (i64::MIN, i64::MIN),
            done: topic_ids.is_empty(),
            filter: filter.clone(),
        }
    }
}

/// A channel for a rosbag2 topic. The schema carries scanrig's definition of the type where it
/// has one (a `.db3` holds only type names), so decoding checks the type like any channel.
fn channel(id: u16, topic: String, type_name: String, encoding: String) -> mcap::Channel<'static> {
    let data = msg::definition(&type_name).unwrap_or_default().into_bytes();
    mcap::Channel {
        id,
        topic,
        schema: Some(Arc::new(mcap::Schema {
            id,
            name: type_name,
            encoding: SCHEMA_ENCODING.to_owned(),
            data: data.into(),
        })),
        message_encoding: encoding,
        metadata: Default::default(),
    }
}

/// Pages of a `.db3`'s messages; see [`Db3::pages`].
pub(crate) struct Pages<'a> {
    db: &'a Db3,
    sql: String,
    start: i64,
    end: i64,
    /// `(timestamp, id)` of the last row read.
    after: (i64, i64),
    done: bool,
    /// The query's filter, for its picks (which the SQL leaves to the rows read).
    filter: Filter,
}

impl Pages<'_> {
    /// The next page (empty at the end); an error ends the pages.
    pub(crate) fn next_page(&mut self) -> Vec<Result<LoggedMessage, LogError>> {
        while !self.done {
            match self.read_page() {
                Ok(page) => {
                    self.done = page.len() < PAGE_ROWS;
                    let picked: Vec<_> = page
                        .into_iter()
                        .filter(|m| self.filter.picked(&m.channel.topic, m.log_time_ns))
                        .map(Ok)
                        .collect();
                    // An empty page would end the reading.
                    if !picked.is_empty() {
                        return picked;
                    }
                }
                Err(e) => {
                    self.done = true;
                    return vec![Err(e)];
                }
            }
        }
        Vec::new()
    }

    fn read_page(&mut self) -> Result<Vec<LoggedMessage>, LogError> {
        let path = &self.db.path;
        let sqlite = |source| LogError::Sqlite {
            path: path.to_path_buf(),
            source,
        };
        let mut statement = self.db.connection.prepare(&self.sql).map_err(sqlite)?;
        let mut rows = statement
            .query((self.after.0, self.after.1, self.start, self.end))
            .map_err(sqlite)?;
        let mut page = Vec::with_capacity(PAGE_ROWS);
        while let Some(row) = rows.next().map_err(sqlite)? {
            let id: i64 = row.get(0).map_err(sqlite)?;
            let topic_id: i64 = row.get(1).map_err(sqlite)?;
            let timestamp: i64 = row.get(2).map_err(sqlite)?;
            let data = row
                .get_ref(3)
                .and_then(|v| Ok(v.as_blob()?))
                .map_err(sqlite)?;
            self.after = (timestamp, id);
            let bad_row = |reason: String| LogError::BadBag {
                path: path.to_path_buf(),
                reason: format!("message row {id}: {reason}"),
            };
            let channel = self.db.channels.get(&topic_id).ok_or_else(|| {
                bad_row(format!("topic id {topic_id} is not in the topics table"))
            })?;
            let log_time_ns = u64::try_from(timestamp)
                .map_err(|_| bad_row(format!("timestamp {timestamp} is negative")))?;
            page.push(LoggedMessage {
                channel: Arc::clone(channel),
                sequence: 0,
                log_time_ns,
                publish_time_ns: log_time_ns,
                data: data.to_vec(),
                path: Arc::clone(path),
            });
        }
        Ok(page)
    }
}

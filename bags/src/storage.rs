//! What a storage file yields: channels (topics), message entries, and the bytes they point into.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::BagError;

pub(crate) enum Buffer {
    Mapped(memmap2::Mmap),
    Owned(Vec<u8>),
}

impl Buffer {
    pub(crate) fn bytes(&self) -> &[u8] {
        match self {
            Self::Mapped(m) => m,
            Self::Owned(v) => v,
        }
    }
}

/// One topic as a storage file describes it.
#[derive(Clone, Debug, Default)]
pub(crate) struct ChannelInfo {
    pub topic: String,
    pub type_name: String,
    pub message_encoding: String,
    pub qos_text: String,
    pub type_description_hash: String,
    pub definition_encoding: String,
    pub definition: Option<String>,
}

/// Where one message's bytes are.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Entry {
    pub log_time: u64,
    pub publish_time: u64,
    /// The storage channel id; once absorbed into a `Bag`, the topic index.
    pub topic: u16,
    pub buffer: u32,
    pub start: u64,
    pub len: u32,
}

#[derive(Default)]
pub(crate) struct StorageContents {
    pub buffers: Vec<Buffer>,
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub entries: Vec<Entry>,
    /// Damage found while reading with `keep_prefix` (everything readable is still returned).
    pub damage: Vec<BagError>,
}

fn sqlite_error(path: &Path, e: rusqlite::Error) -> BagError {
    BagError::Sqlite {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Read a rosbag2 sqlite3 file: topics, message definitions where the table exists, messages.
pub(crate) fn read_sqlite(path: &Path) -> Result<StorageContents, BagError> {
    let err = |e| sqlite_error(path, e);
    let db =
        rusqlite::Connection::open_with_flags(path, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
            .map_err(err)?;
    let table_exists = |name: &str| -> Result<bool, BagError> {
        db.query_row(
            "SELECT count(*) FROM sqlite_master WHERE type='table' AND name=?1",
            [name],
            |r| r.get::<_, i64>(0),
        )
        .map(|n| n > 0)
        .map_err(err)
    };
    if !table_exists("topics")? || !table_exists("messages")? {
        return Err(BagError::Sqlite {
            path: path.to_path_buf(),
            reason: "no `topics` and `messages` tables: not a rosbag2 sqlite3 file".to_string(),
        });
    }
    let mut definitions: BTreeMap<String, (String, String)> = BTreeMap::new();
    if table_exists("message_definitions")? {
        let mut stmt = db
            .prepare(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions",
            )
            .map_err(err)?;
        let rows = stmt
            .query_map([], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                ))
            })
            .map_err(err)?;
        for row in rows {
            let (ty, encoding, text) = row.map_err(err)?;
            definitions.insert(ty, (encoding, text));
        }
    }
    let columns: Vec<String> = {
        let mut stmt = db.prepare("PRAGMA table_info(topics)").map_err(err)?;
        let names = stmt.query_map([], |r| r.get::<_, String>(1)).map_err(err)?;
        names.collect::<Result<_, _>>().map_err(err)?
    };
    let optional = |name: &str| {
        if columns.iter().any(|c| c == name) {
            name.to_string()
        } else {
            "''".to_string()
        }
    };
    let query = format!(
        "SELECT id, name, type, serialization_format, {}, {} FROM topics",
        optional("offered_qos_profiles"),
        optional("type_description_hash")
    );
    let mut contents = StorageContents::default();
    {
        let mut stmt = db.prepare(&query).map_err(err)?;
        let rows = stmt
            .query_map([], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, String>(3)?,
                    r.get::<_, String>(4)?,
                    r.get::<_, String>(5)?,
                ))
            })
            .map_err(err)?;
        for row in rows {
            let (id, topic, type_name, format, qos, hash) = row.map_err(err)?;
            let id = u16::try_from(id).map_err(|_| BagError::Sqlite {
                path: path.to_path_buf(),
                reason: format!("topic id {id} of {topic} out of range"),
            })?;
            let definition = definitions.get(&type_name);
            contents.channels.insert(
                id,
                ChannelInfo {
                    topic,
                    message_encoding: format,
                    qos_text: qos,
                    type_description_hash: hash,
                    definition_encoding: definition.map(|d| d.0.clone()).unwrap_or_default(),
                    definition: definition.map(|d| d.1.clone()),
                    type_name,
                },
            );
        }
    }
    let mut data = Vec::new();
    let mut stmt = db
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(err)?;
    let mut rows = stmt.query([]).map_err(err)?;
    while let Some(row) = rows.next().map_err(err)? {
        let topic_id: i64 = row.get(0).map_err(err)?;
        let timestamp: i64 = row.get(1).map_err(err)?;
        let blob = row
            .get_ref(2)
            .map_err(err)?
            .as_blob()
            .map_err(|e| BagError::Sqlite {
                path: path.to_path_buf(),
                reason: format!("message data is not a blob: {e}"),
            })?;
        let channel = u16::try_from(topic_id)
            .ok()
            .filter(|c| contents.channels.contains_key(c));
        let channel = channel.ok_or_else(|| BagError::Sqlite {
            path: path.to_path_buf(),
            reason: format!("message at timestamp {timestamp} names unknown topic id {topic_id}"),
        })?;
        contents.entries.push(Entry {
            log_time: timestamp as u64,
            publish_time: timestamp as u64,
            topic: channel,
            buffer: 0,
            start: data.len() as u64,
            len: blob.len() as u32,
        });
        data.extend_from_slice(blob);
    }
    contents.buffers.push(Buffer::Owned(data));
    Ok(contents)
}

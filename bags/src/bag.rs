//! Opening a rosbag2 bag (folder, bare .mcap, .db3) and iterating its messages in log-time order.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use crate::cdr;
use crate::error::BagError;
use crate::lookup::SearchPath;
use crate::metadata::{parse_qos, Metadata, Qos};
use crate::schema::{MessageType, TypeRegistry, TypeSource};
use crate::storage::{read_sqlite, Buffer, Entry, StorageContents};

/// The storage plugin of a bag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StorageKind {
    Mcap,
    Sqlite3,
}

impl StorageKind {
    pub fn identifier(self) -> &'static str {
        match self {
            Self::Mcap => "mcap",
            Self::Sqlite3 => "sqlite3",
        }
    }
}

/// One topic of a bag.
#[derive(Clone, Debug)]
pub struct Topic {
    pub name: String,
    /// `pkg/msg/Name`.
    pub type_name: String,
    /// `cdr` for every ROS 2 bag.
    pub serialization_format: String,
    pub qos: Vec<Qos>,
    pub type_description_hash: String,
    /// The ros2msg definition text stored in the bag (MCAP schema or sqlite3
    /// `message_definitions`), if any; possibly a placeholder.
    pub definition: Option<String>,
    /// `ros2msg`, `ros2idl`, or empty.
    pub definition_encoding: String,
    /// Messages of this topic actually in the storage files.
    pub message_count: u64,
}

/// A message type resolved for a topic, and where its definition came from.
#[derive(Clone, Debug)]
pub struct ResolvedType {
    pub ty: Arc<MessageType>,
    pub source: TypeSource,
    /// Why the built-in store was used, when it was.
    pub note: Option<String>,
}

/// One raw message.
#[derive(Clone, Copy, Debug)]
pub struct BagMessage<'a> {
    pub topic_index: usize,
    pub topic: &'a Topic,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    /// CDR bytes including the 4-byte encapsulation header.
    pub data: &'a [u8],
}

/// Which messages to yield. Empty `topics` means all; the time window is `[start_ns, end_ns)`.
#[derive(Clone, Debug, Default)]
pub struct MessageFilter {
    pub topics: Vec<String>,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
}

impl MessageFilter {
    pub fn topics<I: IntoIterator<Item = S>, S: Into<String>>(topics: I) -> Self {
        Self {
            topics: topics.into_iter().map(Into::into).collect(),
            ..Self::default()
        }
    }
}

/// How to open a bag.
#[derive(Clone, Copy, Debug, Default)]
pub struct OpenOptions {
    /// Return what is readable of a damaged file (truncated, corrupt chunk) and list the damage
    /// in [`Bag::damage`], instead of failing.
    pub keep_readable_prefix: bool,
}

/// An opened bag: metadata, topics, and an index of every message in log-time order.
pub struct Bag {
    path: PathBuf,
    metadata: Option<Metadata>,
    storage: StorageKind,
    files: Vec<PathBuf>,
    topics: Vec<Topic>,
    buffers: Vec<Buffer>,
    entries: Vec<Entry>,
    damage: Vec<BagError>,
    /// Where definitions the bag lacks are looked for (before the built-in store).
    search: Arc<SearchPath>,
    /// Each topic's resolved type (or why there is none), found once.
    resolved: Vec<OnceLock<Result<ResolvedType, String>>>,
}

fn storage_of(path: &Path) -> Option<StorageKind> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("mcap") => Some(StorageKind::Mcap),
        Some("db3") => Some(StorageKind::Sqlite3),
        _ => None,
    }
}

/// rosbag2's message compression: each message's data is one zstd frame.
fn decompress_messages(file: &Path, contents: &mut StorageContents) -> Result<(), BagError> {
    let mut data = Vec::new();
    for e in &mut contents.entries {
        let bytes = &contents.buffers[e.buffer as usize].bytes()
            [e.start as usize..e.start as usize + e.len as usize];
        let message = zstd::stream::decode_all(bytes).map_err(|err| BagError::Storage {
            path: file.to_path_buf(),
            offset: e.start,
            reason: format!(
                "zstd message compression (message at log time {}): {err}",
                e.log_time
            ),
        })?;
        e.start = data.len() as u64;
        e.len = message.len() as u32;
        e.buffer = contents.buffers.len() as u32;
        data.extend_from_slice(&message);
    }
    contents.buffers.push(Buffer::Owned(data));
    Ok(())
}

impl Bag {
    /// Open a bag folder (with or without metadata.yaml), a metadata.yaml, a .mcap or a .db3
    /// file. Any damage is an error.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, BagError> {
        Self::open_with(path, &OpenOptions::default())
    }

    pub fn open_with(path: impl AsRef<Path>, options: &OpenOptions) -> Result<Self, BagError> {
        let path = path.as_ref();
        let meta = std::fs::metadata(path).map_err(|e| BagError::io(path, e))?;
        crate::input_file::check_regular(path, "a bag")?;
        let (dir, metadata_path) = if meta.is_dir() {
            (path.to_path_buf(), path.join("metadata.yaml"))
        } else if path.file_name().is_some_and(|n| n == "metadata.yaml") {
            (
                path.parent().unwrap_or(Path::new(".")).to_path_buf(),
                path.to_path_buf(),
            )
        } else {
            let storage = storage_of(path).ok_or_else(|| BagError::NotABag {
                path: path.to_path_buf(),
            })?;
            return Self::from_files(path, None, storage, vec![path.to_path_buf()], options);
        };
        if metadata_path.is_file() || crate::input_file::special_kind(&metadata_path).is_some() {
            let metadata = Metadata::read(&metadata_path)?;
            let mut files = Vec::new();
            for rel in &metadata.relative_file_paths {
                // rosbag2 has written both bare names and paths relative to the parent folder.
                let name = Path::new(rel)
                    .file_name()
                    .map(PathBuf::from)
                    .unwrap_or_else(|| rel.into());
                let file = dir.join(name);
                crate::input_file::check_regular(&file, "a bag's storage file")?;
                if !file.is_file() {
                    return Err(BagError::MissingFile {
                        path: metadata_path.clone(),
                        file: file.display().to_string(),
                    });
                }
                files.push(file);
            }
            let storage = match metadata.storage_identifier.as_str() {
                "mcap" => StorageKind::Mcap,
                "sqlite3" => StorageKind::Sqlite3,
                "" => files
                    .first()
                    .and_then(|f| storage_of(f))
                    .unwrap_or(StorageKind::Mcap),
                other => {
                    return Err(BagError::Metadata {
                        path: metadata_path,
                        reason: format!(
                            "storage_identifier `{other}` is not supported (mcap, sqlite3)"
                        ),
                    })
                }
            };
            let mode = metadata.compression_mode.to_ascii_lowercase();
            if !matches!(mode.as_str(), "" | "none")
                && (!matches!(mode.as_str(), "file" | "message")
                    || metadata.compression_format != "zstd")
            {
                return Err(BagError::Metadata {
                    path: metadata_path,
                    reason: format!(
                        "compression mode `{}` with format `{}` is not supported (file or message, zstd)",
                        metadata.compression_mode, metadata.compression_format
                    ),
                });
            }
            return Self::from_files(path, Some(metadata), storage, files, options);
        }
        // A folder without metadata.yaml: a recording that crashed before writing it.
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map_err(|e| BagError::io(&dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| storage_of(p).is_some())
            .collect();
        files.sort();
        let storage =
            files
                .first()
                .and_then(|f| storage_of(f))
                .ok_or_else(|| BagError::NotABag {
                    path: path.to_path_buf(),
                })?;
        files.retain(|f| storage_of(f) == Some(storage));
        for file in &files {
            crate::input_file::check_regular(file, "a bag's storage file")?;
        }
        Self::from_files(path, None, storage, files, options)
    }

    fn from_files(
        path: &Path,
        metadata: Option<Metadata>,
        storage: StorageKind,
        files: Vec<PathBuf>,
        options: &OpenOptions,
    ) -> Result<Self, BagError> {
        let mut bag = Bag {
            path: path.to_path_buf(),
            storage,
            files: files.clone(),
            topics: Vec::new(),
            buffers: Vec::new(),
            entries: Vec::new(),
            damage: Vec::new(),
            metadata: None,
            search: SearchPath::from_env(),
            resolved: Vec::new(),
        };
        let mut by_key: HashMap<(String, String), usize> = HashMap::new();
        if let Some(m) = &metadata {
            for t in &m.topics {
                by_key.insert((t.name.clone(), t.type_name.clone()), bag.topics.len());
                bag.topics.push(Topic {
                    name: t.name.clone(),
                    type_name: t.type_name.clone(),
                    serialization_format: t.serialization_format.clone(),
                    qos: t.offered_qos_profiles.clone(),
                    type_description_hash: t.type_description_hash.clone(),
                    definition: None,
                    definition_encoding: String::new(),
                    message_count: 0,
                });
            }
        }
        let mode = metadata
            .as_ref()
            .map(|m| m.compression_mode.to_ascii_lowercase())
            .unwrap_or_default();
        // rosbag2's file compression: each storage file is one zstd stream of the whole file.
        let unpacked = match mode.as_str() {
            "file" => Some(tempfile::tempdir().map_err(|e| BagError::io(std::env::temp_dir(), e))?),
            _ => None,
        };
        for file in &files {
            let readable = if let Some(unpacked) = &unpacked {
                let name = file
                    .file_stem()
                    .map(PathBuf::from)
                    .unwrap_or_else(|| "storage".into());
                let target = unpacked.path().join(name);
                let input = std::fs::File::open(file).map_err(|e| BagError::io(file, e))?;
                let mut output =
                    std::fs::File::create(&target).map_err(|e| BagError::io(&target, e))?;
                zstd::stream::copy_decode(input, &mut output).map_err(|e| BagError::Storage {
                    path: file.clone(),
                    offset: 0,
                    reason: format!("zstd file compression: {e}"),
                })?;
                target
            } else {
                file.clone()
            };
            let mut contents = match storage {
                StorageKind::Mcap => {
                    crate::mcap_read::read_mcap(&readable, options.keep_readable_prefix)?
                }
                StorageKind::Sqlite3 => read_sqlite(&readable)?,
            };
            if mode == "message" {
                decompress_messages(file, &mut contents)?;
            }
            bag.absorb(file, contents, &mut by_key)?;
        }
        if !bag.entries.is_sorted_by_key(|e| e.log_time) {
            bag.entries.sort_by_key(|e| e.log_time);
        }
        for e in &bag.entries {
            bag.topics[e.topic as usize].message_count += 1;
        }
        bag.metadata = metadata;
        bag.resolved = bag.topics.iter().map(|_| OnceLock::new()).collect();
        Ok(bag)
    }

    fn absorb(
        &mut self,
        file: &Path,
        contents: StorageContents,
        by_key: &mut HashMap<(String, String), usize>,
    ) -> Result<(), BagError> {
        let mut channel_topic = HashMap::new();
        for (id, ch) in &contents.channels {
            let key = (ch.topic.clone(), ch.type_name.clone());
            // A channel without a schema has no type name: metadata.yaml's topic of that name.
            let schemaless = || {
                ch.type_name
                    .is_empty()
                    .then(|| self.topics.iter().position(|t| t.name == ch.topic))
                    .flatten()
            };
            let index = match by_key.get(&key).copied().or_else(schemaless) {
                Some(i) => i,
                None => {
                    let qos = parse_qos(&serde_yaml::Value::String(ch.qos_text.clone())).map_err(
                        |reason| BagError::Storage {
                            path: file.to_path_buf(),
                            offset: 0,
                            reason: format!("topic {}: {reason}", ch.topic),
                        },
                    )?;
                    self.topics.push(Topic {
                        name: ch.topic.clone(),
                        type_name: ch.type_name.clone(),
                        serialization_format: ch.message_encoding.clone(),
                        qos,
                        type_description_hash: ch.type_description_hash.clone(),
                        definition: None,
                        definition_encoding: String::new(),
                        message_count: 0,
                    });
                    by_key.insert(key, self.topics.len() - 1);
                    self.topics.len() - 1
                }
            };
            let topic = &mut self.topics[index];
            if topic.definition.is_none() {
                // An empty text is a real definition: a message type without fields.
                topic.definition = ch.definition.clone();
                topic.definition_encoding = ch.definition_encoding.clone();
            }
            let index = u16::try_from(index).map_err(|_| BagError::Storage {
                path: file.to_path_buf(),
                offset: 0,
                reason: "more than 65536 topics".to_string(),
            })?;
            channel_topic.insert(*id, index);
        }
        let base = self.buffers.len() as u32;
        let mut entries = contents.entries;
        for e in &mut entries {
            let topic = *channel_topic
                .get(&e.topic)
                .ok_or_else(|| BagError::Storage {
                    path: file.to_path_buf(),
                    offset: e.start,
                    reason: format!("message on unknown channel id {}", e.topic),
                })?;
            e.topic = topic;
            e.buffer += base;
        }
        if self.entries.is_empty() {
            self.entries = entries;
        } else {
            self.entries.extend(entries);
        }
        self.buffers.extend(contents.buffers);
        self.damage.extend(contents.damage);
        Ok(())
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The parsed metadata.yaml, if the bag has one.
    pub fn metadata(&self) -> Option<&Metadata> {
        self.metadata.as_ref()
    }

    pub fn storage(&self) -> StorageKind {
        self.storage
    }

    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    pub fn topics(&self) -> &[Topic] {
        &self.topics
    }

    pub fn topic(&self, name: &str) -> Option<&Topic> {
        self.topics.iter().find(|t| t.name == name)
    }

    /// Damage found when opened with `keep_readable_prefix` (empty for an intact bag).
    pub fn damage(&self) -> &[BagError] {
        &self.damage
    }

    pub fn message_count(&self) -> u64 {
        self.entries.len() as u64
    }

    /// Log time of the first message (metadata's starting time for an empty bag).
    pub fn start_time_ns(&self) -> u64 {
        match self.entries.first() {
            Some(e) => e.log_time,
            None => self.metadata.as_ref().map_or(0, |m| m.starting_time_ns),
        }
    }

    /// Log time of the last message.
    pub fn end_time_ns(&self) -> u64 {
        self.entries
            .last()
            .map_or(self.start_time_ns(), |e| e.log_time)
    }

    /// Messages in log-time order (messages with equal times in file order).
    pub fn messages<'a>(
        &'a self,
        filter: &MessageFilter,
    ) -> impl Iterator<Item = BagMessage<'a>> + 'a {
        let wanted: Vec<bool> = self
            .topics
            .iter()
            .map(|t| filter.topics.is_empty() || filter.topics.contains(&t.name))
            .collect();
        let start = filter
            .start_ns
            .map_or(0, |s| self.entries.partition_point(|e| e.log_time < s));
        let end = filter.end_ns.map_or(self.entries.len(), |s| {
            self.entries.partition_point(|e| e.log_time < s)
        });
        self.entries[start..end.max(start)]
            .iter()
            .filter(move |e| wanted[e.topic as usize])
            .map(move |e| {
                let bytes = self.buffers[e.buffer as usize].bytes();
                BagMessage {
                    topic_index: e.topic as usize,
                    topic: &self.topics[e.topic as usize],
                    log_time_ns: e.log_time,
                    publish_time_ns: e.publish_time,
                    data: &bytes[e.start as usize..e.start as usize + e.len as usize],
                }
            })
    }

    /// Look for definitions the bag lacks in `search` (then the built-in store) instead of
    /// the default, [`SearchPath::from_env`] (the share folders of `AMENT_PREFIX_PATH`).
    pub fn with_search_path(mut self, search: Arc<SearchPath>) -> Self {
        self.search = search;
        self.resolved = self.topics.iter().map(|_| OnceLock::new()).collect();
        self
    }

    pub fn search_path(&self) -> &Arc<SearchPath> {
        &self.search
    }

    /// The complete ros2msg text (with every dependency) of the type that decodes topic
    /// `topic_index`: the bag's own where it fits, else the one found as [`Bag::message_type`]
    /// finds it.
    pub fn definition_text(&self, topic_index: usize) -> Result<String, BagError> {
        Ok(self.message_type(topic_index)?.ty.definition_text())
    }

    /// Resolve the message type of topic `topic_index` as ROS finds definitions: the bag's own
    /// when it parses and fits the data, else the search path (`--msg-path` folders, then
    /// `AMENT_PREFIX_PATH`), else the built-in store (with one warning saying so). Resolved once
    /// per topic; later calls return the same result.
    pub fn message_type(&self, topic_index: usize) -> Result<ResolvedType, BagError> {
        let topic = &self.topics[topic_index];
        self.resolved[topic_index]
            .get_or_init(|| self.resolve(topic_index))
            .clone()
            .map_err(|reason| BagError::Topic {
                topic: topic.name.clone(),
                reason,
            })
    }

    fn first_message(&self, topic_index: usize) -> Option<&[u8]> {
        self.entries
            .iter()
            .find(|e| e.topic as usize == topic_index)
            .map(|e| {
                &self.buffers[e.buffer as usize].bytes()
                    [e.start as usize..e.start as usize + e.len as usize]
            })
    }

    fn resolve(&self, topic_index: usize) -> Result<ResolvedType, String> {
        let topic = &self.topics[topic_index];
        let first = self.first_message(topic_index);
        let fits = |ty: &Arc<MessageType>| match first {
            None => true,
            Some(data) => matches!(cdr::decode_with_rest(ty, data), Ok((_, rest)) if rest <= 3),
        };
        let elsewhere = || {
            TypeRegistry::with_search_path(self.search.clone())
                .resolve_with_source(&topic.type_name)
        };
        // `why`: what was wrong with the bag's own definition.
        let fallback = |why: String| -> Result<ResolvedType, String> {
            match elsewhere() {
                Ok((ty, source)) => {
                    if source == TypeSource::BuiltIn || topic.definition.is_some() {
                        tracing::warn!(
                            "topic {}: {why}; using the definition of {} from {source}",
                            topic.name,
                            topic.type_name
                        );
                    }
                    Ok(ResolvedType {
                        ty,
                        source,
                        note: Some(why),
                    })
                }
                Err(e) => {
                    let root = crate::schema::normalize_type_name(&topic.type_name);
                    let missing = if e.reason.starts_with(&format!("unknown type `{root}`")) {
                        format!(
                            "{} is not in the --msg-path folders, AMENT_PREFIX_PATH or the \
                             built-in store",
                            topic.type_name
                        )
                    } else {
                        format!("its definition does not resolve ({e})")
                    };
                    Err(format!(
                        "{why}, and {missing}; give the definition with --msg-path DIR (a \
                         share folder of <package>/msg/*.msg) or source a ROS install \
                         (AMENT_PREFIX_PATH)"
                    ))
                }
            }
        };
        let (text, idl) = match &topic.definition {
            Some(text)
                if topic.definition_encoding.is_empty()
                    || topic.definition_encoding == "ros2msg" =>
            {
                (text, false)
            }
            Some(text) if topic.definition_encoding == "ros2idl" => (text, true),
            Some(_) => {
                return fallback(format!(
                    "definition encoding `{}` is not supported (ros2msg, ros2idl)",
                    topic.definition_encoding
                ))
            }
            None => return fallback(format!("the bag has no definition of {}", topic.type_name)),
        };
        let mut registry = TypeRegistry::with_search_path(self.search.clone());
        let added = if idl {
            registry.add_idl_definition(&topic.type_name, text)
        } else {
            registry.add_definition(&topic.type_name, text)
        };
        let parsed = added.and_then(|_| registry.resolve_with_source(&topic.type_name));
        match parsed {
            Ok((ty, source)) => {
                if fits(&ty) {
                    return Ok(ResolvedType {
                        ty,
                        source,
                        note: None,
                    });
                }
                match elsewhere() {
                    Ok((other, _)) if fits(&other) => fallback(format!(
                        "the bag's definition of {} does not match its data (a placeholder?)",
                        topic.type_name
                    )),
                    // Neither fits: keep the bag's own definition, decoding reports where it fails.
                    _ => Ok(ResolvedType {
                        ty,
                        source,
                        note: None,
                    }),
                }
            }
            Err(e) => fallback(format!("the bag's definition does not parse ({e})")),
        }
    }
}

//! Writing Jazzy-style rosbag2 bags: a folder with one `.mcap` (profile `ros2`, `ros2msg`
//! schemas carrying every dependency, `cdr` messages) and a version 9 `metadata.yaml`.
//!
//! MCAP chunks go to disk as they fill, so a crash leaves a readable prefix ([`Bag::open_with`]
//! with `keep_readable_prefix`, or a folder without metadata.yaml). Call [`BagWriter::finish`]:
//! it writes the summary and metadata.yaml and reports every error; dropping an unfinished
//! writer finishes it too but can only log a failure.
//!
//! [`Bag::open_with`]: crate::Bag::open_with

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::cdr;
use crate::error::BagError;
use crate::metadata::{qos_yaml_text, FileMetadata, Metadata, Qos, TopicMetadata};
use crate::schema::{MessageType, TypeRegistry};
use crate::value::Message;

/// MCAP chunk compression.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compression {
    None,
    #[default]
    Zstd,
    Lz4,
}

#[derive(Clone, Debug)]
pub struct WriterOptions {
    pub compression: Compression,
    /// Uncompressed bytes per chunk (the unit that reaches disk and survives a crash).
    pub chunk_size: u64,
    pub ros_distro: String,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            chunk_size: 1 << 20,
            ros_distro: "jazzy".to_string(),
        }
    }
}

/// A topic added to a [`BagWriter`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TopicId(usize);

struct WriterTopic {
    metadata: TopicMetadata,
    channel_id: u16,
    ty: Arc<MessageType>,
    /// Added with [`BagWriter::add_topic_raw`]: only raw bytes can be written.
    raw: bool,
}

pub struct BagWriter {
    /// Where the bag is written.
    dir: PathBuf,
    /// Where `finish` moves it (writers of [`BagWriter::create_atomic`]).
    publish_to: Option<PathBuf>,
    file_name: String,
    options: WriterOptions,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    topics: Vec<WriterTopic>,
    first_time: Option<u64>,
    last_time: u64,
    count: u64,
}

impl BagWriter {
    /// Create the bag folder `dir` (which must not exist yet, or be empty) and its MCAP file.
    pub fn create(dir: impl AsRef<Path>, options: WriterOptions) -> Result<Self, BagError> {
        let dir = dir.as_ref().to_path_buf();
        check_output_folder(&dir)?;
        let stem = dir
            .file_name()
            .map_or_else(|| "bag".to_string(), |n| n.to_string_lossy().into_owned());
        Self::create_with_stem(dir, &stem, options)
    }

    /// Like [`BagWriter::create`], but the bag is written into a hidden folder beside `dir`
    /// (`.NAME.partial-PID`) and only [`BagWriter::finish`] moves it to `dir`, complete: a
    /// writer dropped without `finish` (an error on the way) removes its folder, so `dir` never
    /// holds a partial bag that looks finished. For a conversion; a recording that must survive
    /// a crash uses `create`.
    pub fn create_atomic(dir: impl AsRef<Path>, options: WriterOptions) -> Result<Self, BagError> {
        let dir = dir.as_ref().to_path_buf();
        check_output_folder(&dir)?;
        let Some(name) = dir.file_name().map(|n| n.to_string_lossy().into_owned()) else {
            return Err(BagError::Write {
                path: dir,
                reason: "the output folder needs a name".to_string(),
            });
        };
        let partial = dir.with_file_name(format!(".{name}.partial-{}", std::process::id()));
        if partial.exists() {
            std::fs::remove_dir_all(&partial).map_err(|e| BagError::io(&partial, e))?;
        }
        let mut writer = Self::create_with_stem(partial, &name, options)?;
        writer.publish_to = Some(dir);
        Ok(writer)
    }

    fn create_with_stem(
        dir: PathBuf,
        stem: &str,
        options: WriterOptions,
    ) -> Result<Self, BagError> {
        std::fs::create_dir_all(&dir).map_err(|e| BagError::io(&dir, e))?;
        let file_name = format!("{stem}_0.mcap");
        let path = dir.join(&file_name);
        let file = File::create(&path).map_err(|e| BagError::io(&path, e))?;
        let compression = match options.compression {
            Compression::None => None,
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
        };
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("bags ", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .chunk_size(Some(options.chunk_size))
            .create(BufWriter::new(file))
            .map_err(|e| BagError::Write {
                path: path.clone(),
                reason: e.to_string(),
            })?;
        Ok(Self {
            dir,
            publish_to: None,
            file_name,
            options,
            mcap: Some(mcap),
            topics: Vec::new(),
            first_time: None,
            last_time: 0,
            count: 0,
        })
    }

    fn mcap_path(&self) -> PathBuf {
        self.dir.join(&self.file_name)
    }

    fn write_error(&self, e: impl std::fmt::Display) -> BagError {
        BagError::Write {
            path: self.mcap_path(),
            reason: e.to_string(),
        }
    }

    fn mcap(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, BagError> {
        match self.mcap.as_mut() {
            Some(m) => Ok(m),
            None => Err(BagError::Write {
                path: self.dir.join(&self.file_name),
                reason: "the writer is already finished".to_string(),
            }),
        }
    }

    /// Add a topic whose type is defined by ros2msg `definition` text (dependencies in `MSG:`
    /// blocks; types it does not define come from the built-in store). The schema written is
    /// the complete text of the resolved type.
    pub fn add_topic(
        &mut self,
        name: &str,
        type_name: &str,
        definition: &str,
        qos: &[Qos],
    ) -> Result<TopicId, BagError> {
        let mut registry = TypeRegistry::new();
        let ty = registry
            .add_definition(type_name, definition)
            .and_then(|_| registry.resolve(type_name))
            .map_err(|source| BagError::Schema {
                topic: name.to_string(),
                source,
            })?;
        self.add_topic_type(name, &ty, qos)
    }

    /// Add a topic of an already resolved type.
    pub fn add_topic_type(
        &mut self,
        name: &str,
        ty: &Arc<MessageType>,
        qos: &[Qos],
    ) -> Result<TopicId, BagError> {
        if self.topics.iter().any(|t| t.metadata.name == name) {
            return Err(BagError::Topic {
                topic: name.to_string(),
                reason: "added twice".to_string(),
            });
        }
        let text = ty.definition_text();
        self.add_channel(name, ty, "ros2msg", &text, qos, false)
    }

    /// Add a topic whose type this crate cannot decode: its messages are copied as they are
    /// with [`BagWriter::write_raw`], under the schema text and encoding given (`ros2msg`,
    /// `ros2idl`, or empty for none).
    pub fn add_topic_raw(
        &mut self,
        name: &str,
        type_name: &str,
        encoding: &str,
        definition: &str,
        qos: &[Qos],
    ) -> Result<TopicId, BagError> {
        if self.topics.iter().any(|t| t.metadata.name == name) {
            return Err(BagError::Topic {
                topic: name.to_string(),
                reason: "added twice".to_string(),
            });
        }
        let ty = Arc::new(MessageType {
            name: type_name.to_string(),
            fields: Vec::new(),
            constants: Vec::new(),
        });
        self.add_channel(name, &ty, encoding, definition, qos, true)
    }

    fn add_channel(
        &mut self,
        name: &str,
        ty: &Arc<MessageType>,
        encoding: &str,
        text: &str,
        qos: &[Qos],
        raw: bool,
    ) -> Result<TopicId, BagError> {
        let qos_text = qos_yaml_text(qos);
        let mcap = self.mcap()?;
        // Schema id 0: no schema (a raw topic whose bag had no definition).
        let schema_id = if encoding.is_empty() {
            0
        } else {
            mcap.add_schema(&ty.name, encoding, text.as_bytes())
                .map_err(|e| BagError::Write {
                    path: PathBuf::from(name),
                    reason: e.to_string(),
                })?
        };
        let mut channel_metadata = BTreeMap::new();
        channel_metadata.insert("offered_qos_profiles".to_string(), qos_text);
        channel_metadata.insert("topic_type_hash".to_string(), String::new());
        let channel_id = mcap
            .add_channel(schema_id, name, "cdr", &channel_metadata)
            .map_err(|e| self.write_error(format!("topic {name}: {e}")))?;
        self.topics.push(WriterTopic {
            metadata: TopicMetadata {
                name: name.to_string(),
                type_name: ty.name.clone(),
                serialization_format: "cdr".to_string(),
                offered_qos_profiles: qos.to_vec(),
                type_description_hash: String::new(),
                message_count: 0,
            },
            channel_id,
            ty: ty.clone(),
            raw,
        });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// The resolved type of a topic (to build messages with [`Message::default_for`]).
    pub fn topic_type(&self, topic: TopicId) -> &Arc<MessageType> {
        &self.topics[topic.0].ty
    }

    /// Write serialized CDR bytes (with encapsulation header) logged at `log_time_ns`.
    pub fn write_raw(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), BagError> {
        let entry = self.topics.get(topic.0).ok_or_else(|| BagError::Topic {
            topic: format!("#{}", topic.0),
            reason: "not added to this writer".to_string(),
        })?;
        let header = mcap::records::MessageHeader {
            channel_id: entry.channel_id,
            sequence: entry.metadata.message_count as u32,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let mcap = self.mcap()?;
        if let Err(e) = mcap.write_to_known_channel(&header, data) {
            let name = self.topics[topic.0].metadata.name.clone();
            return Err(self.write_error(format!("topic {name}: {e}")));
        }
        self.topics[topic.0].metadata.message_count += 1;
        self.first_time = Some(self.first_time.map_or(log_time_ns, |t| t.min(log_time_ns)));
        self.last_time = self.last_time.max(log_time_ns);
        self.count += 1;
        Ok(())
    }

    /// Encode a dynamic message (little-endian CDR) and write it.
    pub fn write(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        message: &Message,
    ) -> Result<(), BagError> {
        let entry = self.topics.get(topic.0).ok_or_else(|| BagError::Topic {
            topic: format!("#{}", topic.0),
            reason: "not added to this writer".to_string(),
        })?;
        if entry.raw {
            return Err(BagError::Topic {
                topic: entry.metadata.name.clone(),
                reason: "added with add_topic_raw: write raw messages".to_string(),
            });
        }
        if message.ty.name != entry.ty.name {
            return Err(BagError::Topic {
                topic: entry.metadata.name.clone(),
                reason: format!(
                    "message of type {} on a topic of type {}",
                    message.ty.name, entry.ty.name
                ),
            });
        }
        let data = cdr::encode(message, false).map_err(|source| BagError::Encode {
            topic: entry.metadata.name.clone(),
            source,
        })?;
        self.write_raw(topic, log_time_ns, &data)
    }

    /// End the current chunk and push everything written so far to the file: it survives a
    /// crash of this process (a folder without metadata.yaml, read with `keep_readable_prefix`).
    /// A recorder calls it now and then to bound what a crash loses.
    pub fn flush(&mut self) -> Result<(), BagError> {
        let result = self.mcap()?.flush();
        result.map_err(|e| self.write_error(e))
    }

    fn metadata(&self) -> Metadata {
        let start = self.first_time.unwrap_or(0);
        let duration = self.last_time.saturating_sub(start);
        Metadata {
            version: 9,
            storage_identifier: "mcap".to_string(),
            relative_file_paths: vec![self.file_name.clone()],
            starting_time_ns: start,
            duration_ns: duration,
            message_count: self.count,
            topics: self.topics.iter().map(|t| t.metadata.clone()).collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            files: vec![FileMetadata {
                path: self.file_name.clone(),
                starting_time_ns: start,
                duration_ns: duration,
                message_count: self.count,
            }],
            custom_data: BTreeMap::new(),
            ros_distro: self.options.ros_distro.clone(),
        }
    }

    fn finish_inner(&mut self) -> Result<PathBuf, BagError> {
        let Some(mut mcap) = self.mcap.take() else {
            return Ok(self.dir.clone());
        };
        mcap.finish().map_err(|e| self.write_error(e))?;
        let mut inner = mcap.into_inner();
        std::io::Write::flush(&mut inner).map_err(|e| self.write_error(e))?;
        let file = inner
            .into_inner()
            .map_err(|e| self.write_error(e.error()))?;
        file.sync_all().map_err(|e| self.write_error(e))?;
        let yaml_path = self.dir.join("metadata.yaml");
        std::fs::write(&yaml_path, self.metadata().to_yaml_v9())
            .map_err(|e| BagError::io(&yaml_path, e))?;
        Ok(self.dir.clone())
    }

    /// Write the MCAP summary and metadata.yaml (and move an atomic writer's bag to its
    /// folder); returns the bag folder.
    pub fn finish(mut self) -> Result<PathBuf, BagError> {
        let written = self.finish_inner()?;
        let Some(target) = self.publish_to.take() else {
            return Ok(written);
        };
        // An empty folder at `target` is replaced; one that filled meanwhile is an error.
        std::fs::rename(&written, &target).map_err(|e| BagError::Write {
            path: target.clone(),
            reason: format!(
                "cannot move the finished bag there from {} ({e}); it is left there",
                written.display()
            ),
        })?;
        Ok(target)
    }
}

/// `dir` may be written: it does not exist, or is an empty folder.
fn check_output_folder(dir: &Path) -> Result<(), BagError> {
    if dir.exists() {
        let empty = std::fs::read_dir(dir)
            .map_err(|e| BagError::io(dir, e))?
            .next()
            .is_none();
        if !empty {
            return Err(BagError::Write {
                path: dir.to_path_buf(),
                reason: "the output folder exists and is not empty".to_string(),
            });
        }
    }
    Ok(())
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if self.publish_to.is_some() {
            // Unfinished: what it holds is not the whole bag.
            self.mcap = None;
            if let Err(e) = std::fs::remove_dir_all(&self.dir) {
                tracing::error!(
                    "bag writer dropped without finish(): cannot remove {}: {e}",
                    self.dir.display()
                );
            }
            return;
        }
        if self.mcap.is_some() {
            if let Err(e) = self.finish_inner() {
                tracing::error!("bag writer dropped without finish(): {e}");
            }
        }
    }
}

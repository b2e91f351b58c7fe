//! Recording a run as a rosbag2 bag: a folder with `metadata.yaml` and one MCAP file
//! (profile `ros2`, CDR messages with their `ros2msg` schemas, each topic's QoS), the
//! layout `ros2 bag record -s mcap` writes, so `ros2 bag play`, `ros2 bag info` and
//! Foxglove open it. Messages are stamped with the wall clock when written, as
//! `ros2 bag record` stamps them on receipt.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use maddpg_msgs::{RosMessage, ros2msg_schema};

/// Why a recording could not be made or finished.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The bag folder could not be made or written.
    #[error("recording {path}: {message}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A message type has no complete definition to store as its schema.
    #[error("recording: no message definition for {0}")]
    Schema(String),
    /// A message could not be encoded.
    #[error("recording: cannot encode a {type_name}: {message}")]
    Encode {
        /// The message type.
        type_name: String,
        /// What went wrong.
        message: String,
    },
}

/// How a recorded topic was offered, for `ros2 bag play` to offer it the same way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordQos {
    /// Reliable (else best effort).
    pub reliable: bool,
    /// Transient local (else volatile).
    pub transient_local: bool,
    /// Keep-last depth.
    pub depth: usize,
}

impl RecordQos {
    /// rosbag2's (version 9) YAML of this profile; durations are "infinite" as rclcpp writes it.
    fn yaml(&self) -> String {
        let infinite = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: keep_last\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline:{infinite}\n  lifespan:{infinite}\n  liveliness: automatic\n  liveliness_lease_duration:{infinite}\n  avoid_ros_namespace_conventions: false",
            self.depth,
            if self.reliable {
                "reliable"
            } else {
                "best_effort"
            },
            if self.transient_local {
                "transient_local"
            } else {
                "volatile"
            },
        )
    }
}

/// A topic of a [`Recorder`], returned by [`Recorder::topic`].
#[derive(Clone, Copy, Debug)]
pub struct RecordedTopic(usize);

struct TopicEntry {
    name: String,
    type_name: &'static str,
    qos: RecordQos,
    channel: u16,
    count: u64,
}

/// An open rosbag2 recording.
pub struct Recorder {
    dir: PathBuf,
    file_name: String,
    writer: mcap::Writer<BufWriter<File>>,
    topics: Vec<TopicEntry>,
    first_ns: Option<u64>,
    last_ns: u64,
    bytes: Vec<u8>,
}

/// What a finished recording holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagSummary {
    /// The bag folder.
    pub dir: PathBuf,
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
}

/// The CDR encapsulation header of little-endian plain CDR (what ROS 2 writes here).
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl Recorder {
    /// Refuses a bag folder that exists and is not empty (as rosbag2 refuses to
    /// overwrite a bag), before anything is written.
    pub fn check_folder(dir: &Path) -> Result<(), RecordError> {
        let io = |message: String| RecordError::Io {
            path: dir.to_path_buf(),
            message,
        };
        if dir.exists()
            && std::fs::read_dir(dir)
                .map_err(|e| io(e.to_string()))?
                .next()
                .is_some()
        {
            return Err(io(
                "the folder exists and is not empty; give a new folder for the bag".into(),
            ));
        }
        Ok(())
    }

    /// Starts a bag in folder `dir`, which must not exist yet or be empty (as rosbag2
    /// refuses to overwrite a bag).
    pub fn create(dir: &Path) -> Result<Self, RecordError> {
        let io = |message: String| RecordError::Io {
            path: dir.to_path_buf(),
            message,
        };
        Self::check_folder(dir)?;
        std::fs::create_dir_all(dir).map_err(|e| io(e.to_string()))?;
        let base = dir
            .file_name()
            .map_or("bag".into(), |n| n.to_string_lossy().into_owned());
        let file_name = format!("{base}_0.mcap");
        let file = File::create(dir.join(&file_name)).map_err(|e| io(e.to_string()))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library("maddpg")
            .compression(None)
            .create(BufWriter::new(file))
            .map_err(|e| io(e.to_string()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            file_name,
            writer,
            topics: Vec::new(),
            first_ns: None,
            last_ns: 0,
            bytes: Vec::with_capacity(4096),
        })
    }

    fn io(&self, e: impl std::fmt::Display) -> RecordError {
        RecordError::Io {
            path: self.dir.join(&self.file_name),
            message: e.to_string(),
        }
    }

    /// Adds topic `name` (absolute) carrying `M`, offered with `qos`.
    pub fn topic<M: RosMessage>(
        &mut self,
        name: &str,
        qos: RecordQos,
    ) -> Result<RecordedTopic, RecordError> {
        let schema =
            ros2msg_schema(M::TYPE_NAME).ok_or_else(|| RecordError::Schema(M::TYPE_NAME.into()))?;
        let schema_id = self
            .writer
            .add_schema(M::TYPE_NAME, "ros2msg", schema.as_bytes())
            .map_err(|e| self.io(e))?;
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos.yaml())]);
        let channel = self
            .writer
            .add_channel(schema_id, name, "cdr", &metadata)
            .map_err(|e| self.io(e))?;
        self.topics.push(TopicEntry {
            name: name.to_string(),
            type_name: M::TYPE_NAME,
            qos,
            channel,
            count: 0,
        });
        Ok(RecordedTopic(self.topics.len() - 1))
    }

    /// Writes `msg` on `topic`, stamped now.
    pub fn write<M: RosMessage>(
        &mut self,
        topic: RecordedTopic,
        msg: &M,
    ) -> Result<(), RecordError> {
        let entry = &self.topics[topic.0];
        debug_assert_eq!(entry.type_name, M::TYPE_NAME);
        self.bytes.clear();
        self.bytes.extend_from_slice(&CDR_LE);
        let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(msg).map_err(|e| {
            RecordError::Encode {
                type_name: M::TYPE_NAME.into(),
                message: e.to_string(),
            }
        })?;
        self.bytes.extend_from_slice(&body);
        let t = now_ns().max(self.last_ns);
        let header = mcap::records::MessageHeader {
            channel_id: entry.channel,
            sequence: entry.count as u32,
            log_time: t,
            publish_time: t,
        };
        self.writer
            .write_to_known_channel(&header, &self.bytes)
            .map_err(|e| self.io(e))?;
        self.topics[topic.0].count += 1;
        self.first_ns.get_or_insert(t);
        self.last_ns = t;
        Ok(())
    }

    /// Closes the MCAP file (with its summary and rosbag2's metadata record) and writes
    /// `metadata.yaml`.
    pub fn finish(mut self) -> Result<BagSummary, RecordError> {
        let metadata = self.metadata_yaml();
        let record = mcap::records::Metadata {
            name: "rosbag2".into(),
            metadata: BTreeMap::from([
                ("serialized_metadata".to_string(), metadata.clone()),
                ("ROS_DISTRO".to_string(), "jazzy".to_string()),
            ]),
        };
        self.writer
            .write_metadata(&record)
            .map_err(|e| self.io(e))?;
        self.writer.finish().map_err(|e| self.io(e))?;
        let yaml_path = self.dir.join("metadata.yaml");
        let yaml = format!("rosbag2_bagfile_information:\n{}", indent(&metadata));
        maddpg_learn::files::write_atomic(&yaml_path, yaml.as_bytes()).map_err(|e| {
            RecordError::Io {
                path: yaml_path.clone(),
                message: e.to_string(),
            }
        })?;
        Ok(BagSummary {
            dir: self.dir.clone(),
            counts: self
                .topics
                .iter()
                .map(|t| (t.name.clone(), t.count))
                .collect(),
        })
    }

    /// rosbag2's bag information (version 9, what Jazzy writes), unindented.
    fn metadata_yaml(&self) -> String {
        let start = self.first_ns.unwrap_or(0);
        let duration = self.last_ns.saturating_sub(start);
        let total: u64 = self.topics.iter().map(|t| t.count).sum();
        let mut y = String::new();
        y.push_str("version: 9\nstorage_identifier: mcap\n");
        y.push_str(&format!("relative_file_paths:\n- {}\n", self.file_name));
        y.push_str(&format!(
            "duration:\n  nanoseconds: {duration}\nstarting_time:\n  nanoseconds_since_epoch: {start}\nmessage_count: {total}\n"
        ));
        y.push_str("topics_with_message_count:\n");
        for t in &self.topics {
            y.push_str(&format!(
                "- topic_metadata:\n    name: {}\n    type: {}\n    serialization_format: cdr\n    offered_qos_profiles:\n{}\n    type_description_hash: ''\n  message_count: {}\n",
                t.name,
                t.type_name,
                indent(&indent(&t.qos.yaml())),
                t.count
            ));
        }
        y.push_str("compression_format: ''\ncompression_mode: ''\n");
        y.push_str(&format!(
            "files:\n- path: {}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n  duration:\n    nanoseconds: {duration}\n  message_count: {total}\n",
            self.file_name
        ));
        y.push_str("custom_data: {}\nros_distro: jazzy\n");
        y
    }
}

fn indent(text: &str) -> String {
    text.lines()
        .map(|l| format!("  {l}\n"))
        .collect::<String>()
        .trim_end_matches('\n')
        .to_string()
        + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;
    use maddpg_msgs::rosgraph_msgs::Clock;

    #[test]
    fn a_bag_has_its_mcap_and_metadata_with_counts() {
        let dir = std::env::temp_dir().join(format!("maddpg-record-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut r = Recorder::create(&dir).unwrap();
        let qos = RecordQos {
            reliable: false,
            transient_local: false,
            depth: 1,
        };
        let clock = r.topic::<Clock>("/clock", qos).unwrap();
        for _ in 0..3 {
            r.write(clock, &Clock::default()).unwrap();
        }
        let summary = r.finish().unwrap();
        assert_eq!(summary.counts["/clock"], 3);
        let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        assert!(meta.contains("message_count: 3"), "{meta}");
        assert!(meta.contains("reliability: best_effort"), "{meta}");
        let mcap = std::fs::read(dir.join(format!(
            "{}_0.mcap",
            dir.file_name().unwrap().to_string_lossy()
        )))
        .unwrap();
        assert_eq!(&mcap[..8], b"\x89MCAP0\r\n");
        // A bag is never written over.
        assert!(matches!(
            Recorder::create(&dir),
            Err(RecordError::Io { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

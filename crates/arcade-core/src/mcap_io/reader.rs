//! Reader of ARCADE dataset files (layout: [`super`]).

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use memmap2::Mmap;
use nalgebra::{Quaternion as NaQuaternion, UnitQuaternion, Vector3};

use super::file::{dataset_error, map_mcap, mcap_reason};
use super::messages::{
    BoolMsg, JointState, PoseStamped, RosMessage, StringMsg, schema_name_matches,
};
use super::{
    EpisodeInfo, FINGER_JOINTS, FORMAT_VERSION, MESSAGE_ENCODING, METADATA_NAME, TOPIC_EE_POSE,
    TOPIC_EPISODE, TOPIC_GRIPPER_CLOSED, TOPIC_JOINT_STATES, TOPIC_ROBOT_DESCRIPTION,
    ns_to_seconds,
};
use crate::demo::{Dataset, DatasetMeta, Demonstration};
use crate::error::{Error, Result};
use crate::transform::Transform;

/// The mapped file, shared between the message stream and the reader.
#[derive(Clone)]
struct SharedMap(Arc<Mmap>);

impl AsRef<[u8]> for SharedMap {
    fn as_ref(&self) -> &[u8] {
        &self.0
    }
}

type Messages = mcap::io::MessageReader<Cursor<SharedMap>>;

/// Topics every episode needs, with their types.
const STEP_TOPICS: [(&str, &str); 4] = [
    (TOPIC_EPISODE, StringMsg::TYPE_NAME),
    (TOPIC_JOINT_STATES, JointState::TYPE_NAME),
    (TOPIC_EE_POSE, PoseStamped::TYPE_NAME),
    (TOPIC_GRIPPER_CLOSED, BoolMsg::TYPE_NAME),
];

/// Reads an ARCADE dataset file one episode at a time.
///
/// [`open`](Self::open) maps the file, checks it (magic at both ends, the
/// summary, the `arcade` metadata, the channels and their types) and reads
/// up to the first episode (the URDF comes before it). Iterating yields one
/// [`Demonstration`] at a time, in file order; only the current episode and
/// one decompressed chunk are held in memory. After the first error the
/// iterator ends.
///
/// Errors name the problem and the file: not an MCAP file, truncated or
/// corrupt data, missing or mistyped channels, a `/joint_states` message
/// whose names differ from the episode's joint names, NaN or infinite
/// values, step counts that differ from the episode's `length`, fewer or
/// more episodes than the metadata says. Messages on other topics are
/// skipped, so files that other tools extended (with `/tf`, say) read too.
///
/// The file must not be modified while it is open (it is memory-mapped).
pub struct DatasetReader {
    path: PathBuf,
    meta: DatasetMeta,
    urdf: Option<String>,
    episode_count: usize,
    messages: Messages,
    /// The episode message read but whose steps are not yet collected.
    pending: Option<EpisodeInfo>,
    /// Index of the next episode to yield.
    next_index: usize,
    done: bool,
}

impl std::fmt::Debug for DatasetReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DatasetReader")
            .field("path", &self.path)
            .field("episode_count", &self.episode_count)
            .field("next_index", &self.next_index)
            .finish_non_exhaustive()
    }
}

/// Checks that a message's channel is CDR with the expected schema.
fn check_channel(channel: &mcap::Channel<'_>, type_name: &str, path: &Path) -> Result<()> {
    let schema_name = channel.schema.as_ref().map(|s| s.name.as_str());
    if !schema_name.is_some_and(|n| schema_name_matches(n, type_name)) {
        return Err(dataset_error(
            format!(
                "channel {} has type '{}', expected {type_name}",
                channel.topic,
                schema_name.unwrap_or("(no schema)")
            ),
            path,
        ));
    }
    if channel.message_encoding != MESSAGE_ENCODING {
        return Err(dataset_error(
            format!(
                "channel {} has message encoding '{}', expected {MESSAGE_ENCODING}",
                channel.topic, channel.message_encoding
            ),
            path,
        ));
    }
    Ok(())
}

/// Parses the `arcade` metadata record into the dataset facts and the
/// episode count.
fn parse_metadata(
    record: &std::collections::BTreeMap<String, String>,
    path: &Path,
) -> Result<(DatasetMeta, Option<usize>)> {
    if let Some(v) = record.get("format_version") {
        let supported: u32 = FORMAT_VERSION.parse().unwrap_or(1);
        match v.trim().parse::<u32>() {
            Ok(n) if n <= supported => {}
            Ok(n) => {
                return Err(dataset_error(
                    format!("dataset format version {n} is newer than this reader ({supported})"),
                    path,
                ));
            }
            Err(_) => {
                return Err(dataset_error(
                    format!("metadata 'format_version' is not a number ('{v}')"),
                    path,
                ));
            }
        }
    }
    let episodes = match record.get("episodes") {
        Some(v) => Some(v.trim().parse::<usize>().map_err(|_| {
            dataset_error(format!("metadata 'episodes' is not a count ('{v}')"), path)
        })?),
        None => None,
    };
    let mut fields = serde_json::Map::new();
    for (k, v) in record {
        if matches!(k.as_str(), "format_version" | "tool" | "episodes") {
            continue;
        }
        let value =
            serde_json::from_str(v).unwrap_or_else(|_| serde_json::Value::String(v.clone()));
        fields.insert(k.clone(), value);
    }
    let meta: DatasetMeta =
        serde_json::from_value(serde_json::Value::Object(fields)).map_err(|e| {
            dataset_error(
                format!("the '{METADATA_NAME}' metadata record is invalid ({e})"),
                path,
            )
        })?;
    Ok((meta, episodes))
}

/// Finds the `arcade` metadata record: through the summary's index, or by
/// scanning the top-level records (chunks are skipped, not decompressed).
fn find_metadata(
    map: &[u8],
    summary: Option<&mcap::Summary>,
    path: &Path,
) -> Result<Option<std::collections::BTreeMap<String, String>>> {
    if let Some(summary) = summary
        && !summary.metadata_indexes.is_empty()
    {
        return match summary
            .metadata_indexes
            .iter()
            .find(|i| i.name == METADATA_NAME)
        {
            Some(index) => mcap::read::metadata(map, index)
                .map(|m| Some(m.metadata))
                .map_err(|e| dataset_error(mcap_reason(&e), path)),
            None => Ok(None),
        };
    }
    let records =
        mcap::read::LinearReader::new(map).map_err(|e| dataset_error(mcap_reason(&e), path))?;
    for record in records {
        match record {
            Ok(mcap::records::Record::Metadata(m)) if m.name == METADATA_NAME => {
                return Ok(Some(m.metadata));
            }
            Ok(_) => {}
            Err(e) => return Err(dataset_error(mcap_reason(&e), path)),
        }
    }
    Ok(None)
}

fn stream_error(e: &mcap::McapError, path: &Path) -> Error {
    dataset_error(mcap_reason(e), path)
}

impl DatasetReader {
    /// Maps and checks `path`, and reads up to its first episode.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let mapped = map_mcap(&path)?;
        let options = mapped.stream_options();
        let map = Arc::new(mapped.map);
        let summary = mapped.summary;
        let record = find_metadata(&map, summary.as_ref(), &path)?;
        let (meta, mut episode_count) = match &record {
            Some(r) => {
                let (m, n) = parse_metadata(r, &path)?;
                (Some(m), n)
            }
            None => (None, None),
        };

        // The summary lists the channels: check the step topics up front.
        let episode_channel = summary.as_ref().and_then(|s| {
            s.channels
                .values()
                .find(|c| c.topic == TOPIC_EPISODE)
                .map(|c| c.id)
        });
        if let Some(s) = summary.as_ref().filter(|s| !s.channels.is_empty()) {
            if record.is_none() && episode_channel.is_none() {
                return Err(dataset_error(
                    format!(
                        "not an ARCADE dataset: no '{METADATA_NAME}' metadata and no {TOPIC_EPISODE} channel"
                    ),
                    &path,
                ));
            }
            let expect_steps = episode_count.is_none_or(|n| n > 0);
            for (topic, type_name) in STEP_TOPICS {
                match s.channels.values().find(|c| c.topic == topic) {
                    Some(c) => check_channel(c, type_name, &path)?,
                    None if expect_steps => {
                        return Err(dataset_error(format!("missing channel {topic}"), &path));
                    }
                    None => {}
                }
            }
        }
        if episode_count.is_none() {
            // Without metadata, count the episode messages from the statistics.
            let stats = summary.as_ref().and_then(|s| s.stats.as_ref());
            if let (Some(stats), Some(id)) = (stats, episode_channel) {
                episode_count = stats
                    .channel_message_counts
                    .get(&id)
                    .and_then(|&n| usize::try_from(n).ok());
            }
        }

        let messages = mcap::io::MessageReader::new_with_options(
            Cursor::new(SharedMap(map.clone())),
            options.clone(),
        );
        let mut reader = Self {
            path,
            meta: DatasetMeta {
                robot: String::new(),
                group: String::new(),
                joint_names: Vec::new(),
                task: None,
                beta: None,
                seed: None,
                extra: serde_json::Map::new(),
            },
            urdf: None,
            episode_count: episode_count.unwrap_or(0),
            messages,
            pending: None,
            next_index: 0,
            done: false,
        };
        reader.read_to_first_episode()?;
        match (meta, &reader.pending) {
            (Some(m), _) => reader.meta = m,
            (None, Some(first)) => {
                tracing::debug!(
                    "{}: no '{METADATA_NAME}' metadata; dataset facts taken from the first episode",
                    reader.path.display()
                );
                reader.meta.robot = first.meta.robot.clone();
                reader.meta.group = first.meta.group.clone();
                reader.meta.joint_names = first.joint_names.clone();
                reader.meta.task = first.meta.task.clone();
            }
            (None, None) => {
                return Err(dataset_error(
                    format!(
                        "not an ARCADE dataset: no '{METADATA_NAME}' metadata and no {TOPIC_EPISODE} messages"
                    ),
                    &reader.path,
                ));
            }
        }
        if episode_count.is_none() {
            // No metadata and no statistics: count the episodes (reads the file once).
            reader.episode_count = count_episodes(&SharedMap(map), options, &reader.path)?;
        }
        Ok(reader)
    }

    /// Reads messages up to the first `/arcade/episode` one, keeping the URDF.
    fn read_to_first_episode(&mut self) -> Result<()> {
        for msg in self.messages.by_ref() {
            let msg = msg.map_err(|e| stream_error(&e, &self.path))?;
            match msg.channel.topic.as_str() {
                TOPIC_EPISODE => {
                    self.pending = Some(parse_episode(&msg, 0, &self.path)?);
                    return Ok(());
                }
                TOPIC_ROBOT_DESCRIPTION if self.urdf.is_none() => {
                    check_channel(&msg.channel, StringMsg::TYPE_NAME, &self.path)?;
                    let text = StringMsg::decode(&msg.data).map_err(|e| {
                        dataset_error(
                            format!("bad {TOPIC_ROBOT_DESCRIPTION} message: {e}"),
                            &self.path,
                        )
                    })?;
                    self.urdf = Some(text.data);
                }
                topic @ (TOPIC_JOINT_STATES | TOPIC_EE_POSE | TOPIC_GRIPPER_CLOSED) => {
                    return Err(dataset_error(
                        format!("a {topic} message comes before any {TOPIC_EPISODE} message"),
                        &self.path,
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// The dataset facts (the `arcade` metadata record).
    pub fn meta(&self) -> &DatasetMeta {
        &self.meta
    }

    /// The robot description (URDF) from `/robot_description`, if the file has one.
    pub fn urdf(&self) -> Option<&str> {
        self.urdf.as_deref()
    }

    /// Number of episodes, from the metadata (or the summary's statistics).
    pub fn episode_count(&self) -> usize {
        self.episode_count
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn next_episode(&mut self) -> Result<Option<Demonstration>> {
        let Some(info) = self.pending.take() else {
            if self.next_index != self.episode_count {
                return Err(dataset_error(
                    format!(
                        "the file holds {} episodes but its metadata says {}",
                        self.next_index, self.episode_count
                    ),
                    &self.path,
                ));
            }
            return Ok(None);
        };
        let index = self.next_index;
        let mut partial = Partial::new(info, index);
        for msg in self.messages.by_ref() {
            let msg = msg.map_err(|e| stream_error(&e, &self.path))?;
            let topic = msg.channel.topic.as_str();
            match topic {
                TOPIC_EPISODE => {
                    self.pending = Some(parse_episode(&msg, index + 1, &self.path)?);
                    break;
                }
                TOPIC_JOINT_STATES => {
                    check_channel(&msg.channel, JointState::TYPE_NAME, &self.path)?;
                    let js = decode::<JointState>(&msg, index, &self.path)?;
                    partial
                        .push_joint_state(js)
                        .map_err(|r| partial.error(r, &self.path))?;
                }
                TOPIC_EE_POSE => {
                    check_channel(&msg.channel, PoseStamped::TYPE_NAME, &self.path)?;
                    let pose = decode::<PoseStamped>(&msg, index, &self.path)?;
                    partial
                        .push_pose(&pose)
                        .map_err(|r| partial.error(r, &self.path))?;
                }
                TOPIC_GRIPPER_CLOSED => {
                    check_channel(&msg.channel, BoolMsg::TYPE_NAME, &self.path)?;
                    let closed = decode::<BoolMsg>(&msg, index, &self.path)?;
                    partial
                        .push_gripper(closed.data)
                        .map_err(|r| partial.error(r, &self.path))?;
                }
                _ => {}
            }
        }
        let demo = partial.finish(&self.path)?;
        self.next_index += 1;
        Ok(Some(demo))
    }
}

impl Iterator for DatasetReader {
    type Item = Result<Demonstration>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_episode() {
            Ok(Some(demo)) => Some(Ok(demo)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

/// Counts the `/arcade/episode` messages (the slow path for files without
/// metadata or statistics).
fn count_episodes(
    map: &SharedMap,
    options: mcap::sans_io::LinearReaderOptions,
    path: &Path,
) -> Result<usize> {
    let messages = mcap::io::MessageReader::new_with_options(Cursor::new(map.clone()), options);
    let mut n = 0;
    for msg in messages {
        let msg = msg.map_err(|e| stream_error(&e, path))?;
        if msg.channel.topic == TOPIC_EPISODE {
            n += 1;
        }
    }
    Ok(n)
}

fn decode<M: RosMessage>(msg: &mcap::Message<'_>, episode: usize, path: &Path) -> Result<M> {
    M::decode(&msg.data).map_err(|e| {
        dataset_error(
            format!(
                "episode {episode}: bad {} message at log time {} ns: {e}",
                msg.channel.topic, msg.log_time
            ),
            path,
        )
    })
}

fn parse_episode(
    msg: &mcap::Message<'_>,
    expected_index: usize,
    path: &Path,
) -> Result<EpisodeInfo> {
    check_channel(&msg.channel, StringMsg::TYPE_NAME, path)?;
    let text = decode::<StringMsg>(msg, expected_index, path)?;
    let mut info: EpisodeInfo = serde_json::from_str(&text.data).map_err(|e| {
        dataset_error(
            format!(
                "episode {expected_index}: {TOPIC_EPISODE} message is not valid episode JSON ({e})"
            ),
            path,
        )
    })?;
    info.start_time_ns.get_or_insert(msg.log_time);
    if info.index != expected_index {
        return Err(dataset_error(
            format!(
                "episode {} ('{}') found where episode {expected_index} was expected (episodes missing or out of order)",
                info.index, info.meta.id
            ),
            path,
        ));
    }
    Ok(info)
}

/// One episode being collected.
struct Partial {
    info: EpisodeInfo,
    index: usize,
    /// The episode's start (ns).
    start_ns: u64,
    /// The names a `/joint_states` message must carry.
    names: Vec<String>,
    stamps: Vec<u64>,
    times_s: Vec<f64>,
    joints: Vec<Vec<f64>>,
    fingers: Vec<f64>,
    pose_stamps: Vec<u64>,
    poses: Vec<Transform>,
    gripper: Vec<bool>,
}

impl Partial {
    fn new(info: EpisodeInfo, index: usize) -> Self {
        let mut names = info.joint_names.clone();
        if info.has_finger_opening {
            names.extend(FINGER_JOINTS.iter().map(|s| (*s).to_owned()));
        }
        // `length` comes from the file: cap the reservation.
        let cap = info.length.min(1 << 16);
        Self {
            names,
            index,
            start_ns: info.start_time_ns.unwrap_or(0),
            stamps: Vec::with_capacity(cap),
            times_s: Vec::with_capacity(cap),
            joints: Vec::with_capacity(cap),
            fingers: Vec::new(),
            pose_stamps: Vec::with_capacity(cap),
            poses: Vec::with_capacity(cap),
            gripper: Vec::with_capacity(cap),
            info,
        }
    }

    fn error(&self, reason: String, path: &Path) -> Error {
        dataset_error(
            format!("episode {} ('{}'): {reason}", self.index, self.info.meta.id),
            path,
        )
    }

    fn check_room(&self, have: usize, topic: &str) -> std::result::Result<(), String> {
        if have >= self.info.length {
            return Err(format!(
                "more {topic} messages than its length {}",
                self.info.length
            ));
        }
        Ok(())
    }

    fn stamp_ns(
        &self,
        stamp: super::messages::Time,
        topic: &str,
        step: usize,
    ) -> std::result::Result<u64, String> {
        match stamp.to_ns() {
            Some(ns) if ns >= self.start_ns => Ok(ns),
            _ => Err(format!(
                "{topic} step {step} is stamped {}.{:09} s, before the episode start {} ns",
                stamp.sec, stamp.nanosec, self.start_ns
            )),
        }
    }

    fn push_joint_state(&mut self, js: JointState) -> std::result::Result<(), String> {
        let step = self.joints.len();
        self.check_room(step, TOPIC_JOINT_STATES)?;
        if js.name != self.names {
            return Err(format!(
                "{TOPIC_JOINT_STATES} step {step} has joints [{}], expected [{}]",
                js.name.join(", "),
                self.names.join(", ")
            ));
        }
        if js.position.len() != js.name.len() {
            return Err(format!(
                "{TOPIC_JOINT_STATES} step {step} has {} positions for {} joints",
                js.position.len(),
                js.name.len()
            ));
        }
        let ns = self.stamp_ns(js.header.stamp, TOPIC_JOINT_STATES, step)?;
        self.stamps.push(ns);
        self.times_s.push(ns_to_seconds(ns - self.start_ns));
        let mut position = js.position;
        if self.info.has_finger_opening {
            // The last two are the fingers, each half the opening.
            let right = position.pop().unwrap_or(0.0);
            let left = position.pop().unwrap_or(0.0);
            self.fingers.push(left + right);
        }
        self.joints.push(position);
        Ok(())
    }

    fn push_pose(&mut self, msg: &PoseStamped) -> std::result::Result<(), String> {
        let step = self.poses.len();
        self.check_room(step, TOPIC_EE_POSE)?;
        let ns = self.stamp_ns(msg.header.stamp, TOPIC_EE_POSE, step)?;
        let p = &msg.pose.position;
        let o = &msg.pose.orientation;
        let values = [p.x, p.y, p.z, o.x, o.y, o.z, o.w];
        if values.iter().any(|v| !v.is_finite()) {
            return Err(format!("end-effector pose at step {step} is not finite"));
        }
        let norm = (o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w).sqrt();
        if norm < 1e-6 {
            return Err(format!(
                "end-effector orientation at step {step} is not a rotation (quaternion norm {norm:.3e})"
            ));
        }
        let q = UnitQuaternion::from_quaternion(NaQuaternion::new(o.w, o.x, o.y, o.z));
        self.poses.push(Transform {
            rot: *q.to_rotation_matrix().matrix(),
            trans: Vector3::new(p.x, p.y, p.z),
        });
        self.pose_stamps.push(ns);
        Ok(())
    }

    fn push_gripper(&mut self, closed: bool) -> std::result::Result<(), String> {
        self.check_room(self.gripper.len(), TOPIC_GRIPPER_CLOSED)?;
        self.gripper.push(closed);
        Ok(())
    }

    fn finish(self, path: &Path) -> Result<Demonstration> {
        let n = self.info.length;
        for (topic, have) in [
            (TOPIC_JOINT_STATES, self.joints.len()),
            (TOPIC_EE_POSE, self.poses.len()),
            (TOPIC_GRIPPER_CLOSED, self.gripper.len()),
        ] {
            if have != n {
                return Err(self.error(
                    format!("{have} {topic} messages, expected its length {n}"),
                    path,
                ));
            }
        }
        if let Some(step) = (0..n).find(|&i| self.stamps.get(i) != self.pose_stamps.get(i)) {
            return Err(self.error(
                format!("{TOPIC_EE_POSE} step {step} is not stamped like {TOPIC_JOINT_STATES} step {step}"),
                path,
            ));
        }
        let demo = Demonstration {
            meta: self.info.meta.clone(),
            joint_names: self.info.joint_names.clone(),
            times_s: self.times_s,
            joints: self.joints,
            ee_poses: self.poses,
            gripper_closed: self.gripper,
            finger_opening_m: self.info.has_finger_opening.then_some(self.fingers),
        };
        demo.validate()
            .map_err(|e| dataset_error(format!("episode {}: {e}", self.index), path))?;
        Ok(demo)
    }
}

/// Reads a whole dataset file into memory (see [`DatasetReader`]).
pub fn read_dataset(path: impl AsRef<Path>) -> Result<Dataset> {
    let reader = DatasetReader::open(path)?;
    let meta = reader.meta().clone();
    let urdf = reader.urdf().map(str::to_owned);
    let episodes = reader.collect::<Result<Vec<_>>>()?;
    Ok(Dataset {
        meta,
        urdf,
        episodes,
    })
}

//! Streaming writer of ARCADE dataset files (layout: [`super`]).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::records::MessageHeader;

use super::file::{AtomicOutput, create_ros2_writer, dataset_error};
use super::messages::{
    BoolMsg, Header, JointState, Point, Pose, PoseStamped, Quaternion, RosMessage, StringMsg, Time,
};
use super::{
    DEFAULT_BASE_FRAME, EPISODE_GAP_NS, EpisodeInfo, FINGER_JOINTS, FIRST_EPISODE_START_NS,
    FORMAT_VERSION, MESSAGE_ENCODING, METADATA_NAME, SCHEMA_ENCODING, TOPIC_EE_POSE, TOPIC_EPISODE,
    TOPIC_GRIPPER_CLOSED, TOPIC_JOINT_STATES, TOPIC_ROBOT_DESCRIPTION, seconds_to_ns,
};
use crate::demo::{Dataset, DatasetMeta, Demonstration};
use crate::error::{Error, Result};

type McapWriter = mcap::Writer<BufWriter<File>>;

/// Channel ids of the per-episode topics.
#[derive(Clone, Copy, Debug)]
struct Channels {
    episode: u16,
    joint_states: u16,
    ee_pose: u16,
    gripper_closed: u16,
}

/// Writes an ARCADE dataset one episode at a time.
///
/// The file appears at its path only when [`finish`](Self::finish) succeeds:
/// until then it is written to `.<name>.tmp-<pid>` in the same directory,
/// which is fsynced and renamed into place (replacing any older file) by
/// `finish`. A writer dropped without `finish` (an error, a panic, an
/// abandoned run) removes its temporary file and leaves no partial output.
///
/// ```no_run
/// # fn demo(meta: &arcade_core::demo::DatasetMeta, episodes: &[arcade_core::demo::Demonstration])
/// # -> arcade_core::Result<()> {
/// use arcade_core::mcap_io::DatasetWriter;
/// let mut w = DatasetWriter::create("out.mcap", meta, None)?;
/// for e in episodes {
///     w.write_episode(e)?;
/// }
/// w.finish()?;
/// # Ok(()) }
/// ```
pub struct DatasetWriter {
    /// `None` only after `finish` took it.
    writer: Option<McapWriter>,
    /// `None` only after `finish` committed it.
    output: Option<AtomicOutput>,
    meta: DatasetMeta,
    base_frame: String,
    channels: Channels,
    sequences: [u32; 4],
    next_start_ns: u64,
    episodes: usize,
}

impl std::fmt::Debug for DatasetWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DatasetWriter")
            .field(
                "path",
                &self.output.as_ref().map(|o| o.final_path().to_path_buf()),
            )
            .field("episodes", &self.episodes)
            .field("base_frame", &self.base_frame)
            .finish_non_exhaustive()
    }
}

/// The name of the URDF's root link, if the text parses.
fn urdf_root_link(urdf: &str) -> Option<String> {
    let robot = urdf_rs::read_from_string(urdf).ok()?;
    let children: std::collections::HashSet<&str> =
        robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    robot
        .links
        .iter()
        .find(|l| !children.contains(l.name.as_str()))
        .map(|l| l.name.clone())
}

/// The `arcade` metadata record: each [`DatasetMeta`] field as JSON text, plus
/// `format_version`, `tool` and `episodes`.
pub(crate) fn metadata_record(
    meta: &DatasetMeta,
    episodes: usize,
) -> Result<BTreeMap<String, String>> {
    let value = serde_json::to_value(meta).map_err(|e| Error::InvalidArgument {
        what: "dataset metadata".into(),
        reason: format!("cannot serialise it to JSON ({e})"),
    })?;
    let mut map = BTreeMap::new();
    if let serde_json::Value::Object(fields) = value {
        for (k, v) in fields {
            map.insert(k, v.to_string());
        }
    }
    map.insert("format_version".into(), FORMAT_VERSION.into());
    map.insert(
        "tool".into(),
        format!("arcade {}", env!("CARGO_PKG_VERSION")),
    );
    map.insert("episodes".into(), episodes.to_string());
    Ok(map)
}

impl DatasetWriter {
    /// Starts a dataset at `path`; `urdf` (the robot description) is written
    /// on `/robot_description` when given. The end-effector poses' frame is
    /// the URDF's root link, or `base_link` without a URDF.
    pub fn create(path: impl AsRef<Path>, meta: &DatasetMeta, urdf: Option<&str>) -> Result<Self> {
        let base_frame = urdf
            .and_then(urdf_root_link)
            .unwrap_or_else(|| DEFAULT_BASE_FRAME.to_owned());
        Self::create_with_base_frame(path, meta, urdf, &base_frame)
    }

    /// Like [`create`](Self::create), with the frame of the end-effector poses
    /// given (the planning group's base link).
    pub fn create_with_base_frame(
        path: impl AsRef<Path>,
        meta: &DatasetMeta,
        urdf: Option<&str>,
        base_frame: &str,
    ) -> Result<Self> {
        let path = path.as_ref();
        if let Some(beta) = meta.beta
            && !beta.is_finite()
        {
            return Err(Error::InvalidArgument {
                what: "dataset metadata".into(),
                reason: format!("beta is not finite ({beta})"),
            });
        }
        // Fail on bad metadata before creating anything.
        metadata_record(meta, 0)?;
        let (output, mut writer) = create_ros2_writer(path)?;
        let mut add = |topic: &str, type_name: &str, schema: &str| -> Result<u16> {
            let schema_id = writer
                .add_schema(type_name, SCHEMA_ENCODING, schema.as_bytes())
                .map_err(|e| write_error(e, path))?;
            writer
                .add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(|e| write_error(e, path))
        };
        let robot_description = match urdf {
            Some(_) => Some(add(
                TOPIC_ROBOT_DESCRIPTION,
                StringMsg::TYPE_NAME,
                StringMsg::SCHEMA_TEXT,
            )?),
            None => None,
        };
        let channels = Channels {
            episode: add(TOPIC_EPISODE, StringMsg::TYPE_NAME, StringMsg::SCHEMA_TEXT)?,
            joint_states: add(
                TOPIC_JOINT_STATES,
                JointState::TYPE_NAME,
                JointState::SCHEMA_TEXT,
            )?,
            ee_pose: add(
                TOPIC_EE_POSE,
                PoseStamped::TYPE_NAME,
                PoseStamped::SCHEMA_TEXT,
            )?,
            gripper_closed: add(
                TOPIC_GRIPPER_CLOSED,
                BoolMsg::TYPE_NAME,
                BoolMsg::SCHEMA_TEXT,
            )?,
        };
        if let (Some(channel_id), Some(text)) = (robot_description, urdf) {
            let data = StringMsg {
                data: text.to_owned(),
            }
            .encode()?;
            writer
                .write_to_known_channel(
                    &MessageHeader {
                        channel_id,
                        sequence: 0,
                        log_time: FIRST_EPISODE_START_NS,
                        publish_time: FIRST_EPISODE_START_NS,
                    },
                    &data,
                )
                .map_err(|e| write_error(e, path))?;
        }
        Ok(Self {
            writer: Some(writer),
            output: Some(output),
            meta: meta.clone(),
            base_frame: base_frame.to_owned(),
            channels,
            sequences: [0; 4],
            next_start_ns: FIRST_EPISODE_START_NS,
            episodes: 0,
        })
    }

    /// The frame id of the end-effector poses.
    pub fn base_frame(&self) -> &str {
        &self.base_frame
    }

    /// Episodes written so far.
    pub fn episode_count(&self) -> usize {
        self.episodes
    }

    fn path(&self) -> &Path {
        match &self.output {
            Some(o) => o.final_path(),
            None => Path::new(""),
        }
    }

    /// Appends one episode. It must pass [`Demonstration::validate`], start
    /// at `times_s[0] >= 0`, have steps at least 1 ns apart, and not list the
    /// finger joints among its joints when it carries a finger opening.
    /// A rejected episode leaves the writer usable; an I/O error does not.
    pub fn write_episode(&mut self, demo: &Demonstration) -> Result<()> {
        demo.validate()?;
        let bad = |reason: String| Error::InvalidArgument {
            what: format!("demonstration '{}'", demo.meta.id),
            reason,
        };
        let start_ns = self.next_start_ns;
        let mut stamps = Vec::with_capacity(demo.len());
        for (i, &t) in demo.times_s.iter().enumerate() {
            if t < 0.0 {
                return Err(bad(format!(
                    "step {i} has a negative time ({t} s); times start at >= 0"
                )));
            }
            let ns = seconds_to_ns(t)
                .and_then(|d| start_ns.checked_add(d))
                .ok_or_else(|| bad(format!("time {t} s at step {i} is too large")))?;
            let stamp = Time::from_ns(ns)
                .map_err(|_| bad(format!("time {t} s at step {i} is too large")))?;
            if let Some(&(prev, _)) = stamps.last()
                && ns <= prev
            {
                return Err(bad(format!(
                    "steps {} and {i} are less than 1 ns apart ({} s, {t} s)",
                    i - 1,
                    demo.times_s[i - 1]
                )));
            }
            stamps.push((ns, stamp));
        }
        let has_finger_opening = demo.finger_opening_m.is_some();
        let mut names = demo.joint_names.clone();
        if has_finger_opening {
            if let Some(f) = FINGER_JOINTS
                .iter()
                .find(|f| demo.joint_names.iter().any(|n| n == *f))
            {
                return Err(bad(format!(
                    "joint '{f}' is among its joints and it also has a finger opening"
                )));
            }
            names.extend(FINGER_JOINTS.iter().map(|s| (*s).to_owned()));
        }
        let info = EpisodeInfo {
            meta: demo.meta.clone(),
            joint_names: demo.joint_names.clone(),
            length: demo.len(),
            index: self.episodes,
            has_finger_opening,
            base_frame: self.base_frame.clone(),
            start_time_ns: Some(start_ns),
        };
        let json = serde_json::to_string(&info)
            .map_err(|e| bad(format!("cannot serialise its metadata ({e})")))?;
        let channels = self.channels;
        self.put(
            channels.episode,
            0,
            start_ns,
            &StringMsg { data: json }.encode()?,
        )?;

        let mut joint_state = JointState {
            header: Header::default(),
            name: names,
            position: Vec::with_capacity(demo.dof() + 2),
            velocity: Vec::new(),
            effort: Vec::new(),
        };
        let mut pose = PoseStamped {
            header: Header {
                stamp: Time::default(),
                frame_id: self.base_frame.clone(),
            },
            pose: Pose::default(),
        };
        for (i, &(ns, stamp)) in stamps.iter().enumerate() {
            joint_state.header.stamp = stamp;
            joint_state.position.clear();
            joint_state.position.extend_from_slice(&demo.joints[i]);
            if let Some(opening) = demo.finger_opening_m.as_ref().and_then(|f| f.get(i)) {
                joint_state
                    .position
                    .extend_from_slice(&[opening / 2.0, opening / 2.0]);
            }
            self.put(channels.joint_states, 1, ns, &joint_state.encode()?)?;

            let p = &demo.ee_poses[i];
            let [w, x, y, z] = p.quat_wxyz();
            pose.header.stamp = stamp;
            pose.pose = Pose {
                position: Point {
                    x: p.trans.x,
                    y: p.trans.y,
                    z: p.trans.z,
                },
                orientation: Quaternion { x, y, z, w },
            };
            self.put(channels.ee_pose, 2, ns, &pose.encode()?)?;

            let closed = BoolMsg {
                data: demo.gripper_closed[i],
            };
            self.put(channels.gripper_closed, 3, ns, &closed.encode()?)?;
        }
        let end_ns = stamps.last().map_or(start_ns, |&(ns, _)| ns);
        self.next_start_ns = end_ns.saturating_add(EPISODE_GAP_NS);
        self.episodes += 1;
        Ok(())
    }

    fn put(&mut self, channel_id: u16, counter: usize, log_time: u64, data: &[u8]) -> Result<()> {
        let sequence = self.sequences.get(counter).copied().unwrap_or(0);
        if let Some(s) = self.sequences.get_mut(counter) {
            *s = s.wrapping_add(1);
        }
        let header = MessageHeader {
            channel_id,
            sequence,
            log_time,
            publish_time: log_time,
        };
        let result = match self.writer.as_mut() {
            Some(w) => w.write_to_known_channel(&header, data),
            None => Err(mcap::McapError::AttemptedWriteAfterFailure),
        };
        result.map_err(|e| write_error(e, self.path()))
    }

    /// The dataset facts, to update before [`finish`](Self::finish) writes
    /// them (e.g. counts known only at the end of a run).
    pub fn meta_mut(&mut self) -> &mut DatasetMeta {
        &mut self.meta
    }

    /// Writes the `arcade` metadata record and the summary, fsyncs, and
    /// renames the file into place.
    pub fn finish(mut self) -> Result<()> {
        let path = self.path().to_path_buf();
        let record = mcap::records::Metadata {
            name: METADATA_NAME.to_owned(),
            metadata: metadata_record(&self.meta, self.episodes)?,
        };
        let (Some(mut writer), Some(output)) = (self.writer.take(), self.output.take()) else {
            return Err(dataset_error("the writer was already finished", &path));
        };
        writer
            .write_metadata(&record)
            .map_err(|e| write_error(e, &path))?;
        writer.finish().map_err(|e| write_error(e, &path))?;
        output.commit(writer.into_inner())
    }
}

impl Drop for DatasetWriter {
    fn drop(&mut self) {
        // Unfinished: give the file back without writing a summary; dropping
        // `output` then removes the temporary file.
        if let Some(w) = self.writer.take() {
            drop(w.into_inner());
        }
    }
}

/// Maps an `mcap` write error to this crate's error.
pub(crate) fn write_error(e: mcap::McapError, path: &Path) -> Error {
    match e {
        mcap::McapError::Io(source) => Error::Io {
            action: "write",
            path: path.to_path_buf(),
            source,
        },
        other => dataset_error(format!("cannot write MCAP data ({other})"), path),
    }
}

/// Writes `dataset` to `path` (see [`DatasetWriter`]).
pub fn write_dataset(path: impl AsRef<Path>, dataset: &Dataset) -> Result<()> {
    let mut w = DatasetWriter::create(path, &dataset.meta, dataset.urdf.as_deref())?;
    for e in &dataset.episodes {
        w.write_episode(e)?;
    }
    w.finish()
}

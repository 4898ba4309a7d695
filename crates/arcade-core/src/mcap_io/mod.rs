//! ARCADE datasets and ROS 2 bags as MCAP files (ROS 2 profile, CDR messages).
//!
//! The files open unchanged in the official readers (Python `mcap` with
//! `mcap-ros2-support`, rosbag2's MCAP storage plugin, Foxglove).
//!
//! - [`DatasetWriter`] / [`write_dataset`]: stream episodes into a dataset
//!   file, atomically (a temporary file renamed into place on `finish`);
//! - [`DatasetReader`] / [`read_dataset`]: map a dataset file and iterate its
//!   episodes one at a time;
//! - [`read_joint_state_bag`] / [`write_joint_state_bag`]: plain rosbag2
//!   recordings of `/joint_states` (kinesthetic teaching on a robot);
//! - [`cdr`] and [`messages`]: the CDR codec and the ROS 2 message types.
//!
//! # Layout of a dataset file (format version 1; `docs/mcap_layout.md`)
//!
//! Header profile `ros2`; every channel has message encoding `cdr` and a schema
//! of encoding `ros2msg` (full dependency text). Channels:
//!
//! | topic | type | messages |
//! |---|---|---|
//! | `/robot_description` | `std_msgs/msg/String` | the URDF, once, at t = 1 s, if known |
//! | `/arcade/episode` | `std_msgs/msg/String` | JSON [`EpisodeInfo`], one at each episode's start |
//! | `/joint_states` | `sensor_msgs/msg/JointState` | one per step |
//! | `/arcade/ee_pose` | `geometry_msgs/msg/PoseStamped` | one per step, in the base frame |
//! | `/arcade/gripper_closed` | `std_msgs/msg/Bool` | one per step, true = closed |
//!
//! - `/joint_states`: `name` is the episode's joint names, followed by
//!   `l_gripper_finger_joint` and `r_gripper_finger_joint` when the finger
//!   opening is known (each finger = opening / 2, so opening = left + right);
//!   `position` accordingly; `velocity` and `effort` empty; `frame_id` empty.
//! - `/arcade/ee_pose`: `frame_id` is the base frame (the URDF's root link, or
//!   `base_link`; also `base_frame` in the episode JSON); the orientation is
//!   the unit quaternion of the rotation with w >= 0.
//! - Time: log time = publish time = header stamp. Episode 0 starts at
//!   t = 1 s; episode k starts 1 s after the last step of episode k - 1; step
//!   i of an episode is at `start + round(times_s[i] * 1e9)` ns. Reading gives
//!   `times_s[i] = (stamp - start) / 1e9`, within 0.5 ns of the value written
//!   (for episodes shorter than 2^53 ns, about 104 days). Steps must be at
//!   least 1 ns apart and `times_s[0] >= 0`.
//! - Metadata record `arcade`: each [`DatasetMeta`](crate::demo::DatasetMeta)
//!   field as JSON text (`robot` = `"fetch"` with its quotes, `beta` =
//!   `0.95` or `null`, ...), plus `format_version` = `1`, `tool` =
//!   `arcade <version>` and `episodes` = the count. It is written at the end
//!   of the data section.
//! - Chunks are zstd-compressed; the summary has the schemas, channels,
//!   Statistics, chunk and metadata indexes, and a summary offset section.
//!
//! Messages are written in log-time order and the reader reads them in file
//! order: each step message belongs to the last `/arcade/episode` message
//! before it. Messages on other topics are skipped.
//!
//! ```no_run
//! # fn main() -> arcade_core::Result<()> {
//! use arcade_core::mcap_io::DatasetReader;
//! let mut reader = DatasetReader::open("dataset.mcap")?;
//! println!("{} episodes of {}", reader.episode_count(), reader.meta().robot);
//! for episode in &mut reader {
//!     let episode = episode?;
//!     println!("{}: {} steps", episode.meta.id, episode.len());
//! }
//! # Ok(()) }
//! ```

pub mod bag;
pub mod cdr;
mod file;
pub mod messages;
pub mod reader;
pub mod writer;

use serde::{Deserialize, Serialize};

use crate::demo::DemoMeta;

pub use bag::{JointStateSample, StringMessage, read_joint_state_bag, write_joint_state_bag};
pub use reader::{DatasetReader, read_dataset};
pub use writer::{DatasetWriter, write_dataset};

/// Header profile of every file written.
pub const PROFILE: &str = "ros2";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";
/// Schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The URDF, once.
pub const TOPIC_ROBOT_DESCRIPTION: &str = "/robot_description";
/// Episode facts (JSON [`EpisodeInfo`]), one per episode.
pub const TOPIC_EPISODE: &str = "/arcade/episode";
/// Joint values, one message per step.
pub const TOPIC_JOINT_STATES: &str = "/joint_states";
/// End-effector pose, one message per step.
pub const TOPIC_EE_POSE: &str = "/arcade/ee_pose";
/// Binary gripper state, one message per step.
pub const TOPIC_GRIPPER_CLOSED: &str = "/arcade/gripper_closed";
/// Name of the dataset-level metadata record.
pub const METADATA_NAME: &str = "arcade";
/// Value of the `format_version` metadata key.
pub const FORMAT_VERSION: &str = "1";
/// The finger joints appended to `/joint_states` when the opening is known.
pub const FINGER_JOINTS: [&str; 2] = ["l_gripper_finger_joint", "r_gripper_finger_joint"];
/// Frame of the end-effector poses when no URDF says otherwise.
pub const DEFAULT_BASE_FRAME: &str = "base_link";
/// Log time of the first episode's start (1 s).
pub const FIRST_EPISODE_START_NS: u64 = 1_000_000_000;
/// Gap between the last step of an episode and the next episode's start (1 s).
pub const EPISODE_GAP_NS: u64 = 1_000_000_000;

/// The JSON on `/arcade/episode`: the [`DemoMeta`] fields (flattened) and the
/// facts needed to read the episode's steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeInfo {
    /// The episode's metadata, its fields at the top level of the JSON object.
    #[serde(flatten)]
    pub meta: DemoMeta,
    /// The group's joint names (without the finger joints).
    pub joint_names: Vec<String>,
    /// Number of steps.
    pub length: usize,
    /// Episode number in the file, from 0.
    pub index: usize,
    /// Whether `/joint_states` carries the two finger joints (absent: false).
    #[serde(default)]
    pub has_finger_opening: bool,
    /// Frame id of the `/arcade/ee_pose` messages (absent: `base_link`).
    #[serde(default = "default_base_frame")]
    pub base_frame: String,
    /// The episode's start (ns): step times are stamps minus this. ARCADE
    /// always writes it; when absent, the log time of the episode message.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_time_ns: Option<u64>,
}

fn default_base_frame() -> String {
    DEFAULT_BASE_FRAME.to_owned()
}

/// Largest step offset (ns) that converts to and from seconds within 1 ns.
const MAX_OFFSET_NS: f64 = 9_007_199_254_740_992.0; // 2^53

/// `round(t * 1e9)` as an integer, `None` when negative, not finite or
/// beyond 2^53 ns.
pub(crate) fn seconds_to_ns(t: f64) -> Option<u64> {
    let ns = (t * 1e9).round();
    if (0.0..=MAX_OFFSET_NS).contains(&ns) {
        Some(ns as u64)
    } else {
        None
    }
}

/// Seconds from an integer nanosecond offset.
pub(crate) fn ns_to_seconds(ns: u64) -> f64 {
    ns as f64 / 1e9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_conversions_are_within_half_a_nanosecond() {
        for t in [
            0.0,
            1e-9,
            0.1,
            1.0 / 3.0,
            12.345_678_9,
            3_600.000_000_1,
            86_400.0 * 30.0 + 0.7,
        ] {
            let back = seconds_to_ns(t).map(ns_to_seconds);
            assert!(
                back.is_some_and(|b| (b - t).abs() <= 0.5e-9 + t * 1e-16),
                "{t}"
            );
        }
        assert_eq!(seconds_to_ns(-1.0), None);
        assert_eq!(seconds_to_ns(f64::NAN), None);
        assert_eq!(seconds_to_ns(1e10), None);
    }
}

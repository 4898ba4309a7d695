//! Live AR collection: the robot side of the headset loop (the paper's step 1).
//!
//! A user wearing a headset moves their hand; the headset streams the palm pose; we answer
//! each pose with the arm configuration that puts the gripper there (IK seeded with the
//! previous answer, so the digital twin drawn at the hand moves smoothly and never jumps), and
//! record tau_AR = {(p_i, j_i, g_i)} at the incoming rate.
//!
//! - [`rostcp`]: the server side of Unity's ROS-TCP-Endpoint protocol (v0.7.0, ROS 1
//!   serialisation), which ARCADE's published HoloLens 2 app speaks: it publishes
//!   `/relaxed_ik/ee_pose_goals` and subscribes to `/relaxed_ik/joint_angle_solutions`.
//! - [`session`] and [`teleop`]: what the transports share: the IK worker, goal to answer,
//!   gripper, recording, saving.
//! - [`frame`], [`ros1`]: the wire formats.
//!
//! # Topics (ROS-TCP)
//! | topic | type | direction | meaning |
//! |---|---|---|---|
//! | `/relaxed_ik/ee_pose_goals` | `relaxed_ik_ros1/EEPoseGoals` | in | the right palm's pose in the robot base frame (the first pose is used) |
//! | `/relaxed_ik/joint_angle_solutions` | `sensor_msgs/JointState` | out | the answer to each goal: the group's joints in order; the header carries the goal's seq and stamp |
//! | `/arcade/pinch` | `std_msgs/Float32` | in | thumb-index distance (m): closes the gripper below `close_below_m`, opens it above `open_above_m` |
//! | `/arcade/gripper` | `std_msgs/Bool` | in | the gripper state directly (true = closed), for clients without a pinch |
//! | `/arcade/record` | `std_msgs/String` | in | `start`, `stop`, `discard` or `save` (the same as the terminal keys) |
//! | `/arcade/ik_status` | `std_msgs/String` | out | JSON per answer: `seq`, `outcome` (`pose`, `position_only`, `limited`, `unreachable`), `position_error_m`, `latency_us` |
//! | `/arcade/status` | `std_msgs/String` | out | JSON whenever the recording changes: `recording`, `samples`, `seconds`, `saved_episodes` |

pub mod frame;
pub mod ros1;
pub mod rostcp;
pub mod session;
pub mod teleop;
pub mod webxr;

pub use rostcp::{RosTcpOptions, RosTcpServer};
pub use session::{Goal, Session, SessionHandle, Sink};
pub use teleop::{Command, CommandReply, GoalFrame, Status, TeleopOptions};
pub use webxr::{WebXrOptions, WebXrServer};

/// Errors of the collection servers.
#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    /// A frame broke the protocol (the connection is closed after reporting it).
    #[error("malformed frame: {0}")]
    Frame(String),
    /// A message payload could not be decoded.
    #[error("malformed {message_type}: {reason}")]
    Message {
        /// The ROS message type.
        message_type: String,
        /// What is wrong.
        reason: String,
    },
    /// A system command could not be understood.
    #[error("bad system command {command}: {reason}")]
    Command {
        /// The command.
        command: String,
        /// What is wrong.
        reason: String,
    },
    /// A socket error.
    #[error("network error: {0}")]
    Io(String),
    /// Bad settings or a failed save.
    #[error(transparent)]
    Core(#[from] arcade_core::Error),
    /// Bad settings or a failed save.
    #[error(transparent)]
    Plan(#[from] arcade_plan::Error),
    /// The page server could not start.
    #[error(transparent)]
    Serve(#[from] crate::Error),
    /// A command that does not apply now (e.g. save with nothing recorded).
    #[error("{0}")]
    State(String),
}

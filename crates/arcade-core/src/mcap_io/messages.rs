//! The ROS 2 messages ARCADE reads and writes, with their `ros2msg` schema texts.
//!
//! Each type implements [`RosMessage`]: its full type name (with `/msg/`), the
//! schema text an MCAP `Schema` record carries (the root `.msg` text, then for
//! each dependency a line of 80 `=`, a line `MSG: pkg/msg/Type` and that
//! type's text, depth first, each type once), and a CDR encoder and decoder
//! ([`super::cdr`]).
//!
//! ```
//! use arcade_core::mcap_io::messages::{RosMessage, StringMsg};
//! let msg = StringMsg { data: "hi".into() };
//! let bytes = msg.encode().unwrap();
//! assert_eq!(bytes, [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
//! assert_eq!(StringMsg::decode(&bytes).unwrap(), msg);
//! ```

use super::cdr::{CdrReader, CdrWriter};
use crate::error::{Error, Result};

macro_rules! separator {
    () => {
        "================================================================================\n"
    };
}

macro_rules! time_msg {
    () => {
        "int32 sec\nuint32 nanosec\n"
    };
}

macro_rules! header_msg {
    () => {
        "builtin_interfaces/Time stamp\nstring frame_id\n"
    };
}

macro_rules! point_msg {
    () => {
        "float64 x\nfloat64 y\nfloat64 z\n"
    };
}

macro_rules! quaternion_msg {
    () => {
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
    };
}

macro_rules! pose_msg {
    () => {
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
    };
}

/// The separator line between a schema's dependencies: 80 `=` and a newline.
pub const SCHEMA_SEPARATOR: &str = separator!();

/// A ROS 2 message type with its schema and CDR codec.
pub trait RosMessage: Sized {
    /// Full type name, e.g. `sensor_msgs/msg/JointState`.
    const TYPE_NAME: &'static str;
    /// The `ros2msg` schema text, dependencies included.
    const SCHEMA_TEXT: &'static str;

    /// Appends the fields to a CDR writer (no header).
    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()>;

    /// Reads the fields from a CDR reader.
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self>;

    /// The CDR encoding of the message, encapsulation header included.
    fn encode(&self) -> Result<Vec<u8>> {
        let mut w = CdrWriter::new();
        self.write_cdr(&mut w)?;
        Ok(w.into_bytes())
    }

    /// Decodes a CDR message (with its encapsulation header).
    fn decode(bytes: &[u8]) -> Result<Self> {
        let mut r = CdrReader::new(bytes)?;
        Self::read_cdr(&mut r)
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, in `0..1_000_000_000`.
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds since the epoch; fails past `i32::MAX` seconds (year 2038).
    pub fn from_ns(ns: u64) -> Result<Self> {
        let sec = i32::try_from(ns / 1_000_000_000).map_err(|_| Error::InvalidArgument {
            what: "time stamp".into(),
            reason: format!("{ns} ns does not fit builtin_interfaces/Time (int32 seconds)"),
        })?;
        // The remainder is below 1e9, so it fits a u32.
        let nanosec = (ns % 1_000_000_000) as u32;
        Ok(Self { sec, nanosec })
    }

    /// Nanoseconds since the epoch; `None` for negative times.
    pub fn to_ns(self) -> Option<u64> {
        let ns = i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec);
        u64::try_from(ns).ok()
    }

    /// Whether both fields are zero (an unset stamp).
    pub fn is_zero(self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

impl RosMessage for Time {
    const TYPE_NAME: &'static str = "builtin_interfaces/msg/Time";
    const SCHEMA_TEXT: &'static str = time_msg!();

    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()> {
        w.write_i32(self.sec);
        w.write_u32(self.nanosec);
        Ok(())
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            sec: r.read_i32()?,
            nanosec: r.read_u32()?,
        })
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Header {
    /// Time stamp.
    pub stamp: Time,
    /// Coordinate frame.
    pub frame_id: String,
}

impl RosMessage for Header {
    const TYPE_NAME: &'static str = "std_msgs/msg/Header";
    const SCHEMA_TEXT: &'static str = concat!(
        header_msg!(),
        separator!(),
        "MSG: builtin_interfaces/msg/Time\n",
        time_msg!()
    );

    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()> {
        self.stamp.write_cdr(w)?;
        w.write_string(&self.frame_id)
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            stamp: Time::read_cdr(r)?,
            frame_id: r.read_string()?,
        })
    }
}

/// `sensor_msgs/msg/JointState`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// Header (stamp; frame usually empty).
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions (rad or m), empty or one per name.
    pub position: Vec<f64>,
    /// Velocities, empty or one per name.
    pub velocity: Vec<f64>,
    /// Efforts, empty or one per name.
    pub effort: Vec<f64>,
}

impl RosMessage for JointState {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/JointState";
    const SCHEMA_TEXT: &'static str = concat!(
        "std_msgs/Header header\n",
        "string[] name\n",
        "float64[] position\n",
        "float64[] velocity\n",
        "float64[] effort\n",
        separator!(),
        "MSG: std_msgs/msg/Header\n",
        header_msg!(),
        separator!(),
        "MSG: builtin_interfaces/msg/Time\n",
        time_msg!()
    );

    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()> {
        self.header.write_cdr(w)?;
        w.write_string_sequence(&self.name)?;
        w.write_f64_sequence(&self.position)?;
        w.write_f64_sequence(&self.velocity)?;
        w.write_f64_sequence(&self.effort)
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            header: Header::read_cdr(r)?,
            name: r.read_string_sequence()?,
            position: r.read_f64_sequence()?,
            velocity: r.read_f64_sequence()?,
            effort: r.read_f64_sequence()?,
        })
    }
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Point {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// z (m).
    pub z: f64,
}

impl RosMessage for Point {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Point";
    const SCHEMA_TEXT: &'static str = point_msg!();

    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()> {
        w.write_f64(self.x);
        w.write_f64(self.y);
        w.write_f64(self.z);
        Ok(())
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            x: r.read_f64()?,
            y: r.read_f64()?,
            z: r.read_f64()?,
        })
    }
}

/// `geometry_msgs/msg/Quaternion` (x, y, z, w order on the wire).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

impl RosMessage for Quaternion {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Quaternion";
    const SCHEMA_TEXT: &'static str = quaternion_msg!();

    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()> {
        w.write_f64(self.x);
        w.write_f64(self.y);
        w.write_f64(self.z);
        w.write_f64(self.w);
        Ok(())
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            x: r.read_f64()?,
            y: r.read_f64()?,
            z: r.read_f64()?,
            w: r.read_f64()?,
        })
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Position (m).
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

impl RosMessage for Pose {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Pose";
    const SCHEMA_TEXT: &'static str = concat!(
        pose_msg!(),
        separator!(),
        "MSG: geometry_msgs/msg/Point\n",
        point_msg!(),
        separator!(),
        "MSG: geometry_msgs/msg/Quaternion\n",
        quaternion_msg!()
    );

    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()> {
        self.position.write_cdr(w)?;
        self.orientation.write_cdr(w)
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            position: Point::read_cdr(r)?,
            orientation: Quaternion::read_cdr(r)?,
        })
    }
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PoseStamped {
    /// Header (stamp and the frame the pose is in).
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

impl RosMessage for PoseStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseStamped";
    const SCHEMA_TEXT: &'static str = concat!(
        "std_msgs/Header header\n",
        "geometry_msgs/Pose pose\n",
        separator!(),
        "MSG: std_msgs/msg/Header\n",
        header_msg!(),
        separator!(),
        "MSG: builtin_interfaces/msg/Time\n",
        time_msg!(),
        separator!(),
        "MSG: geometry_msgs/msg/Pose\n",
        pose_msg!(),
        separator!(),
        "MSG: geometry_msgs/msg/Point\n",
        point_msg!(),
        separator!(),
        "MSG: geometry_msgs/msg/Quaternion\n",
        quaternion_msg!()
    );

    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()> {
        self.header.write_cdr(w)?;
        self.pose.write_cdr(w)
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            header: Header::read_cdr(r)?,
            pose: Pose::read_cdr(r)?,
        })
    }
}

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

impl RosMessage for StringMsg {
    const TYPE_NAME: &'static str = "std_msgs/msg/String";
    const SCHEMA_TEXT: &'static str = "string data\n";

    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()> {
        w.write_string(&self.data)
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            data: r.read_string()?,
        })
    }
}

/// `std_msgs/msg/Bool`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BoolMsg {
    /// The value.
    pub data: bool,
}

impl RosMessage for BoolMsg {
    const TYPE_NAME: &'static str = "std_msgs/msg/Bool";
    const SCHEMA_TEXT: &'static str = "bool data\n";

    fn write_cdr(&self, w: &mut CdrWriter) -> Result<()> {
        w.write_bool(self.data);
        Ok(())
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            data: r.read_bool()?,
        })
    }
}

/// Whether a schema name denotes type `type_name` (`pkg/msg/Type`), accepting
/// the ROS 1 style short form `pkg/Type` that some tools write.
pub fn schema_name_matches(schema_name: &str, type_name: &str) -> bool {
    if schema_name == type_name {
        return true;
    }
    match type_name.split_once("/msg/") {
        Some((pkg, ty)) => schema_name
            .strip_prefix(pkg)
            .and_then(|rest| rest.strip_prefix('/'))
            .is_some_and(|rest| rest == ty),
        None => false,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn separator_is_80_equals() {
        assert_eq!(SCHEMA_SEPARATOR.trim_end().len(), 80);
        assert!(SCHEMA_SEPARATOR.trim_end().bytes().all(|b| b == b'='));
        assert_eq!(
            PoseStamped::SCHEMA_TEXT.matches(SCHEMA_SEPARATOR).count(),
            5
        );
        assert!(JointState::SCHEMA_TEXT.contains("\nMSG: std_msgs/msg/Header\n"));
    }

    #[test]
    fn short_schema_names_match() {
        assert!(schema_name_matches(
            "sensor_msgs/msg/JointState",
            JointState::TYPE_NAME
        ));
        assert!(schema_name_matches(
            "sensor_msgs/JointState",
            JointState::TYPE_NAME
        ));
        assert!(!schema_name_matches(
            "sensor_msgs/JointStat",
            JointState::TYPE_NAME
        ));
        assert!(!schema_name_matches(
            "other/JointState",
            JointState::TYPE_NAME
        ));
    }

    #[test]
    fn time_conversions() {
        let t = Time::from_ns(3_000_000_007).unwrap();
        assert_eq!(t, Time { sec: 3, nanosec: 7 });
        assert_eq!(t.to_ns(), Some(3_000_000_007));
        assert!(Time::from_ns(u64::MAX).is_err());
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 0
            }
            .to_ns(),
            None
        );
    }

    #[test]
    fn pose_stamped_round_trip() {
        let msg = PoseStamped {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "base_link".into(),
            },
            pose: Pose {
                position: Point {
                    x: 0.1,
                    y: -0.2,
                    z: 0.3,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.6,
                    z: 0.0,
                    w: 0.8,
                },
            },
        };
        let bytes = msg.encode().unwrap();
        // header 4 + stamp 8 + frame 4 + 10, padded to 8: 24 + 7 doubles.
        assert_eq!(bytes.len(), 4 + 24 + 56);
        assert_eq!(PoseStamped::decode(&bytes).unwrap(), msg);
        for cut in 0..bytes.len() {
            assert!(PoseStamped::decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
    }
}

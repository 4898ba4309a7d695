//! ROS 1 message serialisation of the few messages the HoloLens app exchanges.
//!
//! ROS 1 serialises a message as its fields in order, little-endian, with no alignment and no
//! header: fixed-size numbers as they are, a `string` as a `uint32` byte count and the UTF-8
//! bytes, a variable-length array as a `uint32` element count and the elements, `time` as two
//! `uint32` (seconds, nanoseconds). Written here rather than taken from a crate because the
//! ROS 1 crates (rosrust and its message generators) need a ROS installation or message
//! definitions at build time for five small fixed layouts; the decoder checks every length
//! against the bytes that are left, so no input can make it read out of bounds or allocate
//! more than the payload's size.

use nalgebra::{Quaternion, Translation3, UnitQuaternion};

use crate::collect::CollectError;

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Header {
    /// Sequence number.
    pub seq: u32,
    /// Stamp seconds.
    pub sec: u32,
    /// Stamp nanoseconds.
    pub nsec: u32,
    /// Frame.
    pub frame_id: String,
}

impl Header {
    /// The stamp in seconds (`None` when it is zero, i.e. not set).
    pub fn stamp_s(&self) -> Option<f64> {
        (self.sec != 0 || self.nsec != 0).then_some(self.sec as f64 + self.nsec as f64 * 1e-9)
    }
}

/// `geometry_msgs/Pose` (position, orientation x y z w).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Position (m).
    pub position: [f64; 3],
    /// Orientation quaternion x, y, z, w.
    pub orientation_xyzw: [f64; 4],
}

impl Pose {
    /// As an isometry; `None` when a value is not finite or the quaternion is zero.
    pub fn to_isometry(&self) -> Option<nalgebra::Isometry3<f64>> {
        let [x, y, z, w] = self.orientation_xyzw;
        let q = Quaternion::new(w, x, y, z);
        let n = q.norm();
        if !(n.is_finite() && n > 1e-9) || self.position.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(nalgebra::Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            UnitQuaternion::from_quaternion(q),
        ))
    }
}

/// `relaxed_ik_ros1/EEPoseGoals`: header, `geometry_msgs/Pose[] ee_poses`,
/// `geometry_msgs/Twist[] tolerances` (each twist as 6 float64).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EePoseGoals {
    /// Header.
    pub header: Header,
    /// One goal per end effector (the app sends one: the right palm).
    pub ee_poses: Vec<Pose>,
    /// Tolerances (linear x y z, angular x y z) per goal; read, not used.
    pub tolerances: Vec<[f64; 6]>,
}

/// `sensor_msgs/JointState`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// Header.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions (rad or m).
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

/// A bounds-checked reader over one payload.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    what: &'static str,
}

impl<'a> Reader<'a> {
    /// Reads `buf` as a message of type `what` (named in errors).
    pub fn new(buf: &'a [u8], what: &'static str) -> Self {
        Self { buf, pos: 0, what }
    }

    fn err(&self, reason: String) -> CollectError {
        CollectError::Message {
            message_type: self.what.to_owned(),
            reason,
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], CollectError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        match end {
            Some(e) => {
                let s = &self.buf[self.pos..e];
                self.pos = e;
                Ok(s)
            }
            None => Err(self.err(format!(
                "truncated: needs {n} more bytes at offset {}, has {}",
                self.pos,
                self.buf.len() - self.pos
            ))),
        }
    }

    /// A `uint8`.
    pub fn u8(&mut self) -> Result<u8, CollectError> {
        Ok(self.take(1)?[0])
    }

    /// A `uint32`.
    pub fn u32(&mut self) -> Result<u32, CollectError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// A `float32`.
    pub fn f32(&mut self) -> Result<f32, CollectError> {
        Ok(f32::from_bits(self.u32()?))
    }

    /// A `float64`.
    pub fn f64(&mut self) -> Result<f64, CollectError> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }

    /// A `string`.
    pub fn string(&mut self) -> Result<String, CollectError> {
        let n = self.u32()? as usize;
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.err("a string is not UTF-8".into()))
    }

    /// An array count whose elements take at least `min_size` bytes each.
    fn count(&mut self, min_size: usize) -> Result<usize, CollectError> {
        let n = self.u32()? as usize;
        let left = self.buf.len() - self.pos;
        if n.saturating_mul(min_size.max(1)) > left {
            return Err(self.err(format!(
                "truncated: an array claims {n} elements but only {left} bytes are left"
            )));
        }
        Ok(n)
    }

    /// A `float64[]`.
    pub fn f64_array(&mut self) -> Result<Vec<f64>, CollectError> {
        let n = self.count(8)?;
        (0..n).map(|_| self.f64()).collect()
    }

    /// A `string[]`.
    pub fn string_array(&mut self) -> Result<Vec<String>, CollectError> {
        let n = self.count(4)?;
        (0..n).map(|_| self.string()).collect()
    }

    /// A `std_msgs/Header`.
    pub fn header(&mut self) -> Result<Header, CollectError> {
        Ok(Header {
            seq: self.u32()?,
            sec: self.u32()?,
            nsec: self.u32()?,
            frame_id: self.string()?,
        })
    }

    /// A `geometry_msgs/Pose`.
    pub fn pose(&mut self) -> Result<Pose, CollectError> {
        let mut p = Pose::default();
        for v in &mut p.position {
            *v = self.f64()?;
        }
        for v in &mut p.orientation_xyzw {
            *v = self.f64()?;
        }
        Ok(p)
    }

    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<(), CollectError> {
        if self.pos == self.buf.len() {
            Ok(())
        } else {
            Err(self.err(format!(
                "{} bytes left over after the message",
                self.buf.len() - self.pos
            )))
        }
    }
}

/// An appending writer.
#[derive(Default)]
pub struct Writer {
    /// The bytes so far.
    pub buf: Vec<u8>,
}

impl Writer {
    /// A `uint8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `float32`.
    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `string`.
    pub fn string(&mut self, s: &str) {
        self.u32(len32(s.len()));
        self.buf.extend_from_slice(s.as_bytes());
    }
    /// A `float64[]`.
    pub fn f64_array(&mut self, v: &[f64]) {
        self.u32(len32(v.len()));
        for x in v {
            self.f64(*x);
        }
    }
    /// A `std_msgs/Header`.
    pub fn header(&mut self, h: &Header) {
        self.u32(h.seq);
        self.u32(h.sec);
        self.u32(h.nsec);
        self.string(&h.frame_id);
    }
    /// A `geometry_msgs/Pose`.
    pub fn pose(&mut self, p: &Pose) {
        for v in p.position.iter().chain(&p.orientation_xyzw) {
            self.f64(*v);
        }
    }
}

fn len32(n: usize) -> u32 {
    // Messages we write are far below 4 GiB (frames are capped well below that).
    u32::try_from(n).unwrap_or(u32::MAX)
}

impl EePoseGoals {
    /// Decodes a payload.
    pub fn decode(buf: &[u8]) -> Result<Self, CollectError> {
        let mut r = Reader::new(buf, "relaxed_ik_ros1/EEPoseGoals");
        let header = r.header()?;
        let n = r.count(56)?;
        let ee_poses = (0..n).map(|_| r.pose()).collect::<Result<Vec<_>, _>>()?;
        let m = r.count(48)?;
        let mut tolerances = Vec::with_capacity(m);
        for _ in 0..m {
            let mut t = [0.0; 6];
            for v in &mut t {
                *v = r.f64()?;
            }
            tolerances.push(t);
        }
        r.finish()?;
        Ok(Self {
            header,
            ee_poses,
            tolerances,
        })
    }

    /// Encodes (for test clients).
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.header(&self.header);
        w.u32(len32(self.ee_poses.len()));
        for p in &self.ee_poses {
            w.pose(p);
        }
        w.u32(len32(self.tolerances.len()));
        for t in &self.tolerances {
            for v in t {
                w.f64(*v);
            }
        }
        w.buf
    }
}

impl JointState {
    /// Decodes a payload.
    pub fn decode(buf: &[u8]) -> Result<Self, CollectError> {
        let mut r = Reader::new(buf, "sensor_msgs/JointState");
        let m = Self {
            header: r.header()?,
            name: r.string_array()?,
            position: r.f64_array()?,
            velocity: r.f64_array()?,
            effort: r.f64_array()?,
        };
        r.finish()?;
        Ok(m)
    }

    /// Encodes.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.header(&self.header);
        w.u32(len32(self.name.len()));
        for n in &self.name {
            w.string(n);
        }
        w.f64_array(&self.position);
        w.f64_array(&self.velocity);
        w.f64_array(&self.effort);
        w.buf
    }
}

/// Decodes a `std_msgs/Float32`.
pub fn decode_f32(buf: &[u8]) -> Result<f32, CollectError> {
    let mut r = Reader::new(buf, "std_msgs/Float32");
    let v = r.f32()?;
    r.finish()?;
    Ok(v)
}

/// Decodes a `std_msgs/Bool`.
pub fn decode_bool(buf: &[u8]) -> Result<bool, CollectError> {
    let mut r = Reader::new(buf, "std_msgs/Bool");
    let v = r.u8()?;
    r.finish()?;
    Ok(v != 0)
}

/// Decodes a `std_msgs/String`.
pub fn decode_string(buf: &[u8]) -> Result<String, CollectError> {
    let mut r = Reader::new(buf, "std_msgs/String");
    let v = r.string()?;
    r.finish()?;
    Ok(v)
}

/// Encodes a `std_msgs/String`.
pub fn encode_string(s: &str) -> Vec<u8> {
    let mut w = Writer::default();
    w.string(s);
    w.buf
}

/// Encodes a `std_msgs/Float32`.
pub fn encode_f32(v: f32) -> Vec<u8> {
    let mut w = Writer::default();
    w.f32(v);
    w.buf
}

/// Encodes a `std_msgs/Bool`.
pub fn encode_bool(v: bool) -> Vec<u8> {
    let mut w = Writer::default();
    w.u8(u8::from(v));
    w.buf
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    #[test]
    fn round_trips_and_truncation() {
        let g = EePoseGoals {
            header: Header {
                seq: 7,
                sec: 12,
                nsec: 500,
                frame_id: "base_link".into(),
            },
            ee_poses: vec![Pose {
                position: [0.5, -0.1, 0.9],
                orientation_xyzw: [0.0, 0.6, 0.0, 0.8],
            }],
            tolerances: vec![[0.0; 6]],
        };
        let b = g.encode();
        // Header 12 + 4 + 9, count 4 + 56, count 4 + 48.
        assert_eq!(b.len(), 12 + 4 + 9 + 4 + 56 + 4 + 48);
        assert_eq!(EePoseGoals::decode(&b).unwrap(), g);
        for cut in 0..b.len() {
            assert!(EePoseGoals::decode(&b[..cut]).is_err(), "cut at {cut}");
        }
        let mut extra = b.clone();
        extra.push(0);
        assert!(EePoseGoals::decode(&extra).is_err());
        let js = JointState {
            header: Header::default(),
            name: vec!["a".into(), "bb".into()],
            position: vec![1.0, -2.0],
            velocity: vec![],
            effort: vec![],
        };
        assert_eq!(JointState::decode(&js.encode()).unwrap(), js);
        assert_eq!(decode_string(&encode_string("start")).unwrap(), "start");
        assert_eq!(decode_f32(&encode_f32(0.25)).unwrap(), 0.25);
        assert!(decode_bool(&encode_bool(true)).unwrap());
    }

    #[test]
    fn huge_counts_do_not_allocate() {
        // A header, then an array count of 2^32 - 1 poses in a 30-byte payload.
        let mut w = Writer::default();
        w.header(&Header::default());
        w.u32(u32::MAX);
        let e = EePoseGoals::decode(&w.buf).unwrap_err().to_string();
        assert!(e.contains("claims"), "{e}");
    }
}

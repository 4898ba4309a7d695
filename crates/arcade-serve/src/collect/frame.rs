//! ROS-TCP-Endpoint framing (protocol v0.7.0).
//!
//! Every frame, in both directions, is a little-endian `uint32` byte count and that many bytes
//! of UTF-8 destination, then a `uint32` byte count and that many bytes of payload. A
//! destination names a topic (the payload is a ROS 1 serialised message) or, when it starts
//! with `__`, a system command whose payload is a JSON object. A frame with an empty
//! destination and an empty payload is a keep-alive.
//!
//! Lengths are checked against limits before anything is allocated; a frame that breaks them
//! cannot be skipped (the stream has lost its framing), so the connection is closed after the
//! error has been reported to the client.

use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

use crate::collect::CollectError;

/// Limits on incoming frames.
#[derive(Clone, Copy, Debug)]
pub struct FrameLimits {
    /// Longest destination (bytes).
    pub max_destination: usize,
    /// Largest payload (bytes).
    pub max_payload: usize,
    /// Longest wait for the rest of a frame that has started (a stalled peer is dropped).
    pub stall: Duration,
}

impl Default for FrameLimits {
    fn default() -> Self {
        Self {
            max_destination: 1024,
            // A pose goal is ~150 bytes; a URDF sent as a String would be ~100 kB.
            max_payload: 1 << 20,
            stall: Duration::from_secs(5),
        }
    }
}

/// One frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Topic, system command (`__...`) or empty (keep-alive).
    pub destination: String,
    /// Payload.
    pub payload: Vec<u8>,
}

impl Frame {
    /// A frame.
    pub fn new(destination: impl Into<String>, payload: Vec<u8>) -> Self {
        Self {
            destination: destination.into(),
            payload,
        }
    }

    /// A system command with a JSON payload.
    pub fn command(name: &str, params: &serde_json::Value) -> Self {
        Self::new(name, params.to_string().into_bytes())
    }

    /// The keep-alive frame.
    pub fn keep_alive() -> Self {
        Self::new("", Vec::new())
    }

    /// Whether this is a keep-alive.
    pub fn is_keep_alive(&self) -> bool {
        self.destination.is_empty() && self.payload.is_empty()
    }

    /// The frame's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(8 + self.destination.len() + self.payload.len());
        let d = self.destination.as_bytes();
        b.extend_from_slice(&(d.len() as u32).to_le_bytes());
        b.extend_from_slice(d);
        b.extend_from_slice(&(self.payload.len() as u32).to_le_bytes());
        b.extend_from_slice(&self.payload);
        b
    }

    /// Writes the frame.
    pub fn write_to(&self, w: &mut impl Write) -> io::Result<()> {
        w.write_all(&self.to_bytes())
    }
}

/// What reading a frame gave.
#[derive(Debug)]
pub enum ReadOutcome {
    /// A whole frame.
    Frame(Frame),
    /// The peer closed the connection between frames.
    Closed,
    /// No byte arrived before the read timeout, between frames (the caller may poll again).
    Idle,
}

fn read_exact_or(
    r: &mut impl Read,
    buf: &mut [u8],
    at_start: bool,
    what: &str,
    stall: Duration,
) -> Result<Option<ReadOutcome>, CollectError> {
    let mut got = 0;
    let mut stalled_since: Option<Instant> = None;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) if got == 0 && at_start => return Ok(Some(ReadOutcome::Closed)),
            Ok(0) => {
                return Err(CollectError::Frame(format!(
                    "truncated frame: the connection closed {got} bytes into a {}-byte {what}",
                    buf.len()
                )));
            }
            Ok(n) => {
                got += n;
                stalled_since = None;
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e)
                if got == 0
                    && at_start
                    && matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
            {
                return Ok(Some(ReadOutcome::Idle));
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) && stalled_since.get_or_insert_with(Instant::now).elapsed() < stall => {}
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                return Err(CollectError::Frame(format!(
                    "stalled frame: no data for the rest of a {}-byte {what} ({got} received) for {:.1} s",
                    buf.len(),
                    stall.as_secs_f64()
                )));
            }
            Err(e) => return Err(CollectError::Io(e.to_string())),
        }
    }
    Ok(None)
}

/// Reads one frame. With a read timeout on the stream, a timeout before the first byte is
/// [`ReadOutcome::Idle`]; inside a frame, timeouts are waited out up to `limits.stall`, then
/// the frame is an error (a stalled peer).
pub fn read_frame(r: &mut impl Read, limits: &FrameLimits) -> Result<ReadOutcome, CollectError> {
    let mut len = [0u8; 4];
    if let Some(o) = read_exact_or(r, &mut len, true, "destination length", limits.stall)? {
        return Ok(o);
    }
    let n = u32::from_le_bytes(len) as usize;
    if n > limits.max_destination {
        return Err(CollectError::Frame(format!(
            "destination length {n} is over the limit of {} bytes",
            limits.max_destination
        )));
    }
    let mut dest = vec![0u8; n];
    read_exact_or(r, &mut dest, false, "destination", limits.stall)?;
    let destination = String::from_utf8(dest)
        .map_err(|_| CollectError::Frame("the destination is not UTF-8".into()))?;
    read_exact_or(r, &mut len, false, "payload length", limits.stall)?;
    let m = u32::from_le_bytes(len) as usize;
    if m > limits.max_payload {
        return Err(CollectError::Frame(format!(
            "payload length {m} of '{destination}' is over the limit of {} bytes",
            limits.max_payload
        )));
    }
    let mut payload = vec![0u8; m];
    read_exact_or(r, &mut payload, false, "payload", limits.stall)?;
    Ok(ReadOutcome::Frame(Frame {
        destination,
        payload,
    }))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    #[test]
    fn round_trip_limits_and_truncation() {
        let f = Frame::new("/relaxed_ik/ee_pose_goals", vec![1, 2, 3]);
        let b = f.to_bytes();
        let limits = FrameLimits::default();
        match read_frame(&mut &b[..], &limits).unwrap() {
            ReadOutcome::Frame(g) => assert_eq!(g, f),
            o => panic!("{o:?}"),
        }
        assert!(matches!(
            read_frame(&mut &b[..0], &limits).unwrap(),
            ReadOutcome::Closed
        ));
        for cut in 1..b.len() {
            let e = read_frame(&mut &b[..cut], &limits).unwrap_err().to_string();
            assert!(e.contains("truncated"), "{cut}: {e}");
        }
        let mut big = Vec::new();
        big.extend_from_slice(&u32::MAX.to_le_bytes());
        let e = read_frame(&mut &big[..], &limits).unwrap_err().to_string();
        assert!(e.contains("over the limit"), "{e}");
        let mut big = Frame::new("/x", vec![]).to_bytes();
        big.truncate(6);
        big.extend_from_slice(&(2u32 << 20).to_le_bytes());
        let e = read_frame(&mut &big[..], &limits).unwrap_err().to_string();
        assert!(e.contains("payload length"), "{e}");
        assert!(Frame::keep_alive().is_keep_alive());
        assert_eq!(Frame::keep_alive().to_bytes(), vec![0u8; 8]);
    }
}

//! Plain rosbag2 recordings of `/joint_states` (e.g. `ros2 bag record
//! /joint_states` while moving the robot by hand).
//!
//! [`read_joint_state_bag`] streams a rosbag2 MCAP file and returns every
//! `/joint_states` message with its full joint list (a Fetch publishes wheels,
//! torso, head, arm and fingers; picking the arm joints by name is the
//! importer's job). [`write_joint_state_bag`] writes such a file, the way
//! rosbag2 does (profile `ros2`, CDR, `ros2msg` schemas, zstd chunks, full
//! summary), atomically; ARCADE uses it to make simulated kinesthetic
//! recordings.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;

use mcap::records::MessageHeader;

use super::file::{create_ros2_writer, dataset_error, map_mcap, mcap_reason};
use super::messages::{Header, JointState, RosMessage, StringMsg, Time, schema_name_matches};
use super::writer::write_error;
use super::{MESSAGE_ENCODING, SCHEMA_ENCODING, TOPIC_JOINT_STATES};
use crate::error::{Error, Result};

/// One `sensor_msgs/msg/JointState` message of a bag.
#[derive(Clone, Debug, PartialEq)]
pub struct JointStateSample {
    /// The header stamp (ns since the epoch); the log time when the stamp is zero.
    pub time_ns: u64,
    /// Joint names, in the message's order.
    pub names: Vec<String>,
    /// Positions (rad or m), one per name.
    pub position: Vec<f64>,
}

/// A `std_msgs/msg/String` message on any topic, for
/// [`write_joint_state_bag`]'s extra topics.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StringMessage {
    /// Topic, e.g. `/rosout_text`.
    pub topic: String,
    /// Log time (ns).
    pub log_time_ns: u64,
    /// The text.
    pub data: String,
}

/// Reads every `/joint_states` message of a rosbag2 MCAP file, in file order
/// (which rosbag2 writes in receive order; sort by `time_ns` if needed).
///
/// Streams the file (memory-mapped), holding one decompressed chunk at a
/// time besides the output. Messages on other topics are skipped; messages
/// with an empty `position` (some drivers publish efforts only) are skipped
/// too. Errors: not an MCAP file, truncated or corrupt, no `/joint_states`
/// channel (the message lists the topics there are), a `/joint_states`
/// channel whose schema is not `sensor_msgs/msg/JointState` or whose
/// encoding is not CDR, a message that does not decode, a message with a
/// number of positions other than its number of names, a negative stamp.
/// Non-finite positions are returned as they are.
pub fn read_joint_state_bag(path: impl AsRef<Path>) -> Result<Vec<JointStateSample>> {
    let path = path.as_ref();
    let mapped = map_mcap(path)?;
    let topics_list = |channels: &mut dyn Iterator<Item = &str>| {
        let mut topics: Vec<&str> = channels.collect();
        topics.sort_unstable();
        topics.dedup();
        if topics.is_empty() {
            "none".to_owned()
        } else {
            topics.join(", ")
        }
    };
    let check = |channel: &mcap::Channel<'_>| -> Result<()> {
        let schema = channel.schema.as_ref().map(|s| s.name.as_str());
        if !schema.is_some_and(|n| schema_name_matches(n, JointState::TYPE_NAME)) {
            return Err(dataset_error(
                format!(
                    "{TOPIC_JOINT_STATES} has type '{}', expected {}",
                    schema.unwrap_or("(no schema)"),
                    JointState::TYPE_NAME
                ),
                path,
            ));
        }
        if channel.message_encoding != MESSAGE_ENCODING {
            return Err(dataset_error(
                format!(
                    "{TOPIC_JOINT_STATES} has message encoding '{}', expected {MESSAGE_ENCODING}",
                    channel.message_encoding
                ),
                path,
            ));
        }
        Ok(())
    };
    if let Some(summary) = mapped.summary.as_ref().filter(|s| !s.channels.is_empty()) {
        let mut found = false;
        for c in summary
            .channels
            .values()
            .filter(|c| c.topic == TOPIC_JOINT_STATES)
        {
            check(c)?;
            found = true;
        }
        if !found {
            let topics = topics_list(&mut summary.channels.values().map(|c| c.topic.as_str()));
            return Err(dataset_error(
                format!("no {TOPIC_JOINT_STATES} channel (topics: {topics})"),
                path,
            ));
        }
    }

    let options = mapped.stream_options();
    let messages = mcap::io::MessageReader::new_with_options(Cursor::new(mapped.map), options);
    let mut samples = Vec::new();
    let mut seen_channel = false;
    let mut other_topics: Vec<String> = Vec::new();
    for msg in messages {
        let msg = msg.map_err(|e| dataset_error(mcap_reason(&e), path))?;
        if msg.channel.topic != TOPIC_JOINT_STATES {
            if !other_topics.contains(&msg.channel.topic) && other_topics.len() < 64 {
                other_topics.push(msg.channel.topic.clone());
            }
            continue;
        }
        if !seen_channel {
            check(&msg.channel)?;
            seen_channel = true;
        }
        let index = samples.len();
        let js = JointState::decode(&msg.data).map_err(|e| {
            dataset_error(
                format!(
                    "bad {TOPIC_JOINT_STATES} message at log time {} ns: {e}",
                    msg.log_time
                ),
                path,
            )
        })?;
        if js.position.is_empty() {
            tracing::debug!(
                "{}: skipping a {TOPIC_JOINT_STATES} message without positions",
                path.display()
            );
            continue;
        }
        if js.position.len() != js.name.len() {
            return Err(dataset_error(
                format!(
                    "{TOPIC_JOINT_STATES} message {index} has {} positions for {} joint names",
                    js.position.len(),
                    js.name.len()
                ),
                path,
            ));
        }
        let time_ns = if js.header.stamp.is_zero() {
            msg.log_time
        } else {
            js.header.stamp.to_ns().ok_or_else(|| {
                dataset_error(
                    format!(
                        "{TOPIC_JOINT_STATES} message {index} has a negative stamp ({} s)",
                        js.header.stamp.sec
                    ),
                    path,
                )
            })?
        };
        samples.push(JointStateSample {
            time_ns,
            names: js.name,
            position: js.position,
        });
    }
    if !seen_channel
        && mapped
            .summary
            .as_ref()
            .is_none_or(|s| s.channels.is_empty())
    {
        let topics = topics_list(&mut other_topics.iter().map(String::as_str));
        return Err(dataset_error(
            format!("no {TOPIC_JOINT_STATES} messages (topics: {topics})"),
            path,
        ));
    }
    Ok(samples)
}

/// Writes a rosbag2-style MCAP file: `/joint_states` (`sensor_msgs/msg/JointState`,
/// header stamp = log time = `time_ns`, velocity and effort empty; the channel
/// exists only when `samples` is not empty) and, optionally, `extra` string
/// messages on other topics, all in log-time order. Profile `ros2`, CDR,
/// zstd chunks, summary with Statistics. Atomic like
/// [`DatasetWriter`](super::DatasetWriter): the file appears complete or not
/// at all.
pub fn write_joint_state_bag(
    path: impl AsRef<Path>,
    samples: &[JointStateSample],
    extra: &[StringMessage],
) -> Result<()> {
    let path = path.as_ref();
    for (i, s) in samples.iter().enumerate() {
        if s.names.len() != s.position.len() {
            return Err(Error::InvalidArgument {
                what: format!("joint state sample {i}"),
                reason: format!("{} names for {} positions", s.names.len(), s.position.len()),
            });
        }
        Time::from_ns(s.time_ns)?;
    }
    if let Some(m) = extra.iter().find(|m| m.topic == TOPIC_JOINT_STATES) {
        return Err(Error::InvalidArgument {
            what: "extra bag messages".into(),
            reason: format!("topic {} is reserved for the joint states", m.topic),
        });
    }
    // Merge both lists by log time (stable: samples first on ties).
    let mut order: Vec<(u64, usize, usize)> = samples
        .iter()
        .enumerate()
        .map(|(i, s)| (s.time_ns, 0, i))
        .chain(extra.iter().enumerate().map(|(i, m)| (m.log_time_ns, 1, i)))
        .collect();
    order.sort_by_key(|&(t, kind, i)| (t, kind, i));

    let (output, mut writer) = create_ros2_writer(path)?;
    let no_metadata = BTreeMap::new();
    let joint_channel = if samples.is_empty() {
        None
    } else {
        let schema = writer
            .add_schema(
                JointState::TYPE_NAME,
                SCHEMA_ENCODING,
                JointState::SCHEMA_TEXT.as_bytes(),
            )
            .map_err(|e| write_error(e, path))?;
        Some(
            writer
                .add_channel(schema, TOPIC_JOINT_STATES, MESSAGE_ENCODING, &no_metadata)
                .map_err(|e| write_error(e, path))?,
        )
    };
    let mut extra_channels: BTreeMap<&str, u16> = BTreeMap::new();
    if !extra.is_empty() {
        let schema = writer
            .add_schema(
                StringMsg::TYPE_NAME,
                SCHEMA_ENCODING,
                StringMsg::SCHEMA_TEXT.as_bytes(),
            )
            .map_err(|e| write_error(e, path))?;
        for m in extra {
            if !extra_channels.contains_key(m.topic.as_str()) {
                let id = writer
                    .add_channel(schema, &m.topic, MESSAGE_ENCODING, &no_metadata)
                    .map_err(|e| write_error(e, path))?;
                extra_channels.insert(&m.topic, id);
            }
        }
    }
    let mut sequences: BTreeMap<u16, u32> = BTreeMap::new();
    for (time, kind, i) in order {
        let (channel_id, data) = match (kind, joint_channel) {
            (0, Some(channel)) => {
                let Some(s) = samples.get(i) else { continue };
                let msg = JointState {
                    header: Header {
                        stamp: Time::from_ns(s.time_ns)?,
                        frame_id: String::new(),
                    },
                    name: s.names.clone(),
                    position: s.position.clone(),
                    velocity: Vec::new(),
                    effort: Vec::new(),
                };
                (channel, msg.encode()?)
            }
            _ => {
                let Some(m) = extra.get(i) else { continue };
                let Some(&channel) = extra_channels.get(m.topic.as_str()) else {
                    continue;
                };
                (
                    channel,
                    StringMsg {
                        data: m.data.clone(),
                    }
                    .encode()?,
                )
            }
        };
        let seq = sequences.entry(channel_id).or_insert(0);
        let header = MessageHeader {
            channel_id,
            sequence: *seq,
            log_time: time,
            publish_time: time,
        };
        *seq = seq.wrapping_add(1);
        writer
            .write_to_known_channel(&header, &data)
            .map_err(|e| write_error(e, path))?;
    }
    writer.finish().map_err(|e| write_error(e, path))?;
    output.commit(writer.into_inner())
}

//! The server side of Unity's ROS-TCP-Endpoint protocol (v0.7.0, ROS 1 serialisation), as
//! ARCADE's HoloLens 2 app (ROS-TCP-Connector) expects it, with our IK in place of relaxed-IK.
//!
//! Written from the protocol's description (framing in [`super::frame`], messages in
//! [`super::ros1`]); it stands in for the Python endpoint node, so no ROS installation is
//! needed. On connect the server sends `__handshake` with
//! `{"version": "v0.7.0", "metadata": "{\"protocol\": \"ROS1\"}"}`. System commands it
//! understands: `__subscribe` and `__publish` (`{"topic", "message_name", ...}`),
//! `__remove_subscriber` / `__remove_publisher` (`{"topic"}`), `__topic_list` (answered with
//! `__topic_list` `{"topics": [...], "types": [...]}`), `__log` / `__warn` / `__error`
//! (`{"text"}`, shown to the user), `__handshake` (answered with the handshake). Services
//! (`__ros_service`, `__unity_service`, `__request`, `__response`) are refused with an
//! `__error`. A keep-alive (empty destination and payload) is answered with a keep-alive.
//!
//! Every client has its own thread, so a slow, stalled or malformed client never holds up the
//! others. A malformed payload or command is answered with `__error` and the connection goes
//! on; a frame that breaks the framing (a length over the limits, a truncated or stalled frame,
//! a destination that is not UTF-8) is answered with `__error` and the connection is closed,
//! since the stream cannot be resynchronised. Goals from all clients go through one IK worker
//! (one arm), which answers each on `/relaxed_ik/joint_angle_solutions` to every subscriber.
//! A client that disconnects leaves the recording as it was.

use std::collections::{HashMap, HashSet};
use std::io::Write;
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use arcade_core::{KinematicChain, Robot};
use serde_json::{Value, json};

use super::CollectError;
use super::frame::{Frame, FrameLimits, ReadOutcome, read_frame};
use super::ros1::{self, EePoseGoals, Header, JointState};
use super::session::{Goal, Session, SessionHandle, Sink, lock};
use super::teleop::{Answer, Command, CommandReply, Status, TeleopOptions};

/// The protocol version we speak.
pub const PROTOCOL_VERSION: &str = "v0.7.0";
/// Pose goals (in).
pub const GOALS_TOPIC: &str = "/relaxed_ik/ee_pose_goals";
/// Answers (out).
pub const SOLUTIONS_TOPIC: &str = "/relaxed_ik/joint_angle_solutions";
/// Pinch distance (in).
pub const PINCH_TOPIC: &str = "/arcade/pinch";
/// Gripper state (in).
pub const GRIPPER_TOPIC: &str = "/arcade/gripper";
/// Recording commands (in).
pub const RECORD_TOPIC: &str = "/arcade/record";
/// Per-answer IK status (out).
pub const IK_STATUS_TOPIC: &str = "/arcade/ik_status";
/// Recording status (out).
pub const STATUS_TOPIC: &str = "/arcade/status";

/// The topics and their types, in and out.
pub const TOPICS: [(&str, &str); 7] = [
    (GOALS_TOPIC, "relaxed_ik_ros1/EEPoseGoals"),
    (SOLUTIONS_TOPIC, "sensor_msgs/JointState"),
    (PINCH_TOPIC, "std_msgs/Float32"),
    (GRIPPER_TOPIC, "std_msgs/Bool"),
    (RECORD_TOPIC, "std_msgs/String"),
    (IK_STATUS_TOPIC, "std_msgs/String"),
    (STATUS_TOPIC, "std_msgs/String"),
];

/// Settings of the server.
#[derive(Clone, Debug)]
pub struct RosTcpOptions {
    /// Address to listen on (default 127.0.0.1:10000, the endpoint's default port).
    pub bind: SocketAddr,
    /// Limits on incoming frames.
    pub limits: FrameLimits,
    /// The session.
    pub teleop: TeleopOptions,
}

impl RosTcpOptions {
    /// Loopback on port 10000, writing to `output`.
    pub fn new(output: impl Into<std::path::PathBuf>) -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 10000)),
            limits: FrameLimits::default(),
            teleop: TeleopOptions::new(output),
        }
    }
}

fn normalise_type(name: &str) -> String {
    // ROS 2 spells types `pkg/msg/Type`; the connector may send either.
    name.replace("/msg/", "/")
}

fn type_matches(topic: &str, name: &str) -> Option<bool> {
    let want = TOPICS.iter().find(|(t, _)| *t == topic)?.1;
    let got = normalise_type(name);
    // relaxed-IK's message lives in `relaxed_ik` or `relaxed_ik_ros1` depending on the version.
    let ok = got == want || (topic == GOALS_TOPIC && got.rsplit('/').next() == Some("EEPoseGoals"));
    Some(ok)
}

struct Client {
    id: u64,
    peer: SocketAddr,
    writer: Mutex<TcpStream>,
    subscriptions: Mutex<HashSet<String>>,
    publications: Mutex<HashMap<String, String>>,
}

struct Shared {
    clients: Mutex<Vec<Arc<Client>>>,
    limits: FrameLimits,
    session: SessionHandle,
    stop: AtomicBool,
}

impl Shared {
    fn stopping(&self) -> bool {
        self.stop.load(Ordering::SeqCst) || self.session.stopping()
    }

    fn send(&self, client: &Client, frame: &Frame) {
        let bytes = frame.to_bytes();
        let mut w = lock(&client.writer);
        if w.write_all(&bytes).is_err() {
            // The reader thread notices the closed socket and removes the client.
            let _ = w.shutdown(Shutdown::Both);
        }
    }

    fn publish(&self, topic: &str, payload: &[u8]) {
        let clients: Vec<Arc<Client>> = lock(&self.clients).clone();
        let frame = Frame::new(topic, payload.to_vec());
        for c in clients {
            if lock(&c.subscriptions).contains(topic) {
                self.send(&c, &frame);
            }
        }
    }

    fn error_to(&self, client: &Client, kind: &str, text: &str) {
        self.send(client, &Frame::command(kind, &json!({ "text": text })));
    }

    fn event(&self, line: String) {
        self.session.event(line);
    }
}

/// Delivers the session's answers to the subscribed clients.
struct RosSink(Arc<Shared>);

impl Sink for RosSink {
    fn answer(&self, goal: &Goal, answer: &Answer, latency_us: f64) {
        let shared = &self.0;
        let js = JointState {
            header: Header {
                seq: goal.seq,
                sec: goal.stamp.0,
                nsec: goal.stamp.1,
                frame_id: shared.session.base_frame().to_owned(),
            },
            name: shared.session.joint_names().to_vec(),
            position: answer.q.clone(),
            velocity: Vec::new(),
            effort: Vec::new(),
        };
        shared.publish(SOLUTIONS_TOPIC, &js.encode());
        let status = json!({
            "seq": goal.seq,
            "outcome": answer.outcome_name(),
            "position_error_m": answer.step.position_error_m,
            "latency_us": latency_us,
        });
        shared.publish(IK_STATUS_TOPIC, &ros1::encode_string(&status.to_string()));
    }

    fn status(&self, status: &Value) {
        self.0
            .publish(STATUS_TOPIC, &ros1::encode_string(&status.to_string()));
    }

    fn warn(&self, text: &str) {
        for c in lock(&self.0.clients).clone() {
            self.0.error_to(&c, "__warn", text);
        }
    }
}

/// A running collection server (see the module docs).
pub struct RosTcpServer {
    addr: SocketAddr,
    shared: Arc<Shared>,
    session: Option<Session>,
    acceptor: Option<JoinHandle<()>>,
}

impl RosTcpServer {
    /// Binds and starts serving `chain` of `robot`, with a session of its own.
    pub fn start(
        robot: &Robot,
        chain: KinematicChain,
        options: RosTcpOptions,
    ) -> Result<Self, CollectError> {
        let session = Session::start(robot, chain, options.teleop)?;
        let mut server = Self::serve(session.handle(), options.bind, options.limits)?;
        server.session = Some(session);
        Ok(server)
    }

    /// Binds and serves an existing session (shared with other transports); the session's
    /// owner finishes it.
    pub fn serve(
        session: SessionHandle,
        bind: SocketAddr,
        limits: FrameLimits,
    ) -> Result<Self, CollectError> {
        let listener = TcpListener::bind(bind)
            .map_err(|e| CollectError::Io(format!("cannot listen on {bind}: {e}")))?;
        let addr = listener
            .local_addr()
            .map_err(|e| CollectError::Io(e.to_string()))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| CollectError::Io(e.to_string()))?;
        let shared = Arc::new(Shared {
            clients: Mutex::new(Vec::new()),
            limits,
            session: session.clone(),
            stop: AtomicBool::new(false),
        });
        session.add_sink(Arc::new(RosSink(Arc::clone(&shared))));
        let acceptor = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name("arcade-collect-accept".into())
                .spawn(move || accept_loop(listener, shared))
                .map_err(|e| CollectError::Io(e.to_string()))?
        };
        Ok(Self {
            addr,
            shared,
            session: None,
            acceptor: Some(acceptor),
        })
    }

    /// Connected clients.
    pub fn clients(&self) -> usize {
        lock(&self.shared.clients).len()
    }

    /// The address the server listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The session (commands, status, events).
    pub fn session(&self) -> &SessionHandle {
        &self.shared.session
    }

    /// Runs a recording command.
    pub fn command(&self, c: Command) -> Result<CommandReply, CollectError> {
        self.shared.session.command(c)
    }

    /// A snapshot of the session.
    pub fn status(&self) -> Status {
        self.shared.session.status(lock(&self.shared.clients).len())
    }

    /// Latencies (goal read to answer written) of every goal so far (us).
    pub fn latencies_us(&self) -> Vec<f64> {
        self.shared.session.latencies_us()
    }

    /// Messages for the user since the last call (client logs, warnings, dropped clients).
    pub fn take_events(&self) -> Vec<String> {
        self.shared.session.take_events()
    }

    /// Whether samples are recorded that are not saved yet.
    pub fn has_unsaved(&self) -> bool {
        self.shared.session.has_unsaved()
    }

    /// Stops serving; a recording that was not saved is saved first (nothing is lost).
    pub fn shutdown(mut self) -> Result<Option<CommandReply>, CollectError> {
        self.stop_threads();
        match self.session.take() {
            Some(s) => s.finish(),
            None => Ok(None),
        }
    }

    fn stop_threads(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(s) = self.session.as_mut() {
            s.stop();
        }
        for c in lock(&self.shared.clients).iter() {
            let _ = lock(&c.writer).shutdown(Shutdown::Both);
        }
        if let Some(t) = self.acceptor.take() {
            let _ = t.join();
        }
    }
}

impl Drop for RosTcpServer {
    fn drop(&mut self) {
        self.stop_threads();
    }
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>) {
    static NEXT_ID: AtomicU64 = AtomicU64::new(1);
    let mut readers: Vec<JoinHandle<()>> = Vec::new();
    while !shared.stopping() {
        match listener.accept() {
            Ok((stream, peer)) => {
                let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
                match setup_client(stream, peer, id) {
                    Ok((client, reader)) => {
                        lock(&shared.clients).push(Arc::clone(&client));
                        shared.event(format!("client {id} connected from {peer}"));
                        let shared = Arc::clone(&shared);
                        let spawned = std::thread::Builder::new()
                            .name(format!("arcade-collect-client-{id}"))
                            .spawn(move || client_loop(client, reader, shared));
                        if let Ok(h) = spawned {
                            readers.push(h);
                        }
                    }
                    Err(e) => {
                        shared.event(format!("could not set up a connection from {peer}: {e}"))
                    }
                }
                readers.retain(|h| !h.is_finished());
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => {
                shared.event(format!("accept failed: {e}"));
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    for h in readers {
        let _ = h.join();
    }
}

fn setup_client(
    stream: TcpStream,
    peer: SocketAddr,
    id: u64,
) -> std::io::Result<(Arc<Client>, TcpStream)> {
    stream.set_nonblocking(false)?;
    stream.set_nodelay(true)?;
    stream.set_read_timeout(Some(Duration::from_millis(200)))?;
    stream.set_write_timeout(Some(Duration::from_secs(2)))?;
    let writer = stream.try_clone()?;
    Ok((
        Arc::new(Client {
            id,
            peer,
            writer: Mutex::new(writer),
            subscriptions: Mutex::new(HashSet::new()),
            publications: Mutex::new(HashMap::new()),
        }),
        stream,
    ))
}

fn handshake() -> Frame {
    let metadata = json!({ "protocol": "ROS1" }).to_string();
    Frame::command(
        "__handshake",
        &json!({ "version": PROTOCOL_VERSION, "metadata": metadata }),
    )
}

fn client_loop(client: Arc<Client>, mut reader: TcpStream, shared: Arc<Shared>) {
    shared.send(&client, &handshake());
    loop {
        if shared.stopping() {
            break;
        }
        match read_frame(&mut reader, &shared.limits) {
            Ok(ReadOutcome::Idle) => {}
            Ok(ReadOutcome::Closed) => {
                shared.event(format!(
                    "client {} ({}) disconnected",
                    client.id, client.peer
                ));
                break;
            }
            Ok(ReadOutcome::Frame(f)) => {
                if let Err(e) = handle_frame(&client, f, &shared) {
                    shared.event(format!("client {}: {e}", client.id));
                    shared.error_to(&client, "__error", &e.to_string());
                }
            }
            Err(e) => {
                shared.event(format!(
                    "client {} ({}) dropped: {e}",
                    client.id, client.peer
                ));
                shared.error_to(&client, "__error", &e.to_string());
                break;
            }
        }
    }
    let _ = reader.shutdown(Shutdown::Both);
    lock(&shared.clients).retain(|c| c.id != client.id);
}

fn params(f: &Frame) -> Result<serde_json::Map<String, Value>, CollectError> {
    if f.payload.is_empty() {
        return Ok(serde_json::Map::new());
    }
    let bad = |reason: String| CollectError::Command {
        command: f.destination.clone(),
        reason,
    };
    let v: Value = serde_json::from_slice(&f.payload)
        .map_err(|e| bad(format!("the payload is not JSON ({e})")))?;
    match v {
        Value::Object(m) => Ok(m),
        _ => Err(bad("the payload is not a JSON object".into())),
    }
}

fn str_param(
    p: &serde_json::Map<String, Value>,
    key: &str,
    command: &str,
) -> Result<String, CollectError> {
    match p.get(key) {
        Some(Value::String(s)) if !s.is_empty() => Ok(s.clone()),
        _ => Err(CollectError::Command {
            command: command.to_owned(),
            reason: format!("needs a non-empty string '{key}'"),
        }),
    }
}

fn handle_frame(client: &Arc<Client>, f: Frame, shared: &Arc<Shared>) -> Result<(), CollectError> {
    if f.is_keep_alive() {
        shared.send(client, &Frame::keep_alive());
        return Ok(());
    }
    if f.destination.starts_with("__") {
        return handle_command(client, &f, shared);
    }
    let topic = f.destination.as_str();
    match topic {
        GOALS_TOPIC => {
            let arrived = Instant::now();
            let g = EePoseGoals::decode(&f.payload)?;
            let pose = g.ee_poses.first().ok_or_else(|| CollectError::Message {
                message_type: "relaxed_ik_ros1/EEPoseGoals".into(),
                reason: "it has no pose".into(),
            })?;
            let palm = pose.to_isometry().ok_or_else(|| CollectError::Message {
                message_type: "relaxed_ik_ros1/EEPoseGoals".into(),
                reason: format!(
                    "pose {:?} {:?} is not finite or its quaternion is zero",
                    pose.position, pose.orientation_xyzw
                ),
            })?;
            shared.session.submit(Goal {
                origin: client.id,
                seq: g.header.seq,
                stamp: (g.header.sec, g.header.nsec),
                palm,
                arrived,
            });
            Ok(())
        }
        PINCH_TOPIC => {
            let v = ros1::decode_f32(&f.payload)?;
            shared.session.pinch(f64::from(v));
            Ok(())
        }
        GRIPPER_TOPIC => {
            let v = ros1::decode_bool(&f.payload)?;
            shared.session.gripper(v);
            Ok(())
        }
        RECORD_TOPIC => {
            let s = ros1::decode_string(&f.payload)?;
            let c = Command::parse(&s).ok_or_else(|| CollectError::Message {
                message_type: "std_msgs/String".into(),
                reason: format!("'{s}' on {RECORD_TOPIC} is not start, stop, discard or save"),
            })?;
            let reply = shared.session.command(c)?;
            shared.event(format!("client {}: {}", client.id, reply.message));
            shared.error_to(client, "__log", &reply.message);
            Ok(())
        }
        _ if lock(&client.publications).contains_key(topic) => Ok(()),
        _ => Err(CollectError::Message {
            message_type: "message".into(),
            reason: format!(
                "nothing is registered for destination '{topic}' (publish it with __publish first; known topics: {})",
                TOPICS.iter().map(|t| t.0).collect::<Vec<_>>().join(", ")
            ),
        }),
    }
}

fn handle_command(
    client: &Arc<Client>,
    f: &Frame,
    shared: &Arc<Shared>,
) -> Result<(), CollectError> {
    let cmd = f.destination.as_str();
    let p = params(f)?;
    match cmd {
        "__handshake" => {
            shared.send(client, &handshake());
            Ok(())
        }
        "__subscribe" | "__publish" => {
            let topic = str_param(&p, "topic", cmd)?;
            let name = str_param(&p, "message_name", cmd)?;
            if type_matches(&topic, &name) == Some(false) {
                let want = TOPICS
                    .iter()
                    .find(|t| t.0 == topic)
                    .map(|t| t.1)
                    .unwrap_or("");
                return Err(CollectError::Command {
                    command: cmd.to_owned(),
                    reason: format!("{topic} carries {want}, not {name}"),
                });
            }
            let known = type_matches(&topic, &name).is_some();
            if cmd == "__subscribe" {
                lock(&client.subscriptions).insert(topic.clone());
                if !known {
                    shared.error_to(
                        client,
                        "__warn",
                        &format!("arcade collect publishes nothing on {topic}"),
                    );
                }
            } else {
                lock(&client.publications).insert(topic.clone(), name);
                if !known {
                    shared.error_to(
                        client,
                        "__warn",
                        &format!("arcade collect ignores messages on {topic}"),
                    );
                }
            }
            Ok(())
        }
        "__remove_subscriber" => {
            let topic = str_param(&p, "topic", cmd)?;
            lock(&client.subscriptions).remove(&topic);
            Ok(())
        }
        "__remove_publisher" => {
            let topic = str_param(&p, "topic", cmd)?;
            lock(&client.publications).remove(&topic);
            Ok(())
        }
        "__topic_list" => {
            let reply = json!({
                "topics": TOPICS.iter().map(|t| t.0).collect::<Vec<_>>(),
                "types": TOPICS.iter().map(|t| t.1).collect::<Vec<_>>(),
            });
            shared.send(client, &Frame::command("__topic_list", &reply));
            Ok(())
        }
        "__log" | "__warn" | "__error" => {
            let text = p.get("text").and_then(Value::as_str).unwrap_or("");
            shared.event(format!("client {} {}: {text}", client.id, &cmd[2..]));
            Ok(())
        }
        "__ros_service" | "__unity_service" | "__request" | "__response" => {
            Err(CollectError::Command {
                command: cmd.to_owned(),
                reason: "services are not supported by arcade collect (use the topics)".into(),
            })
        }
        _ => Err(CollectError::Command {
            command: cmd.to_owned(),
            reason: "unknown system command".into(),
        }),
    }
}

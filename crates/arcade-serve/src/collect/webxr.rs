//! Collection from any WebXR headset's browser (Quest, Vision Pro), with no app to install.
//!
//! The server serves an embedded page (`assets/collect/`) and a WebSocket at `/ws`. The page
//! starts an immersive-ar session with hand tracking; after a calibration step that places the
//! robot's base in the room, it sends the right palm's pose in the robot's base frame and the
//! thumb-index distance once per XR frame, and draws the digital twin at the hand from the
//! link poses each answer carries (computed here with the project's FK; the page does no
//! kinematics).
//!
//! # WebSocket protocol (JSON text messages)
//! Client to server:
//! - `{"type": "hand", "seq": N, "palm": [x, y, z, qx, qy, qz, qw], "pinch_m": D}`: a goal
//!   (`pinch_m` optional). Answered by exactly one `joints` message with the same `seq`.
//! - `{"type": "command", "command": "start" | "stop" | "discard" | "save"}`: answered by a
//!   `status` message (or an `error`).
//! - `{"type": "status"}`: answered by a `status` message.
//!
//! Server to client:
//! - `{"type": "hello", "joint_names": [...], "links": [pose7, ...], "status": {...}}` on connect.
//! - `{"type": "joints", "seq", "q": [...], "outcome", "position_error_m", "gripper_closed",
//!   "links": [pose7 per drawn link], "latency_us"}`.
//! - `{"type": "status", "message"?, "recording", "samples", "seconds", "saved_episodes"}`.
//! - `{"type": "error", "error": "..."}`: a malformed message; the connection goes on.
//!
//! Messages are limited to 64 KiB. Binary messages are refused with an `error`.
//!
//! # Secure context
//! Browsers only offer WebXR on a secure context: `https://`, or `http://localhost`. The
//! simplest way to give a headset one is port forwarding: on a Quest over USB,
//! `adb reverse tcp:PORT tcp:PORT` makes `http://localhost:PORT/` on the headset reach this
//! server, which can stay on 127.0.0.1. Without a cable, listen on the LAN (`--bind` with
//! `--allow-remote`) behind a TLS-terminating reverse proxy with a certificate the headset
//! trusts; plain `http://` on a LAN address loads the page but the browser will not start AR.

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use arcade_core::scene::Scene;
use arcade_core::{KinematicChain, Robot};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde_json::{Value, json};
use tiny_http::{Method, Request};
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Message, WebSocket};

use super::CollectError;
use super::session::{Goal, SessionHandle, Sink, lock};
use super::teleop::{Answer, Command};
use crate::http::{
    self, Asset, HttpError, RENDERER_JS, STYLE_CSS, asset_response, check_request, json_response,
    read_json_body, request_header, respond, url_path,
};
use crate::review::payload::{LinkPoser, robot_json, scene_json};

const INDEX_HTML: Asset = Asset {
    path: "/",
    content_type: "text/html; charset=utf-8",
    body: include_bytes!("../../assets/collect/index.html"),
};
const APP_JS: Asset = Asset {
    path: "/assets/collect/app.js",
    content_type: "text/javascript; charset=utf-8",
    body: include_bytes!("../../assets/collect/app.js"),
};
const ASSETS: [Asset; 4] = [INDEX_HTML, APP_JS, RENDERER_JS, STYLE_CSS];

const MAX_MESSAGE: usize = 64 * 1024;

/// Settings of the WebXR server.
#[derive(Clone, Debug)]
pub struct WebXrOptions {
    /// Address (loopback by default).
    pub host: IpAddr,
    /// Port (0: any free one).
    pub port: u16,
    /// Allow a non-loopback `host`.
    pub allow_remote: bool,
    /// The scene drawn around the robot (the task's).
    pub scene: Option<Scene>,
}

struct Reply {
    seq: u32,
    body: Value,
}

struct Shared {
    robot: Robot,
    chain: KinematicChain,
    drawn: Vec<usize>,
    waiting: Mutex<HashMap<u64, Sender<Reply>>>,
    session: SessionHandle,
    clients: AtomicUsize,
}

impl Shared {
    fn links(&self, q: &[f64], closed: bool) -> Vec<Vec<f64>> {
        LinkPoser::new(&self.robot, &self.chain, &self.drawn)
            .and_then(|p| p.row(q, None, closed))
            .map(|row| row.chunks(7).map(<[f64]>::to_vec).collect())
            .unwrap_or_default()
    }
}

struct WebSink(Arc<Shared>);

impl Sink for WebSink {
    fn answer(&self, goal: &Goal, answer: &Answer, latency_us: f64) {
        let tx = lock(&self.0.waiting).get(&goal.origin).cloned();
        let Some(tx) = tx else { return };
        let closed = self.0.session.gripper_closed();
        let body = json!({
            "type": "joints",
            "seq": goal.seq,
            "q": answer.q,
            "outcome": answer.outcome_name(),
            "position_error_m": answer.step.position_error_m,
            "gripper_closed": closed,
            "links": self.0.links(&answer.q, closed),
            "latency_us": latency_us,
        });
        let _ = tx.send(Reply {
            seq: goal.seq,
            body,
        });
    }

    fn status(&self, _status: &Value) {}

    fn warn(&self, _text: &str) {}
}

/// A running WebXR page server.
pub struct WebXrServer {
    shared: Arc<Shared>,
    url: String,
    addr: SocketAddr,
    warning: Option<String>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

static NEXT_ORIGIN: AtomicU64 = AtomicU64::new(1 << 32);

impl WebXrServer {
    /// Serves the page for `session`, drawing `chain` of `robot`.
    pub fn start(
        session: SessionHandle,
        robot: &Robot,
        chain: &KinematicChain,
        options: WebXrOptions,
    ) -> Result<Self, CollectError> {
        let listener = http::bind(options.host, options.port, options.allow_remote)?;
        let mut notes = Vec::new();
        let (robot_v, drawn) = robot_json(robot, &mut notes);
        let scene_v = options.scene.as_ref().map(scene_json);
        let shared = Arc::new(Shared {
            robot: robot.clone(),
            chain: chain.clone(),
            drawn,
            waiting: Mutex::new(HashMap::new()),
            session: session.clone(),
            clients: AtomicUsize::new(0),
        });
        session.add_sink(Arc::new(WebSink(Arc::clone(&shared))));
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let url = listener.url();
        let addr = listener.addr;
        let warning = listener.warning.clone();
        let thread = {
            let shared = Arc::clone(&shared);
            let stop = Arc::clone(&stop);
            let static_json = json!({
                "robot": robot_v,
                "scene": scene_v,
                "notes": notes,
                "ws": "/ws",
            });
            std::thread::Builder::new()
                .name("arcade-collect-webxr".into())
                .spawn(move || serve(listener, shared, static_json, stop))
                .map_err(|e| CollectError::Io(e.to_string()))?
        };
        Ok(Self {
            shared,
            url,
            addr,
            warning,
            stop,
            thread: Some(thread),
        })
    }

    /// The page's URL on this machine.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The address listened on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Open WebSocket connections.
    pub fn clients(&self) -> usize {
        self.shared.clients.load(Ordering::SeqCst)
    }

    /// The warning to print when listening beyond loopback.
    pub fn warning(&self) -> Option<&str> {
        self.warning.as_deref()
    }

    /// Stops serving (open WebSockets close when the session stops).
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for WebXrServer {
    fn drop(&mut self) {
        self.stop();
    }
}

fn serve(
    listener: http::Listener,
    shared: Arc<Shared>,
    static_json: Value,
    stop: Arc<std::sync::atomic::AtomicBool>,
) {
    let allowed = listener.allowed_hosts.clone();
    while !stop.load(Ordering::SeqCst) && !shared.session.stopping() {
        let req = match listener.server.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(_) => break,
        };
        if let Err(e) = check_request(&req, allowed.as_deref()) {
            respond(req, e.response());
            continue;
        }
        handle(req, &shared, &static_json);
    }
}

fn handle(mut req: Request, shared: &Arc<Shared>, static_json: &Value) {
    let path = url_path(req.url()).to_owned();
    let method = req.method().clone();
    match (method, path.as_str()) {
        (Method::Get, "/ws") => upgrade(req, shared),
        (Method::Get, "/api/session") => {
            let q = shared.session.current_q();
            let closed = shared.session.gripper_closed();
            let mut v = static_json.clone();
            if let Value::Object(m) = &mut v {
                m.insert("joint_names".into(), json!(shared.session.joint_names()));
                m.insert("links".into(), json!(shared.links(&q, closed)));
                m.insert("status".into(), shared.session.recording_status());
            }
            respond(req, json_response(200, &v));
        }
        (Method::Post, "/api/command") => {
            let body = match read_json_body(&mut req, 4096) {
                Ok(b) => b,
                Err(e) => return respond(req, e.response()),
            };
            let reply = command_reply(shared, &body);
            let status = if reply["type"] == "error" { 400 } else { 200 };
            respond(req, json_response(status, &reply));
        }
        (Method::Get, p) => match http::find_asset(&ASSETS, p) {
            Some(a) => respond(req, asset_response(a)),
            None => respond(
                req,
                HttpError::new(404, format!("no page at '{p}'")).response(),
            ),
        },
        (m, p) => respond(
            req,
            HttpError::new(405, format!("{m} is not accepted at '{p}'")).response(),
        ),
    }
}

fn upgrade(req: Request, shared: &Arc<Shared>) {
    let key = request_header(&req, "Sec-WebSocket-Key");
    let is_ws =
        request_header(&req, "Upgrade").is_some_and(|u| u.eq_ignore_ascii_case("websocket"));
    let Some(key) = key.filter(|_| is_ws) else {
        return respond(
            req,
            HttpError::new(400, "/ws takes a WebSocket upgrade request").response(),
        );
    };
    let accept = tungstenite::handshake::derive_accept_key(key.trim().as_bytes());
    let mut response = tiny_http::Response::empty(101);
    if let Ok(h) = tiny_http::Header::from_bytes(&b"Sec-WebSocket-Accept"[..], accept.as_bytes()) {
        response.add_header(h);
    }
    let stream = req.upgrade("websocket", response);
    let shared = Arc::clone(shared);
    let _ = std::thread::Builder::new()
        .name("arcade-collect-ws".into())
        .spawn(move || {
            let config = WebSocketConfig::default()
                .max_message_size(Some(MAX_MESSAGE))
                .max_frame_size(Some(MAX_MESSAGE));
            let ws = WebSocket::from_raw_socket(stream, Role::Server, Some(config));
            shared.clients.fetch_add(1, Ordering::SeqCst);
            connection(ws, &shared);
            shared.clients.fetch_sub(1, Ordering::SeqCst);
        });
}

fn error(msg: impl Into<String>) -> Value {
    json!({"type": "error", "error": msg.into()})
}

fn command_reply(shared: &Shared, v: &Value) -> Value {
    let Some(name) = v.get("command").and_then(Value::as_str) else {
        return error("a command message needs \"command\": start, stop, discard or save");
    };
    let Some(c) = Command::parse(name) else {
        return error(format!("'{name}' is not start, stop, discard or save"));
    };
    match shared.session.command(c) {
        Ok(reply) => {
            let mut s = shared.session.recording_status();
            if let Value::Object(m) = &mut s {
                m.insert("type".into(), json!("status"));
                m.insert("message".into(), json!(reply.message));
            }
            s
        }
        Err(e) => error(e.to_string()),
    }
}

fn palm_of(v: &Value) -> Result<Isometry3<f64>, String> {
    let a = v
        .get("palm")
        .and_then(Value::as_array)
        .filter(|a| a.len() == 7)
        .ok_or("a hand message needs \"palm\": [x, y, z, qx, qy, qz, qw]")?;
    let mut p = [0.0; 7];
    for (d, s) in p.iter_mut().zip(a) {
        *d = s
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or("palm values must be finite numbers")?;
    }
    let q = Quaternion::new(p[6], p[3], p[4], p[5]);
    if q.norm() < 1e-9 {
        return Err("the palm quaternion is zero".into());
    }
    Ok(Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

fn hand(shared: &Shared, v: &Value, origin: u64, rx: &Receiver<Reply>) -> Value {
    let Some(seq) = v
        .get("seq")
        .and_then(Value::as_u64)
        .and_then(|s| u32::try_from(s).ok())
    else {
        return error("a hand message needs \"seq\": a number below 2^32");
    };
    let palm = match palm_of(v) {
        Ok(p) => p,
        Err(e) => return error(e),
    };
    if let Some(pinch) = v.get("pinch_m") {
        match pinch.as_f64().filter(|x| x.is_finite() && *x >= 0.0) {
            Some(d) => shared.session.pinch(d),
            None => return error("pinch_m must be a non-negative number of metres"),
        }
    }
    let arrived = Instant::now();
    shared.session.submit(Goal {
        origin,
        seq,
        stamp: (0, 0),
        palm,
        arrived,
    });
    let deadline = arrived + Duration::from_secs(2);
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(r) if r.seq == seq => return r.body,
            Ok(_) => continue,
            Err(_) => return error(format!("no answer to goal {seq} within 2 s")),
        }
    }
}

fn connection<S: std::io::Read + std::io::Write>(mut ws: WebSocket<S>, shared: &Arc<Shared>) {
    let origin = NEXT_ORIGIN.fetch_add(1, Ordering::Relaxed);
    let (tx, rx) = mpsc::channel();
    lock(&shared.waiting).insert(origin, tx);
    let q = shared.session.current_q();
    let closed = shared.session.gripper_closed();
    let hello = json!({
        "type": "hello",
        "joint_names": shared.session.joint_names(),
        "links": shared.links(&q, closed),
        "status": shared.session.recording_status(),
    });
    shared
        .session
        .event(format!("WebXR client {origin} connected"));
    if ws.send(Message::text(hello.to_string())).is_ok() {
        loop {
            if shared.session.stopping() {
                let _ = ws.close(None);
                break;
            }
            let msg = match ws.read() {
                Ok(m) => m,
                Err(_) => break,
            };
            let reply = match msg {
                Message::Text(t) => match serde_json::from_str::<Value>(t.as_str()) {
                    Ok(v) => match v.get("type").and_then(Value::as_str) {
                        Some("hand") => hand(shared, &v, origin, &rx),
                        Some("command") => command_reply(shared, &v),
                        Some("status") => {
                            let mut s = shared.session.recording_status();
                            if let Value::Object(m) = &mut s {
                                m.insert("type".into(), json!("status"));
                            }
                            s
                        }
                        Some(t) => error(format!("unknown message type '{t}'")),
                        None => error("a message needs a \"type\""),
                    },
                    Err(e) => error(format!("the message is not JSON ({e})")),
                },
                Message::Binary(_) => error("binary messages are not accepted; send JSON text"),
                Message::Close(_) => break,
                _ => continue,
            };
            if ws.send(Message::text(reply.to_string())).is_err() {
                break;
            }
        }
    }
    lock(&shared.waiting).remove(&origin);
    shared
        .session
        .event(format!("WebXR client {origin} disconnected"));
}

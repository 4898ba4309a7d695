//! The WebXR collection server: its WebSocket protocol with a scripted client, and its HTTP
//! side (assets, the session API, malformed requests).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use arcade_core::LoadOptions;
use arcade_core::builtin::task_chain;
use arcade_core::fetch;
use arcade_core::mcap_io::read_dataset;
use arcade_core::scene::Scene;
use arcade_core::task::{Task, TaskKind};
use arcade_serve::collect::{Session, TeleopOptions, WebXrOptions, WebXrServer};
use serde_json::{Value, json};
use tungstenite::Message;

fn start(out: &std::path::Path) -> (Session, WebXrServer, Task, arcade_core::KinematicChain) {
    let robot = fetch::load_robot(None, &LoadOptions::default()).unwrap();
    let task = Task::new(TaskKind::Reach);
    let chain = task_chain(&robot, &task).unwrap();
    let mut teleop = TeleopOptions::new(out);
    teleop.initial_q = Some(task.start_q.clone());
    teleop.task = Some("reach".into());
    let session = Session::start(&robot, chain.clone(), teleop).unwrap();
    let web = WebXrServer::start(
        session.handle(),
        &robot,
        &chain,
        WebXrOptions {
            host: "127.0.0.1".parse().unwrap(),
            port: 0,
            allow_remote: false,
            scene: Some(Scene::embedded("reach").unwrap()),
        },
    )
    .unwrap();
    (session, web, task, chain)
}

type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

fn ws(addr: SocketAddr) -> (Ws, Value) {
    let (mut ws, _) = tungstenite::connect(format!("ws://{addr}/ws")).unwrap();
    let hello = recv(&mut ws);
    (ws, hello)
}

fn recv(ws: &mut Ws) -> Value {
    loop {
        match ws.read().unwrap() {
            Message::Text(t) => return serde_json::from_str(t.as_str()).unwrap(),
            Message::Close(_) => panic!("closed"),
            _ => {}
        }
    }
}

fn ask(ws: &mut Ws, v: Value) -> Value {
    ws.send(Message::text(v.to_string())).unwrap();
    recv(ws)
}

#[test]
fn the_websocket_protocol_answers_goals_and_records() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.mcap");
    let (session, web, task, chain) = start(&out);
    let (mut c, hello) = ws(web.local_addr());
    assert_eq!(hello["type"], "hello");
    assert_eq!(hello["joint_names"].as_array().unwrap().len(), 7);
    let drawn = hello["links"].as_array().unwrap().len();
    assert!(drawn > 10, "{drawn} links drawn");

    let s = ask(&mut c, json!({"type": "command", "command": "start"}));
    assert_eq!(s["type"], "status");
    assert_eq!(s["recording"], true);
    let frames = task.scripted_hand_recording(60.0, 0.0, 2).unwrap();
    let mut full = 0;
    for (i, f) in frames.iter().enumerate() {
        let p = f.palm.translation.vector;
        let q = f.palm.rotation;
        let a = ask(
            &mut c,
            json!({"type": "hand", "seq": i, "palm": [p.x, p.y, p.z, q.i, q.j, q.k, q.w], "pinch_m": f.pinch_m}),
        );
        assert_eq!(a["type"], "joints", "{a}");
        assert_eq!(a["seq"], i);
        let qv: Vec<f64> = serde_json::from_value(a["q"].clone()).unwrap();
        let tip = chain.fk(&qv).unwrap();
        let dp = (tip.trans - p).norm();
        match a["outcome"].as_str().unwrap() {
            "pose" | "position_only" => assert!(dp < 2e-3, "goal {i}: {dp}"),
            _ => assert!((a["position_error_m"].as_f64().unwrap() - dp).abs() < 1e-9),
        }
        if a["outcome"] == "pose" {
            full += 1;
        }
        assert_eq!(a["links"].as_array().unwrap().len(), drawn);
        assert_eq!(a["links"][0].as_array().unwrap().len(), 7);
    }
    assert!(
        full as f64 >= 0.95 * frames.len() as f64,
        "{full} of {}",
        frames.len()
    );

    // Malformed messages are errors; the connection goes on.
    for bad in [
        "not json".to_owned(),
        json!({"no": "type"}).to_string(),
        json!({"type": "teleport"}).to_string(),
        json!({"type": "hand", "seq": 1}).to_string(),
        json!({"type": "hand", "seq": 1, "palm": [0, 0, 0, 0, 0, 0, 0]}).to_string(),
        json!({"type": "hand", "seq": 1, "palm": [null, 0, 0, 0, 0, 0, 1]}).to_string(),
        json!({"type": "hand", "seq": -1, "palm": [0, 0, 0, 0, 0, 0, 1]}).to_string(),
        json!({"type": "hand", "seq": 1, "palm": [0.6, 0, 0.9, 0, 0, 0, 1], "pinch_m": "x"})
            .to_string(),
        json!({"type": "command", "command": "explode"}).to_string(),
    ] {
        c.send(Message::text(bad.clone())).unwrap();
        let r = recv(&mut c);
        assert_eq!(r["type"], "error", "{bad}: {r}");
    }
    c.send(Message::binary(vec![1u8, 2, 3])).unwrap();
    assert_eq!(recv(&mut c)["type"], "error");

    // Save over the socket: the file holds one sample per answered goal.
    let s = ask(&mut c, json!({"type": "command", "command": "save"}));
    assert_eq!(s["saved_episodes"], 1, "{s}");
    let ds = read_dataset(&out).unwrap();
    assert_eq!(ds.episodes[0].joints.len(), frames.len());
    c.close(None).unwrap();
    drop(web);
    assert!(session.finish().unwrap().is_none());
}

fn http(addr: SocketAddr, request: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    let status = out
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    (status, out)
}

#[test]
fn the_page_and_its_api_over_http() {
    let dir = tempfile::tempdir().unwrap();
    let (session, web, _task, _chain) = start(&dir.path().join("demo.mcap"));
    let a = web.local_addr();
    let host = format!("127.0.0.1:{}", a.port());
    let get = |path: &str| {
        http(
            a,
            &format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
        )
    };
    let (st, body) = get("/");
    assert_eq!(st, 200);
    assert!(body.contains("ARCADE collect"));
    let (st, body) = get("/assets/collect/app.js");
    assert_eq!(st, 200);
    assert!(body.contains("immersive-ar"));
    let (st, body) = get("/api/session");
    assert_eq!(st, 200);
    let json_body: Value = serde_json::from_str(body.split("\r\n\r\n").nth(1).unwrap()).unwrap();
    assert_eq!(json_body["ws"], "/ws");
    assert!(json_body["scene"]["objects"].as_array().is_some());
    for p in [
        "/../Cargo.toml",
        "/assets/collect/../../src/lib.rs",
        "/etc/passwd",
        "/assets/%2e%2e/x",
    ] {
        assert_eq!(get(p).0, 404, "{p}");
    }
    // The WebSocket path without an upgrade, a foreign Host, a write that is not JSON.
    assert_eq!(get("/ws").0, 400);
    let (st, _) = http(
        a,
        "GET / HTTP/1.1\r\nHost: evil.example:80\r\nConnection: close\r\n\r\n",
    );
    assert_eq!(st, 403);
    let (st, _) = http(
        a,
        &format!(
            "POST /api/command HTTP/1.1\r\nHost: {host}\r\nContent-Type: text/plain\r\nContent-Length: 2\r\nConnection: close\r\n\r\nhi"
        ),
    );
    assert_eq!(st, 415);
    let body = r#"{"command":"start"}"#;
    let (st, out) = http(
        a,
        &format!(
            "POST /api/command HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        ),
    );
    assert_eq!(st, 200, "{out}");
    assert!(session.handle().status(0).recording);
    // Binding beyond loopback needs the flag.
    let robot = fetch::load_robot(None, &LoadOptions::default()).unwrap();
    let chain = task_chain(&robot, &Task::new(TaskKind::Reach)).unwrap();
    let e = WebXrServer::start(
        session.handle(),
        &robot,
        &chain,
        WebXrOptions {
            host: "0.0.0.0".parse().unwrap(),
            port: 0,
            allow_remote: false,
            scene: None,
        },
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("allow-remote"), "{e}");
}

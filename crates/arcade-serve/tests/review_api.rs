//! The review server's HTTP API, its decisions file and its refusals, over
//! real sockets on the loopback interface.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::io::{Read, Write};
use std::net::{IpAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use arcade_core::demo::EpisodeRole;
use arcade_core::mcap_io::{DatasetWriter, read_dataset};
use arcade_plan::generate::GenerateOptions;
use arcade_plan::pipeline::{DemoContext, GenerateRequest, generate_to_file, load_scene};
use arcade_serve::review::{Review, ReviewInput, ReviewServer, ServeOutcome, decisions_path};
use serde_json::{Value, json};

struct Fixture {
    _dir: tempfile::TempDir,
    demo: PathBuf,
    candidates: PathBuf,
    output: PathBuf,
}

/// The built-in reach demo and 4 candidates generated from it.
fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let ctx = DemoContext::builtin("reach", "ar", 0).unwrap();
    let demo = dir.path().join("demo.mcap");
    let mut w =
        DatasetWriter::create(&demo, &ctx.dataset_meta("test"), Some(&ctx.robot.urdf)).unwrap();
    w.write_episode(&ctx.demo).unwrap();
    w.finish().unwrap();
    let (scene, desc) = load_scene(None, ctx.task().as_deref()).unwrap();
    let candidates = dir.path().join("candidates.mcap");
    let request = GenerateRequest {
        options: GenerateOptions::default(),
        seed: 7,
        first_index: 0,
        count: 4,
    };
    let report = generate_to_file(&ctx, &scene, &desc, &request, &candidates, |_, _| {}).unwrap();
    assert_eq!(report.planned, 4);
    let output = dir.path().join("accepted.mcap");
    Fixture {
        _dir: dir,
        demo,
        candidates,
        output,
    }
}

fn input(f: &Fixture) -> ReviewInput {
    ReviewInput {
        candidates: f.candidates.clone(),
        demo: Some(f.demo.clone()),
        ..ReviewInput::default()
    }
}

struct Running {
    port: u16,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<(ServeOutcome, Review)>>,
}

impl Running {
    fn start(review: Review) -> Self {
        let server = ReviewServer::bind(IpAddr::from([127, 0, 0, 1]), 0, false).unwrap();
        let port = server.port();
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let mut review = review;
            let out = server.serve(&mut review, &s, None).unwrap();
            (out, review)
        });
        Self {
            port,
            stop,
            thread: Some(thread),
        }
    }

    fn join(mut self) -> (ServeOutcome, Review) {
        self.stop.store(true, Ordering::SeqCst);
        self.thread.take().unwrap().join().unwrap()
    }

    fn host(&self) -> String {
        format!("127.0.0.1:{}", self.port)
    }

    /// Sends `head` (request line and headers, without the blank line) and `body`; returns (status, body).
    fn raw(&self, head: &str, body: &[u8]) -> (u16, String) {
        let mut s = TcpStream::connect(("127.0.0.1", self.port)).unwrap();
        s.set_read_timeout(Some(std::time::Duration::from_secs(20)))
            .unwrap();
        let mut req = head.as_bytes().to_vec();
        req.extend_from_slice(b"\r\n\r\n");
        req.extend_from_slice(body);
        s.write_all(&req).unwrap();
        let mut resp = Vec::new();
        let _ = s.read_to_end(&mut resp);
        let text = String::from_utf8_lossy(&resp).into_owned();
        let status: u16 = text
            .split_whitespace()
            .nth(1)
            .and_then(|c| c.parse().ok())
            .unwrap_or_else(|| panic!("no status in {text:?}"));
        let body = text
            .split_once("\r\n\r\n")
            .map(|(_, b)| b.to_owned())
            .unwrap_or_default();
        (status, body)
    }

    fn get(&self, path: &str) -> (u16, String) {
        self.raw(
            &format!(
                "GET {path} HTTP/1.1\r\nHost: {}\r\nConnection: close",
                self.host()
            ),
            b"",
        )
    }

    fn post(&self, path: &str, body: &Value) -> (u16, Value) {
        let b = serde_json::to_vec(body).unwrap();
        let (status, text) = self.raw(
            &format!(
                "POST {path} HTTP/1.1\r\nHost: {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close",
                self.host(),
                b.len()
            ),
            &b,
        );
        (status, serde_json::from_str(&text).unwrap_or(Value::Null))
    }
}

fn json_of(s: &str) -> Value {
    serde_json::from_str(s).unwrap_or_else(|e| panic!("not JSON ({e}): {s}"))
}

#[test]
fn the_api_serves_fk_poses_saves_decisions_and_writes_the_accepted_in_order() {
    let f = fixture();
    let review = Review::open(&input(&f), &f.output).unwrap();
    let srv = Running::start(review);

    let (status, page) = srv.get("/");
    assert_eq!(status, 200);
    assert!(page.contains("/assets/review/app.js"));
    for asset in [
        "/assets/review/app.js",
        "/assets/common/renderer.js",
        "/assets/common/style.css",
    ] {
        let (status, body) = srv.get(asset);
        assert_eq!(status, 200, "{asset}");
        assert!(body.len() > 500, "{asset}");
    }

    let (status, body) = srv.get("/api/session");
    assert_eq!(status, 200);
    let session = json_of(&body);
    assert_eq!(session["candidates"].as_array().unwrap().len(), 4);
    assert_eq!(
        session["counts"],
        json!({"total": 4, "decided": 0, "accepted": 0})
    );
    for c in session["candidates"].as_array().unwrap() {
        assert!(c["rules"]["accepted"].is_boolean(), "{c}");
        assert!(c["rules"]["reasons"].is_array(), "{c}");
    }
    let objects: Vec<&str> = session["scene"]["objects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["name"].as_str().unwrap())
        .collect();
    assert!(objects.contains(&"table"), "{objects:?}");
    let links: Vec<&str> = session["robot"]["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["name"].as_str().unwrap())
        .collect();
    assert!(links.len() > 10, "{links:?}");
    let demo = read_dataset(&f.demo).unwrap().episodes.remove(0);
    assert_eq!(
        session["demo"]["ee_path"].as_array().unwrap().len(),
        demo.len()
    );

    // The link poses are the project's FK: the tip link's pose at every step
    // is the end-effector pose recorded in the candidates file.
    // The file holds the demonstration first (role original), then the candidates.
    let cands: Vec<_> = read_dataset(&f.candidates)
        .unwrap()
        .episodes
        .into_iter()
        .filter(|e| e.meta.role != EpisodeRole::Original)
        .collect();
    assert_eq!(cands.len(), 4);
    let tip = links.iter().position(|l| *l == "gripper_link").unwrap();
    for (i, c) in cands.iter().enumerate() {
        let (status, body) = srv.get(&format!("/api/candidates/{i}"));
        assert_eq!(status, 200);
        let v = json_of(&body);
        let poses = v["poses"].as_array().unwrap();
        assert_eq!(poses.len(), c.len());
        for (row, ee) in poses.iter().zip(&c.ee_poses) {
            let row = row.as_array().unwrap();
            assert_eq!(row.len(), 7 * links.len());
            for k in 0..3 {
                let got = row[7 * tip + k].as_f64().unwrap();
                assert!((got - ee.trans[k]).abs() < 1e-5, "{got} vs {}", ee.trans[k]);
            }
        }
    }

    // Decisions: saved to the decisions file before the answer.
    let plan = [Some("accepted"), Some("rejected"), Some("accepted"), None];
    for (i, d) in plan.iter().enumerate().take(3) {
        let (status, v) = srv.post("/api/decision", &json!({"index": i, "decision": d}));
        assert_eq!(status, 200, "{v}");
        let saved: Value =
            serde_json::from_slice(&std::fs::read(decisions_path(&f.output)).unwrap()).unwrap();
        assert_eq!(saved["decisions"][i], json!(d));
    }
    // Finishing with one undecided is refused; nothing is written.
    let (status, v) = srv.post("/api/finish", &json!({}));
    assert_eq!(status, 409, "{v}");
    assert!(v["error"].as_str().unwrap().contains("1 of 4"), "{v}");
    assert!(!f.output.exists());
    // Change a mind, then decide the last.
    let (status, _) = srv.post(
        "/api/decision",
        &json!({"index": 2, "decision": "rejected"}),
    );
    assert_eq!(status, 200);
    let (status, v) = srv.post(
        "/api/decision",
        &json!({"index": 3, "decision": "accepted"}),
    );
    assert_eq!(status, 200);
    assert_eq!(
        v["counts"],
        json!({"total": 4, "decided": 4, "accepted": 2})
    );
    let (status, v) = srv.post("/api/finish", &json!({}));
    assert_eq!(status, 200, "{v}");
    assert_eq!(v["accepted"], json!(2));
    let (outcome, _) = srv.join();
    assert!(matches!(outcome, ServeOutcome::Finished(ref r) if r.accepted == 2));

    let out = read_dataset(&f.output).unwrap();
    let ids: Vec<&str> = out.episodes.iter().map(|e| e.meta.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            demo.meta.id.as_str(),
            cands[0].meta.id.as_str(),
            cands[3].meta.id.as_str()
        ]
    );
    assert_eq!(out.episodes[0].meta.role, EpisodeRole::Original);
    for e in &out.episodes[1..] {
        assert_eq!(e.meta.role, EpisodeRole::Accepted);
        assert_eq!(e.meta.accepted, Some(true));
    }
    assert_eq!(out.episodes[1].joints, cands[0].joints);
    assert_eq!(out.episodes[2].joints, cands[3].joints);
}

#[test]
fn reopening_resumes_the_saved_decisions() {
    let f = fixture();
    let mut review = Review::open(&input(&f), &f.output).unwrap();
    review.decide(1, Some(false)).unwrap();
    review.decide(2, Some(true)).unwrap();
    drop(review);
    let review = Review::open(&input(&f), &f.output).unwrap();
    assert_eq!(review.decisions(), &[None, Some(false), Some(true), None]);
    assert_eq!(review.counts(), (4, 2, 1));
    // A decisions file of other candidates is refused, not silently reused.
    let mut doc: Value =
        serde_json::from_slice(&std::fs::read(decisions_path(&f.output)).unwrap()).unwrap();
    doc["episodes"][0] = json!("someone-else");
    std::fs::write(decisions_path(&f.output), doc.to_string()).unwrap();
    let e = Review::open(&input(&f), &f.output).unwrap_err().to_string();
    assert!(e.contains("other candidates"), "{e}");
    std::fs::write(decisions_path(&f.output), "{not json").unwrap();
    let e = Review::open(&input(&f), &f.output).unwrap_err().to_string();
    assert!(
        e.contains("review decisions") && e.contains(".review.json"),
        "{e}"
    );
}

#[test]
fn candidates_without_a_demo_and_outputs_over_the_input_are_refused() {
    let f = fixture();
    // `generate` writes the demonstration first, so its file alone is enough.
    let review = Review::open(
        &ReviewInput {
            candidates: f.candidates.clone(),
            ..ReviewInput::default()
        },
        &f.output,
    )
    .unwrap();
    drop(review);
    // A file of candidates only (no episode of role original) needs --demo.
    let mut ds = read_dataset(&f.candidates).unwrap();
    ds.episodes.retain(|e| e.meta.role != EpisodeRole::Original);
    let bare = f.candidates.with_file_name("bare.mcap");
    arcade_core::mcap_io::write_dataset(&bare, &ds).unwrap();
    let e = Review::open(
        &ReviewInput {
            candidates: bare,
            ..ReviewInput::default()
        },
        &f.output,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--demo"), "{e}");
    let e = Review::open(&input(&f), &f.candidates)
        .unwrap_err()
        .to_string();
    assert!(e.contains("candidates file itself"), "{e}");
    let e = Review::open(
        &ReviewInput {
            candidates: Path::new("/nonexistent/c.mcap").to_path_buf(),
            ..ReviewInput::default()
        },
        &f.output,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("/nonexistent/c.mcap"), "{e}");
}

#[test]
fn malformed_and_foreign_requests_get_4xx_and_no_file_outside_the_assets() {
    let f = fixture();
    let review = Review::open(&input(&f), &f.output).unwrap();
    let srv = Running::start(review);
    let host = srv.host();
    // Paths that try to leave the embedded assets.
    for path in [
        "/assets/../Cargo.toml",
        "/assets/common/../../Cargo.toml",
        "/assets/%2e%2e/%2e%2e/Cargo.toml",
        "/..%2f..%2fCargo.toml",
        "//etc/passwd",
        "/etc/passwd",
        "/assets/review/app.js%00.html",
        "/assets/review/",
        "/assets/..\\..\\Cargo.toml",
        "/src/lib.rs",
        "/api/candidates/../session",
    ] {
        let (status, body) = srv.get(path);
        assert!((400..500).contains(&status), "{path}: {status} {body}");
        assert!(
            !body.contains("[package]") && !body.contains("root:"),
            "{path}"
        );
    }
    let cases: Vec<(String, &[u8], u16)> = vec![
        // Wrong methods.
        (
            format!("POST / HTTP/1.1\r\nHost: {host}\r\nContent-Length: 0\r\nConnection: close"),
            b"",
            405,
        ),
        (
            format!("GET /api/decision HTTP/1.1\r\nHost: {host}\r\nConnection: close"),
            b"",
            405,
        ),
        (
            format!("DELETE /api/session HTTP/1.1\r\nHost: {host}\r\nConnection: close"),
            b"",
            405,
        ),
        // Bad candidate numbers.
        (
            format!("GET /api/candidates/x HTTP/1.1\r\nHost: {host}\r\nConnection: close"),
            b"",
            400,
        ),
        (
            format!("GET /api/candidates/-1 HTTP/1.1\r\nHost: {host}\r\nConnection: close"),
            b"",
            400,
        ),
        (
            format!("GET /api/candidates/4 HTTP/1.1\r\nHost: {host}\r\nConnection: close"),
            b"",
            404,
        ),
        (
            format!(
                "GET /api/candidates/99999999999999999999999 HTTP/1.1\r\nHost: {host}\r\nConnection: close"
            ),
            b"",
            400,
        ),
        // A foreign Host (DNS rebinding) and a foreign Origin (cross-site write).
        (
            "GET /api/session HTTP/1.1\r\nHost: evil.example:80\r\nConnection: close".into(),
            b"",
            403,
        ),
        (
            format!(
                "POST /api/decision HTTP/1.1\r\nHost: {host}\r\nOrigin: http://evil.example\r\nContent-Type: application/json\r\nContent-Length: 35\r\nConnection: close"
            ),
            br#"{"index": 0, "decision": "accepted"}"#,
            403,
        ),
        // No Host at all (HTTP/1.0).
        (
            "GET /api/session HTTP/1.0\r\nConnection: close".into(),
            b"",
            400,
        ),
    ];
    for (head, body, want) in &cases {
        let (status, text) = srv.raw(head, body);
        assert_eq!(status, *want, "{head}: {text}");
        assert!(json_of(&text)["error"].is_string(), "{text}");
    }
    let post = |body: &[u8], ctype: &str| {
        srv.raw(
            &format!(
                "POST /api/decision HTTP/1.1\r\nHost: {host}\r\nContent-Type: {ctype}\r\nContent-Length: {}\r\nConnection: close",
                body.len()
            ),
            body,
        )
    };
    let json_ct = "application/json";
    for (body, ctype, want) in [
        (&br#"{"index": 0, "decision": "accepted""#[..], json_ct, 400),
        (br#"[0, "accepted"]"#, json_ct, 400),
        (br#"{"index": 0, "decision": "maybe"}"#, json_ct, 400),
        (br#"{"index": 0, "decision": true}"#, json_ct, 400),
        (br#"{"index": "0", "decision": "accepted"}"#, json_ct, 400),
        (br#"{"index": -1, "decision": "accepted"}"#, json_ct, 400),
        (br#"{"index": 0.5, "decision": "accepted"}"#, json_ct, 400),
        (br#"{"decision": "accepted"}"#, json_ct, 400),
        (br#"{"index": 0}"#, json_ct, 400),
        (
            br#"{"index": 0, "decision": "accepted", "extra": 1}"#,
            json_ct,
            400,
        ),
        (br#"{"index": 4, "decision": "accepted"}"#, json_ct, 404),
        (
            br#"{"index": 0, "decision": "accepted"}"#,
            "text/plain",
            415,
        ),
        (
            br#"{"index": 0, "decision": "accepted"}"#,
            "application/x-www-form-urlencoded",
            415,
        ),
        (&[0xff, 0xfe, 0x00][..], json_ct, 400),
    ] {
        let (status, text) = post(body, ctype);
        assert_eq!(status, want, "{}: {text}", String::from_utf8_lossy(body));
    }
    // A body over the limit.
    let big = format!(
        "{{\"index\": 0, \"decision\": \"accepted\", \"pad\": \"{}\"}}",
        "x".repeat(10_000)
    );
    let (status, _) = post(big.as_bytes(), json_ct);
    assert_eq!(status, 413);
    // None of that changed anything, and the server still answers.
    let (status, body) = srv.get("/api/session");
    assert_eq!(status, 200);
    assert_eq!(json_of(&body)["counts"]["decided"], json!(0));
    assert!(!decisions_path(&f.output).exists());
    // A same-origin write is accepted.
    let (status, text) = srv.raw(
        &format!("POST /api/decision HTTP/1.1\r\nHost: {host}\r\nOrigin: http://{host}\r\nContent-Type: application/json; charset=utf-8\r\nContent-Length: 36\r\nConnection: close"),
        br#"{"index": 0, "decision": "accepted"}"#,
    );
    assert_eq!(status, 200, "{text}");
    let (outcome, review) = srv.join();
    assert!(matches!(outcome, ServeOutcome::Stopped));
    assert_eq!(review.decisions()[0], Some(true));
    assert!(!f.output.exists());
}

#[test]
fn listening_beyond_loopback_needs_the_flag_and_warns() {
    let e = ReviewServer::bind(IpAddr::from([0, 0, 0, 0]), 0, false).unwrap_err();
    assert!(e.to_string().contains("--allow-remote"), "{e}");
    let s = ReviewServer::bind(IpAddr::from([0, 0, 0, 0]), 0, true).unwrap();
    assert!(s.warning().unwrap().contains("warning"));
    let s = ReviewServer::bind(IpAddr::from([127, 0, 0, 1]), 0, false).unwrap();
    assert!(s.warning().is_none());
    assert!(s.url().starts_with("http://127.0.0.1:"));
}

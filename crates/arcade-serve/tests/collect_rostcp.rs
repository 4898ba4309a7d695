//! The ROS-TCP-Endpoint server against a client written here from the protocol description
//! (its own framing and ROS 1 encoding, not the server's), over loopback.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use arcade_core::builtin::task_chain;
use arcade_core::fetch;
use arcade_core::mcap_io::read_dataset;
use arcade_core::task::{Task, TaskKind};
use arcade_core::{KinematicChain, LoadOptions, Robot};
use arcade_serve::collect::frame::FrameLimits;
use arcade_serve::collect::{Command, RosTcpOptions, RosTcpServer};
use serde_json::Value;

// ---- the test client: framing and ROS 1 encoding written from the protocol description ----

struct Client {
    s: TcpStream,
}

fn u32le(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}

fn frame(dest: &str, payload: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    u32le(&mut b, dest.len() as u32);
    b.extend_from_slice(dest.as_bytes());
    u32le(&mut b, payload.len() as u32);
    b.extend_from_slice(payload);
    b
}

impl Client {
    fn connect(addr: SocketAddr) -> Client {
        let s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        s.set_nodelay(true).unwrap();
        Client { s }
    }

    fn send(&mut self, dest: &str, payload: &[u8]) {
        self.s.write_all(&frame(dest, payload)).unwrap();
    }

    fn send_json(&mut self, dest: &str, v: Value) {
        self.send(dest, v.to_string().as_bytes());
    }

    /// The next frame, or None when the server closed the connection.
    fn recv(&mut self) -> Option<(String, Vec<u8>)> {
        let mut n = [0u8; 4];
        if self.s.read_exact(&mut n).is_err() {
            return None;
        }
        let mut d = vec![0u8; u32::from_le_bytes(n) as usize];
        self.s.read_exact(&mut d).ok()?;
        self.s.read_exact(&mut n).ok()?;
        let mut p = vec![0u8; u32::from_le_bytes(n) as usize];
        self.s.read_exact(&mut p).ok()?;
        Some((String::from_utf8(d).unwrap(), p))
    }

    /// Frames until one with destination `dest` (keep-alives and logs skipped).
    fn recv_until(&mut self, dest: &str) -> Option<Vec<u8>> {
        loop {
            let (d, p) = self.recv()?;
            if d == dest {
                return Some(p);
            }
        }
    }
}

fn ros_string(s: &str) -> Vec<u8> {
    let mut b = Vec::new();
    u32le(&mut b, s.len() as u32);
    b.extend_from_slice(s.as_bytes());
    b
}

/// relaxed_ik_ros1/EEPoseGoals with one pose (x y z, qx qy qz qw) and one zero tolerance.
fn ee_pose_goals(seq: u32, p: [f64; 3], q_xyzw: [f64; 4]) -> Vec<u8> {
    let mut b = Vec::new();
    u32le(&mut b, seq);
    u32le(&mut b, 0);
    u32le(&mut b, 0);
    b.extend(ros_string("base_link"));
    u32le(&mut b, 1);
    for v in p.iter().chain(&q_xyzw) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    u32le(&mut b, 1);
    for _ in 0..6 {
        b.extend_from_slice(&0f64.to_le_bytes());
    }
    b
}

struct Cursor<'a>(&'a [u8]);
impl Cursor<'_> {
    fn u32(&mut self) -> u32 {
        let v = u32::from_le_bytes(self.0[..4].try_into().unwrap());
        self.0 = &self.0[4..];
        v
    }
    fn f64(&mut self) -> f64 {
        let v = f64::from_le_bytes(self.0[..8].try_into().unwrap());
        self.0 = &self.0[8..];
        v
    }
    fn string(&mut self) -> String {
        let n = self.u32() as usize;
        let s = String::from_utf8(self.0[..n].to_vec()).unwrap();
        self.0 = &self.0[n..];
        s
    }
}

/// sensor_msgs/JointState: (seq, names, positions).
fn joint_state(p: &[u8]) -> (u32, Vec<String>, Vec<f64>) {
    let mut c = Cursor(p);
    let seq = c.u32();
    c.u32();
    c.u32();
    c.string();
    let n = c.u32();
    let names = (0..n).map(|_| c.string()).collect();
    let m = c.u32();
    let pos = (0..m).map(|_| c.f64()).collect();
    assert_eq!(c.u32(), 0, "no velocities");
    assert_eq!(c.u32(), 0, "no efforts");
    assert!(c.0.is_empty());
    (seq, names, pos)
}

fn std_string(p: &[u8]) -> String {
    Cursor(p).string()
}

// ---- set-up ----

fn setup(output: &std::path::Path) -> (Robot, KinematicChain, Task, RosTcpOptions) {
    let robot = fetch::load_robot(None, &LoadOptions::default()).unwrap();
    let task = Task::new(TaskKind::PickAndPlace);
    let chain = task_chain(&robot, &task).unwrap();
    let mut options = RosTcpOptions::new(output);
    options.bind = "127.0.0.1:0".parse().unwrap();
    options.teleop.initial_q = Some(task.start_q.clone());
    options.teleop.task = Some("pick_and_place".into());
    (robot, chain, task, options)
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

#[test]
fn a_recorded_hand_trajectory_at_100_hz_is_answered_and_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.mcap");
    let (robot, chain, task, options) = setup(&out);
    let server = RosTcpServer::start(&robot, chain.clone(), options).unwrap();
    let mut c = Client::connect(server.local_addr());

    // The server speaks first: the handshake.
    let (dest, payload) = c.recv().unwrap();
    assert_eq!(dest, "__handshake");
    let hs: Value = serde_json::from_slice(&payload).unwrap();
    assert_eq!(hs["version"], "v0.7.0");
    let meta: Value = serde_json::from_str(hs["metadata"].as_str().unwrap()).unwrap();
    assert_eq!(meta["protocol"], "ROS1");

    c.send_json(
        "__subscribe",
        serde_json::json!({"topic": "/relaxed_ik/joint_angle_solutions", "message_name": "sensor_msgs/JointState"}),
    );
    c.send_json(
        "__subscribe",
        serde_json::json!({"topic": "/arcade/ik_status", "message_name": "std_msgs/String"}),
    );
    c.send_json(
        "__publish",
        serde_json::json!({"topic": "/relaxed_ik/ee_pose_goals", "message_name": "relaxed_ik_ros1/EEPoseGoals"}),
    );
    c.send_json(
        "__publish",
        serde_json::json!({"topic": "/arcade/pinch", "message_name": "std_msgs/Float32"}),
    );
    c.send("/arcade/record", &ros_string("start"));

    // The answers are read on their own thread, stamped when they arrive.
    let mut reader = Client {
        s: c.s.try_clone().unwrap(),
    };
    let (tx, rx) = mpsc::channel();
    let reading = std::thread::spawn(move || {
        while let Some((d, p)) = reader.recv() {
            if tx.send((d, p, Instant::now())).is_err() {
                break;
            }
        }
    });

    let frames = task.scripted_hand_recording(100.0, 0.002, 3).unwrap();
    let start = Instant::now();
    let mut sent_at = Vec::new();
    let mut goals = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let due = start + Duration::from_secs_f64(i as f64 / 100.0);
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let p = f.palm.translation.vector;
        let q = f.palm.rotation;
        let mut b = Vec::new();
        b.extend_from_slice(&(f.pinch_m as f32).to_le_bytes());
        c.send("/arcade/pinch", &b);
        sent_at.push(Instant::now());
        c.send(
            "/relaxed_ik/ee_pose_goals",
            &ee_pose_goals(i as u32, [p.x, p.y, p.z], [q.i, q.j, q.k, q.w]),
        );
        goals.push(f.palm);
    }
    // Collect one answer and one status per goal.
    let mut answers: Vec<Option<(Vec<f64>, Instant)>> = vec![None; goals.len()];
    let mut statuses: Vec<Option<Value>> = vec![None; goals.len()];
    let deadline = Instant::now() + Duration::from_secs(20);
    while (answers.iter().any(Option::is_none) || statuses.iter().any(Option::is_none))
        && Instant::now() < deadline
    {
        let Ok((d, p, at)) = rx.recv_timeout(Duration::from_secs(5)) else {
            break;
        };
        match d.as_str() {
            "/relaxed_ik/joint_angle_solutions" => {
                let (seq, names, pos) = joint_state(&p);
                assert_eq!(names, chain.joint_names());
                answers[seq as usize] = Some((pos, at));
            }
            "/arcade/ik_status" => {
                let v: Value = serde_json::from_str(&std_string(&p)).unwrap();
                let seq = v["seq"].as_u64().unwrap() as usize;
                statuses[seq] = Some(v);
            }
            _ => {}
        }
    }
    assert!(
        answers.iter().all(Option::is_some),
        "every goal is answered"
    );
    assert!(
        statuses.iter().all(Option::is_some),
        "every goal has a status"
    );

    // Every answer lands on its goal (FK of the joints the client got), or says it did not.
    let mut reached = 0;
    let mut rtt = Vec::new();
    for (i, goal) in goals.iter().enumerate() {
        let (q, at) = answers[i].as_ref().unwrap();
        rtt.push(at.duration_since(sent_at[i]).as_secs_f64() * 1e6);
        let tip = chain.fk(q).unwrap();
        let dp = (tip.trans - goal.translation.vector).norm();
        let status = statuses[i].as_ref().unwrap();
        match status["outcome"].as_str().unwrap() {
            "pose" => {
                let dr = arcade_core::transform::rotation_error(
                    &goal.rotation.to_rotation_matrix().into_inner(),
                    &tip.rot,
                )
                .norm();
                assert!(dp < 2e-3 && dr < 2e-2, "goal {i}: {dp} m, {dr} rad");
                reached += 1;
            }
            "position_only" => assert!(dp < 2e-3, "goal {i}: {dp} m"),
            // Reported: the error the server states is the one the client sees.
            "limited" | "unreachable" => {
                let stated = status["position_error_m"].as_f64().unwrap();
                assert!((stated - dp).abs() < 1e-9, "goal {i}: {stated} vs {dp}");
            }
            o => panic!("unknown outcome {o}"),
        }
    }
    assert!(
        reached as f64 >= 0.95 * goals.len() as f64,
        "{reached} of {} goals reached in full",
        goals.len()
    );
    let mut server_lat = server.latencies_us();
    assert_eq!(server_lat.len(), goals.len());
    println!(
        "{} goals at 100 Hz: round trip p50 {:.0} us p99 {:.0} us; server p50 {:.0} us p99 {:.0} us",
        goals.len(),
        percentile(&mut rtt, 0.5),
        percentile(&mut rtt, 0.99),
        percentile(&mut server_lat, 0.5),
        percentile(&mut server_lat, 0.99),
    );

    // Save over the topic; the file holds the recording: the joints the client was sent.
    c.send("/arcade/record", &ros_string("save"));
    let deadline = Instant::now() + Duration::from_secs(10);
    while server.status().saved_episodes == 0 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = server.status();
    assert_eq!(status.saved_episodes, 1);
    assert!(!status.recording);
    let ds = read_dataset(&out).unwrap();
    assert_eq!(ds.episodes.len(), 1);
    let e = &ds.episodes[0];
    assert_eq!(e.joints.len(), goals.len());
    for (i, row) in e.joints.iter().enumerate() {
        assert_eq!(row, &answers[i].as_ref().unwrap().0, "sample {i}");
    }
    assert_eq!(ds.meta.task.as_deref(), Some("pick_and_place"));
    assert_eq!(e.meta.source, arcade_core::demo::DemoSource::Ar);
    // The pinch closed and opened the gripper, at the incoming rate.
    assert!(e.gripper_closed.iter().any(|&g| g) && e.gripper_closed.iter().any(|&g| !g));
    let dt = e.times_s.last().unwrap() / (e.times_s.len() - 1) as f64;
    assert!((dt - 0.01).abs() < 0.003, "mean sample period {dt} s");
    assert!(!e.meta.key_pose_indices.is_empty());
    drop(c);
    assert!(server.shutdown().unwrap().is_none(), "nothing left unsaved");
    reading.join().unwrap();
}

fn wait_for<F: Fn() -> bool>(f: F) -> bool {
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

#[test]
fn malformed_frames_are_rejected_without_blocking_other_clients() {
    let dir = tempfile::tempdir().unwrap();
    let (robot, chain, task, mut options) = setup(&dir.path().join("demo.mcap"));
    options.limits = FrameLimits {
        stall: Duration::from_millis(500),
        ..FrameLimits::default()
    };
    let server = RosTcpServer::start(&robot, chain.clone(), options).unwrap();
    let addr = server.local_addr();
    let tip = chain.fk(&task.start_q).unwrap();
    let q = tip.quat_wxyz();
    let goal = |seq| {
        ee_pose_goals(
            seq,
            [tip.trans.x, tip.trans.y, tip.trans.z],
            [q[1], q[2], q[3], q[0]],
        )
    };

    let mut good = Client::connect(addr);
    assert_eq!(good.recv().unwrap().0, "__handshake");
    good.send_json(
        "__subscribe",
        serde_json::json!({"topic": "/relaxed_ik/joint_angle_solutions", "message_name": "sensor_msgs/JointState"}),
    );

    let mut bad = Client::connect(addr);
    assert_eq!(bad.recv().unwrap().0, "__handshake");
    // Garbage JSON, an unknown command, a missing field, a wrong type: errors, the connection goes on.
    bad.send("__subscribe", b"{not json");
    assert!(std_json(&bad.recv_until("__error").unwrap()).contains("not JSON"));
    bad.send_json("__frobnicate", serde_json::json!({}));
    assert!(std_json(&bad.recv_until("__error").unwrap()).contains("unknown system command"));
    bad.send_json(
        "__publish",
        serde_json::json!({"topic": "/relaxed_ik/ee_pose_goals"}),
    );
    assert!(std_json(&bad.recv_until("__error").unwrap()).contains("message_name"));
    bad.send_json(
        "__publish",
        serde_json::json!({"topic": "/relaxed_ik/ee_pose_goals", "message_name": "std_msgs/String"}),
    );
    assert!(std_json(&bad.recv_until("__error").unwrap()).contains("EEPoseGoals"));
    // A truncated payload, a NaN pose, an unknown topic, a bad recording command.
    let g = goal(1);
    bad.send("/relaxed_ik/ee_pose_goals", &g[..g.len() - 3]);
    assert!(std_json(&bad.recv_until("__error").unwrap()).contains("truncated"));
    bad.send(
        "/relaxed_ik/ee_pose_goals",
        &ee_pose_goals(2, [f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
    );
    assert!(std_json(&bad.recv_until("__error").unwrap()).contains("not finite"));
    bad.send("/no/such/topic", b"x");
    assert!(std_json(&bad.recv_until("__error").unwrap()).contains("/no/such/topic"));
    bad.send("/arcade/record", &ros_string("explode"));
    assert!(std_json(&bad.recv_until("__error").unwrap()).contains("explode"));
    // The topic list and a keep-alive are answered.
    bad.send("__topic_list", b"");
    let list: Value = serde_json::from_slice(&bad.recv_until("__topic_list").unwrap()).unwrap();
    assert!(
        list["topics"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t == "/relaxed_ik/ee_pose_goals")
    );
    bad.send("", b"");
    assert_eq!(bad.recv().unwrap(), (String::new(), Vec::new()));
    // An oversized length cannot be skipped: an error, then the connection is closed.
    bad.s.write_all(&u32::MAX.to_le_bytes()).unwrap();
    assert!(std_json(&bad.recv_until("__error").unwrap()).contains("over the limit"));
    assert!(bad.recv().is_none(), "closed after an oversized frame");

    // A client stalls half way through a frame: the good client is still answered meanwhile.
    let mut stalled = Client::connect(addr);
    assert_eq!(stalled.recv().unwrap().0, "__handshake");
    let mut partial = frame("/relaxed_ik/ee_pose_goals", &goal(3));
    partial.truncate(30);
    stalled.s.write_all(&partial).unwrap();
    let t = Instant::now();
    good.send("/relaxed_ik/ee_pose_goals", &goal(4));
    let (seq, _, _) = joint_state(
        &good
            .recv_until("/relaxed_ik/joint_angle_solutions")
            .unwrap(),
    );
    assert_eq!(seq, 4);
    assert!(
        t.elapsed() < Duration::from_millis(400),
        "answered while another client stalls"
    );
    assert!(std_json(&stalled.recv_until("__error").unwrap()).contains("stalled"));
    assert!(stalled.recv().is_none());

    // A client that sends half a frame and disconnects.
    let mut gone = Client::connect(addr);
    assert_eq!(gone.recv().unwrap().0, "__handshake");
    gone.s.write_all(&partial).unwrap();
    drop(gone);
    assert!(
        wait_for(|| server.status().clients == 1),
        "{:?}",
        server.status()
    );

    // Still serving.
    good.send("/relaxed_ik/ee_pose_goals", &goal(5));
    let (seq, _, _) = joint_state(
        &good
            .recv_until("/relaxed_ik/joint_angle_solutions")
            .unwrap(),
    );
    assert_eq!(seq, 5);
    server.shutdown().unwrap();
}

fn std_json(p: &[u8]) -> String {
    let v: Value = serde_json::from_slice(p).unwrap();
    v["text"].as_str().unwrap().to_owned()
}

#[test]
fn a_client_that_disconnects_mid_recording_leaves_the_recording_intact() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.mcap");
    let (robot, chain, task, options) = setup(&out);
    let server = RosTcpServer::start(&robot, chain.clone(), options).unwrap();
    server.command(Command::Start).unwrap();
    let frames = task.scripted_hand_recording(100.0, 0.0, 1).unwrap();
    let send = |from: usize, to: usize| {
        let mut c = Client::connect(server.local_addr());
        // Read what the server sent (unread data would make the close a reset, which may
        // discard frames the server has not read yet).
        assert_eq!(c.recv().unwrap().0, "__handshake");
        for (i, f) in frames[from..to].iter().enumerate() {
            let p = f.palm.translation.vector;
            let q = f.palm.rotation;
            c.send(
                "/relaxed_ik/ee_pose_goals",
                &ee_pose_goals((from + i) as u32, [p.x, p.y, p.z], [q.i, q.j, q.k, q.w]),
            );
        }
        // Gone without a word, mid-recording.
        c.s.shutdown(std::net::Shutdown::Both).unwrap();
    };
    send(0, 60);
    assert!(
        wait_for(|| server.status().samples == 60),
        "{:?}",
        server.status()
    );
    assert!(wait_for(|| server.status().clients == 0));
    assert!(server.status().recording, "still recording");
    // The next client goes on with the same recording.
    send(60, 100);
    assert!(wait_for(|| server.status().samples == 100));
    // Shutting down saves what was not saved.
    let reply = server.shutdown().unwrap().expect("saved on shutdown");
    assert_eq!(reply.saved_episodes, 1);
    let ds = read_dataset(&out).unwrap();
    assert_eq!(ds.episodes[0].joints.len(), 100);
    assert_eq!(ds.meta.joint_names, chain.joint_names());
}

#[test]
fn commands_and_bad_settings() {
    let dir = tempfile::tempdir().unwrap();
    let (robot, chain, _task, mut options) = setup(&dir.path().join("demo.mcap"));
    let mut bad = options.clone();
    bad.teleop.max_joint_step_rad = f64::NAN;
    assert!(RosTcpServer::start(&robot, chain.clone(), bad).is_err());
    let mut bad = options.clone();
    bad.teleop.initial_q = Some(vec![0.0; 3]);
    assert!(RosTcpServer::start(&robot, chain.clone(), bad).is_err());
    options.teleop.output = dir.path().join("no-such-dir").join("demo.mcap");
    let server = RosTcpServer::start(&robot, chain, options).unwrap();
    let e = server.command(Command::Save).unwrap_err().to_string();
    assert!(e.contains("nothing to save"), "{e}");
    assert_eq!(Command::parse(" Save "), Some(Command::Save));
    assert_eq!(Command::parse("r"), Some(Command::Start));
    assert_eq!(Command::parse("jump"), None);
    // A second server on the same port is a clear error.
    let taken = server.local_addr();
    let (robot, chain, _task, mut options) = setup(&dir.path().join("b.mcap"));
    options.bind = taken;
    let e = RosTcpServer::start(&robot, chain, options)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("cannot listen"), "{e}");
}

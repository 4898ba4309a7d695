//! A collection session, independent of the transport: one IK worker (one arm) that answers
//! goals in the order they arrive, the recording, and the session's statistics. Transports
//! ([`super::rostcp`], [`super::webxr`]) submit goals and register a [`Sink`] that delivers the
//! answers to their clients.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use arcade_core::retarget::StepOutcome;
use arcade_core::{KinematicChain, Robot};
use nalgebra::Isometry3;
use serde_json::{Value, json};

use super::CollectError;
use super::teleop::{
    Answer, Command, CommandReply, Recorder, Status, Teleop, TeleopOptions, joint_margin,
};

/// A palm pose to answer.
#[derive(Clone, Debug)]
pub struct Goal {
    /// Which client sent it (transport-specific; lets a transport route the answer).
    pub origin: u64,
    /// The client's sequence number (echoed in the answer).
    pub seq: u32,
    /// The client's stamp (seconds, nanoseconds; echoed).
    pub stamp: (u32, u32),
    /// The palm pose.
    pub palm: Isometry3<f64>,
    /// When the goal was read.
    pub arrived: Instant,
}

/// Where a transport receives what the session produces.
pub trait Sink: Send + Sync {
    /// The answer to `goal`; `latency_us` is the time from reading the goal to the answer.
    fn answer(&self, goal: &Goal, answer: &Answer, latency_us: f64);
    /// The recording changed (`recording`, `samples`, `seconds`, `saved_episodes`).
    fn status(&self, status: &Value);
    /// Something the user should know (the hand left the workspace).
    fn warn(&self, text: &str);
}

#[derive(Default)]
struct Stats {
    goals: u64,
    unreachable: u64,
    limited: u64,
    in_unreachable: bool,
    recent: VecDeque<Instant>,
    window: VecDeque<f64>,
    all: Vec<f64>,
    margin: f64,
    margin_name: String,
    q: Vec<f64>,
}

const LATENCY_WINDOW: usize = 1000;
const LATENCY_KEEP: usize = 1_000_000;

struct Inner {
    recorder: Mutex<Recorder>,
    stats: Mutex<Stats>,
    events: Mutex<VecDeque<String>>,
    sinks: Mutex<Vec<Arc<dyn Sink>>>,
    stop: AtomicBool,
    joint_names: Vec<String>,
    base_frame: String,
}

pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic in another thread must not take the session (and its recording) with it.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A cheap, clonable handle on a running session, for transports.
#[derive(Clone)]
pub struct SessionHandle {
    inner: Arc<Inner>,
    tx: Sender<Goal>,
}

impl SessionHandle {
    /// Queues a goal for the IK worker.
    pub fn submit(&self, goal: Goal) {
        // Only fails once the worker has stopped, i.e. the session is ending.
        let _ = self.tx.send(goal);
    }

    /// A thumb-index distance (m).
    pub fn pinch(&self, pinch_m: f64) {
        lock(&self.inner.recorder).gripper.update(pinch_m);
    }

    /// The gripper state directly.
    pub fn gripper(&self, closed: bool) {
        lock(&self.inner.recorder).gripper.set(closed);
    }

    /// Whether the gripper is closed.
    pub fn gripper_closed(&self) -> bool {
        lock(&self.inner.recorder).gripper.closed()
    }

    /// The arm's configuration after the last answer (the start configuration before any).
    pub fn current_q(&self) -> Vec<f64> {
        lock(&self.inner.stats).q.clone()
    }

    /// Runs a recording command and tells the sinks.
    pub fn command(&self, c: Command) -> Result<CommandReply, CollectError> {
        let reply = lock(&self.inner.recorder).command(c);
        let status = self.recording_status();
        for s in self.sinks() {
            s.status(&status);
        }
        reply
    }

    /// The recording's state as JSON.
    pub fn recording_status(&self) -> Value {
        let r = lock(&self.inner.recorder);
        json!({
            "recording": r.recording,
            "samples": r.samples(),
            "seconds": r.seconds(),
            "saved_episodes": r.saved_episodes(),
        })
    }

    /// Adds a sink.
    pub fn add_sink(&self, sink: Arc<dyn Sink>) {
        lock(&self.inner.sinks).push(sink);
    }

    fn sinks(&self) -> Vec<Arc<dyn Sink>> {
        lock(&self.inner.sinks).clone()
    }

    /// A message for the user.
    pub fn event(&self, line: String) {
        let mut e = lock(&self.inner.events);
        if e.len() > 1000 {
            e.pop_front();
        }
        e.push_back(line);
    }

    /// Whether the session is stopping.
    pub fn stopping(&self) -> bool {
        self.inner.stop.load(Ordering::SeqCst)
    }

    /// The group's joint names, in order.
    pub fn joint_names(&self) -> &[String] {
        &self.inner.joint_names
    }

    /// The base frame of goals and answers.
    pub fn base_frame(&self) -> &str {
        &self.inner.base_frame
    }

    /// A snapshot, with the transport's client count.
    pub fn status(&self, clients: usize) -> Status {
        let st = lock(&self.inner.stats);
        let r = lock(&self.inner.recorder);
        let now = Instant::now();
        let rate = st
            .recent
            .iter()
            .filter(|t| now.duration_since(**t) <= Duration::from_secs(1))
            .count() as f64;
        let mut w: Vec<f64> = st.window.iter().copied().collect();
        w.sort_by(f64::total_cmp);
        Status {
            clients,
            goals: st.goals,
            rate_hz: rate,
            latency_p50_us: percentile(&w, 0.5),
            latency_p99_us: percentile(&w, 0.99),
            joint_margin: st.margin,
            joint_margin_name: st.margin_name.clone(),
            unreachable: st.unreachable,
            limited: st.limited,
            recording: r.recording,
            samples: r.samples(),
            seconds: r.seconds(),
            gripper_closed: r.gripper.closed(),
            saved_episodes: r.saved_episodes(),
        }
    }

    /// Latencies (goal read to answer delivered by every sink) of every goal so far (us).
    pub fn latencies_us(&self) -> Vec<f64> {
        lock(&self.inner.stats).all.clone()
    }

    /// Messages for the user since the last call.
    pub fn take_events(&self) -> Vec<String> {
        lock(&self.inner.events).drain(..).collect()
    }

    /// Whether samples are recorded that are not saved yet.
    pub fn has_unsaved(&self) -> bool {
        lock(&self.inner.recorder).unsaved()
    }
}

/// A running session: owns the IK worker.
pub struct Session {
    handle: SessionHandle,
    worker: Option<JoinHandle<()>>,
}

impl Session {
    /// Checks the settings and starts the IK worker.
    pub fn start(
        robot: &Robot,
        chain: KinematicChain,
        options: TeleopOptions,
    ) -> Result<Self, CollectError> {
        // Check the session's settings here, where an error can be returned.
        let q0 = Teleop::new(&chain, &options)?.q().to_vec();
        let recorder = Recorder::new(robot, &chain, &options)?;
        let inner = Arc::new(Inner {
            recorder: Mutex::new(recorder),
            stats: Mutex::new(Stats {
                margin: f64::INFINITY,
                q: q0,
                ..Stats::default()
            }),
            events: Mutex::new(VecDeque::new()),
            sinks: Mutex::new(Vec::new()),
            stop: AtomicBool::new(false),
            joint_names: chain.joint_names(),
            base_frame: chain.base_link.clone(),
        });
        let (tx, rx) = mpsc::channel::<Goal>();
        let handle = SessionHandle { inner, tx };
        let worker = {
            let h = handle.clone();
            std::thread::Builder::new()
                .name("arcade-collect-ik".into())
                .spawn(move || ik_worker(chain, options, h, rx))
                .map_err(|e| CollectError::Io(e.to_string()))?
        };
        Ok(Self {
            handle,
            worker: Some(worker),
        })
    }

    /// A handle for transports.
    pub fn handle(&self) -> SessionHandle {
        self.handle.clone()
    }

    /// Stops the worker (transports see [`SessionHandle::stopping`]).
    pub fn stop(&mut self) {
        self.handle.inner.stop.store(true, Ordering::SeqCst);
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }

    /// Stops; a recording that was not saved is saved first (nothing is lost).
    pub fn finish(mut self) -> Result<Option<CommandReply>, CollectError> {
        self.stop();
        let mut r = lock(&self.handle.inner.recorder);
        if r.unsaved() {
            r.command(Command::Save).map(Some)
        } else {
            Ok(None)
        }
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        self.stop();
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn ik_worker(chain: KinematicChain, options: TeleopOptions, h: SessionHandle, rx: Receiver<Goal>) {
    let mut teleop = match Teleop::new(&chain, &options) {
        Ok(t) => t,
        Err(e) => {
            // Checked in `start`; only reachable if the settings changed in between.
            h.event(format!("IK worker could not start: {e}"));
            return;
        }
    };
    {
        let (m, name) = joint_margin(&chain, teleop.q());
        let mut st = lock(&h.inner.stats);
        st.margin = m;
        st.margin_name = name;
    }
    while !h.stopping() {
        let goal = match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(g) => g,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let answer = teleop.answer(&goal.palm);
        let ready_us = goal.arrived.elapsed().as_secs_f64() * 1e6;
        let sinks = h.sinks();
        for s in &sinks {
            s.answer(&goal, &answer, ready_us);
        }
        let latency_us = goal.arrived.elapsed().as_secs_f64() * 1e6;
        lock(&h.inner.recorder).push(goal.arrived, &answer);
        let (m, name) = joint_margin(&chain, &answer.q);
        let mut st = lock(&h.inner.stats);
        st.goals += 1;
        let unreachable = matches!(answer.step.outcome, StepOutcome::Unreachable { .. });
        if unreachable {
            st.unreachable += 1;
        }
        if matches!(answer.step.outcome, StepOutcome::Jump { .. }) {
            st.limited += 1;
        }
        let entered = unreachable && !st.in_unreachable;
        let left = !unreachable && st.in_unreachable;
        st.in_unreachable = unreachable;
        let now = Instant::now();
        st.recent.push_back(now);
        while st
            .recent
            .front()
            .is_some_and(|t| now.duration_since(*t) > Duration::from_secs(1))
        {
            st.recent.pop_front();
        }
        st.window.push_back(latency_us);
        if st.window.len() > LATENCY_WINDOW {
            st.window.pop_front();
        }
        if st.all.len() < LATENCY_KEEP {
            st.all.push(latency_us);
        }
        st.margin = m;
        st.margin_name = name;
        st.q.clone_from(&answer.q);
        drop(st);
        if entered {
            let text = format!(
                "the hand left the reachable workspace (goal {:.3} m from the gripper); the arm holds",
                answer.step.position_error_m
            );
            h.event(text.clone());
            for s in &sinks {
                s.warn(&text);
            }
        } else if left {
            h.event("the hand is back in the reachable workspace".into());
        }
    }
}

//! `arcade-cli collect`: live AR collection. Serves the ROS-TCP-Endpoint protocol that
//! ARCADE's HoloLens app speaks, answers each palm pose with IK, and records the
//! demonstration; terminal keys (a letter, then Enter) start, stop, discard and save.

use std::io::{BufRead, IsTerminal, Write};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use arcade_core::builtin::task_chain;
use arcade_core::group::load_group;
use arcade_core::task::{Task, TaskKind};
use arcade_serve::collect::frame::FrameLimits;
use arcade_serve::collect::{
    Command, GoalFrame, RosTcpServer, Session, TeleopOptions, WebXrOptions, WebXrServer,
};
use clap::Args;

use crate::common::{RobotSel, load_calibration};

/// Arguments of `arcade-cli collect`.
#[derive(Args, Debug)]
pub struct CollectArgs {
    /// Output dataset (.mcap): every saved recording is an episode of it.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Address to listen on. Only this machine can connect by default; a headset on the LAN
    /// needs this machine's LAN address (or 0.0.0.0), which prints a warning.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: String,
    /// Port (10000 is ROS-TCP-Endpoint's default; 0 picks a free one).
    #[arg(long, default_value_t = 10000)]
    pub port: u16,
    #[command(flatten)]
    pub robot: RobotSel,
    /// The task recorded: its start configuration and torso height are used (embedded Fetch).
    #[arg(long, default_value = "pick_and_place")]
    pub task: String,
    /// Start configuration of the arm, comma separated (default: the task's).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub initial_q: Option<Vec<f64>>,
    /// Calibration JSON (base_from_headset_xyz/wxyz, palm_from_tip_xyz/wxyz), as for `import`.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Goals are offsets from the start pose of the gripper (relaxed-IK's convention) rather
    /// than poses in the base frame.
    #[arg(long)]
    pub relative_goals: bool,
    /// Largest joint change per goal (rad): the twin lags rather than jumps.
    #[arg(long, default_value_t = 0.1)]
    pub max_joint_step: f64,
    /// Start recording at once (without pressing r).
    #[arg(long)]
    pub record: bool,
    /// Stop after this many seconds (saving what was recorded); default: run until q or Ctrl-C.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Also serve the WebXR page (any headset's browser; see docs/collection.md for the secure
    /// context a headset needs).
    #[arg(long)]
    pub webxr: bool,
    /// Port of the WebXR page (0 picks a free one).
    #[arg(long, default_value_t = 8080)]
    pub webxr_port: u16,
    /// Allow the WebXR page on a non-loopback --bind address (prints a warning).
    #[arg(long)]
    pub allow_remote: bool,
}

enum Input {
    Command(Command),
    Quit,
    Unknown(String),
}

fn parse_input(line: &str) -> Option<Input> {
    let t = line.trim();
    if t.is_empty() {
        return None;
    }
    if matches!(t, "q" | "quit" | "exit") {
        return Some(Input::Quit);
    }
    Some(match Command::parse(t) {
        Some(c) => Input::Command(c),
        None => Input::Unknown(t.to_owned()),
    })
}

/// Runs the subcommand.
pub fn run(args: &CollectArgs) -> Result<()> {
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration {d} must be a positive number of seconds");
    }
    let ip: std::net::IpAddr = args
        .bind
        .parse()
        .with_context(|| format!("--bind '{}' is not an IP address", args.bind))?;
    let robot = args.robot.robot()?;
    let kind = TaskKind::parse(&args.task)?;
    let task = Task::new(kind);
    let mut held = args.robot.held()?;
    let fetch_arm = args.robot.urdf.is_none() && args.robot.group == "arm";
    let chain = if fetch_arm && held.is_empty() {
        held.insert(
            arcade_core::fetch::FETCH_TORSO_JOINT.to_owned(),
            task.torso_height_m,
        );
        task_chain(&robot, &task)?
    } else {
        load_group(&robot, &args.robot.group, None, &held)?
    };
    let initial_q = match (&args.initial_q, fetch_arm) {
        (Some(q), _) => Some(q.clone()),
        (None, true) => Some(task.start_q.clone()),
        (None, false) => None,
    };
    let calibration = load_calibration(args.calibration.as_deref())?;
    let mut teleop = TeleopOptions::new(&args.output);
    teleop.calibration = calibration;
    teleop.initial_q = initial_q;
    teleop.max_joint_step_rad = args.max_joint_step;
    teleop.task = Some(kind.name().to_owned());
    teleop.held = held;
    teleop.goal_frame = if args.relative_goals {
        GoalFrame::RelativeToStart
    } else {
        GoalFrame::Base
    };
    let session = Session::start(&robot, chain.clone(), teleop)?;
    let handle = session.handle();
    let ros = RosTcpServer::serve(
        handle.clone(),
        SocketAddr::new(ip, args.port),
        FrameLimits::default(),
    )?;
    let addr = ros.local_addr();
    eprintln!("listening on {addr} (ROS-TCP-Endpoint v0.7.0, ROS 1 messages)");
    if !ip.is_loopback() {
        eprintln!(
            "warning: listening on {ip}: any machine that can reach this address can drive the twin and the recording"
        );
    }
    let web = if args.webxr {
        let scene = arcade_core::scene::Scene::embedded(kind.name()).ok();
        let w = WebXrServer::start(
            handle.clone(),
            &robot,
            &chain,
            WebXrOptions {
                host: ip,
                port: args.webxr_port,
                allow_remote: args.allow_remote,
                scene,
            },
        )?;
        eprintln!("WebXR page at {}", w.url());
        if let Some(warning) = w.warning() {
            eprintln!("{warning}");
        }
        Some(w)
    } else {
        None
    };
    let clients = || ros.clients() + web.as_ref().map_or(0, WebXrServer::clients);
    eprintln!(
        "robot {}, group {} ({} joints: {}); goals on /relaxed_ik/ee_pose_goals, answers on /relaxed_ik/joint_angle_solutions",
        robot.name,
        chain.name,
        chain.dof(),
        chain.joint_names().join(", ")
    );
    eprintln!("keys (then Enter): r record, s stop, d discard, w save, q quit");
    if args.record {
        eprintln!("{}", handle.command(Command::Start)?.message);
    }

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // Best effort: without a handler Ctrl-C still ends the process (losing the recording).
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let (tx, rx) = mpsc::channel::<Input>();
    std::thread::spawn(move || {
        let stdin = std::io::stdin();
        for line in stdin.lock().lines() {
            let Ok(line) = line else { break };
            if let Some(i) = parse_input(&line)
                && tx.send(i).is_err()
            {
                break;
            }
        }
        // End of input: keep serving until Ctrl-C, q or --duration.
    });

    let tty = std::io::stderr().is_terminal();
    let started = Instant::now();
    let mut last_line = Instant::now();
    let mut stderr = std::io::stderr();
    loop {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        if args
            .duration
            .is_some_and(|d| started.elapsed().as_secs_f64() >= d)
        {
            break;
        }
        match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(Input::Quit) => break,
            Ok(Input::Command(c)) => {
                let msg = match handle.command(c) {
                    Ok(r) => r.message,
                    Err(e) => format!("error: {e}"),
                };
                if tty {
                    let _ = write!(stderr, "\r\x1b[2K");
                }
                eprintln!("{msg}");
            }
            Ok(Input::Unknown(t)) => {
                eprintln!("'{t}' is not a key: r record, s stop, d discard, w save, q quit");
            }
            Err(_) => {}
        }
        for e in handle.take_events() {
            if tty {
                let _ = write!(stderr, "\r\x1b[2K");
            }
            eprintln!("{e}");
        }
        if tty {
            let _ = write!(stderr, "\r\x1b[2K{}", handle.status(clients()).line());
            let _ = stderr.flush();
        } else if last_line.elapsed() >= Duration::from_secs(5) {
            eprintln!("{}", handle.status(clients()).line());
            last_line = Instant::now();
        }
    }
    if tty {
        let _ = write!(stderr, "\r\x1b[2K");
    }
    let status = handle.status(clients());
    drop(web);
    drop(ros);
    match session.finish()? {
        Some(r) => eprintln!("{} (saved on exit)", r.message),
        None => eprintln!(
            "stopped: {} episodes in {}",
            status.saved_episodes,
            if status.saved_episodes > 0 {
                args.output.display().to_string()
            } else {
                "no file (nothing was saved)".into()
            }
        ),
    }
    Ok(())
}

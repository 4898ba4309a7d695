//! `arcade-cli review`: the user's review of candidates in the browser, or
//! the rule-based reviewer with `--auto`.

use std::net::IpAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Result, bail};
use arcade_plan::review::{KeyPoseRule, ReviewRules};
use arcade_serve::review::{Review, ReviewInput, ReviewServer, ServeOutcome, auto_review};
use clap::Args;

/// Arguments of `arcade-cli review`.
#[derive(Args, Debug)]
pub struct ReviewArgs {
    /// The candidates (.mcap, from `arcade-cli generate`).
    pub candidates: PathBuf,
    /// Output: the original demonstration and the accepted candidates (.mcap).
    #[arg(short, long)]
    pub output: PathBuf,
    /// The demonstration the candidates were generated from (default: the file's episode of role `original`).
    #[arg(long)]
    pub demo: Option<PathBuf>,
    /// Episode of --demo.
    #[arg(long, default_value_t = 0)]
    pub episode: usize,
    /// Scene: a scene file or an embedded task scene name (default: the demo's task scene).
    #[arg(long)]
    pub scene: Option<String>,
    /// URDF instead of the one in the candidates file.
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// A directory that holds ROS packages, for the URDF's `package://` mesh
    /// URIs (repeatable; NAME=DIR maps one package; ROS_PACKAGE_PATH is searched too).
    #[arg(long = "package-dir", value_name = "DIR|NAME=DIR")]
    pub package_dirs: Vec<String>,
    /// Address to listen on. Only loopback addresses unless --allow-remote.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 0)]
    pub port: u16,
    /// Allow listening on a non-loopback address (anyone who reaches it can review; no authentication).
    #[arg(long)]
    pub allow_remote: bool,
    /// Open the page in the default browser.
    #[arg(long)]
    pub open: bool,
    /// No browser: apply the rule-based reviewer and print why each candidate was rejected.
    #[arg(long)]
    pub auto: bool,
    /// --auto: key poses must be met within this distance (m).
    #[arg(long, default_value_t = KeyPoseRule::default().position_tolerance_m)]
    pub key_pose_tolerance_m: f64,
    /// --auto: key poses must be met within this angle (rad).
    #[arg(long, default_value_t = KeyPoseRule::default().rotation_tolerance_rad)]
    pub key_pose_tolerance_rad: f64,
    /// --auto: largest joint step, as a multiple of the demo's.
    #[arg(long, default_value_t = ReviewRules::default().joint_step_ratio)]
    pub joint_step_ratio: f64,
    /// --auto: RMS joint jerk, as a multiple of the demo's.
    #[arg(long, default_value_t = ReviewRules::default().jerk_ratio)]
    pub jerk_ratio: f64,
    /// --auto: joint-space and end-effector path length, as a multiple of the demo's.
    #[arg(long, default_value_t = ReviewRules::default().path_ratio)]
    pub path_ratio: f64,
    /// --auto: clearance required to the table and other obstacles (m; 0: not checked).
    #[arg(long, default_value_t = ReviewRules::default().clearance_margin_m)]
    pub clearance_m: f64,
    /// --auto: steps within this time of a key pose are exempt from the clearance rule (s).
    #[arg(long, default_value_t = ReviewRules::default().contact_window_s)]
    pub contact_window_s: f64,
    /// --auto: steps whose end effector is this close to where the demo itself is within the clearance are exempt (m).
    #[arg(long, default_value_t = ReviewRules::default().contact_radius_m)]
    pub contact_radius_m: f64,
    /// --auto: largest distance of the end-effector path from the demo's (DTW per step, m).
    #[arg(long, default_value_t = ReviewRules::default().intent_distance_m)]
    pub intent_m: f64,
}

impl ReviewArgs {
    fn input(&self) -> ReviewInput {
        ReviewInput {
            candidates: self.candidates.clone(),
            demo: self.demo.clone(),
            demo_episode: self.episode,
            scene: self.scene.clone(),
            urdf: self.urdf.clone(),
            load: crate::robot_cmd::load_options(&self.package_dirs),
        }
    }

    fn rules(&self) -> ReviewRules {
        ReviewRules {
            key_poses: KeyPoseRule {
                position_tolerance_m: self.key_pose_tolerance_m,
                rotation_tolerance_rad: self.key_pose_tolerance_rad,
            },
            joint_step_ratio: self.joint_step_ratio,
            jerk_ratio: self.jerk_ratio,
            path_ratio: self.path_ratio,
            clearance_margin_m: self.clearance_m,
            contact_window_s: self.contact_window_s,
            contact_radius_m: self.contact_radius_m,
            intent_distance_m: self.intent_m,
            ..ReviewRules::default()
        }
    }
}

/// Runs the subcommand.
pub fn run(args: &ReviewArgs) -> Result<()> {
    if args.auto {
        return run_auto(args);
    }
    let mut review = Review::open(&args.input(), &args.output)?;
    let server = ReviewServer::bind(args.host, args.port, args.allow_remote)?;
    if let Some(w) = server.warning() {
        eprintln!("{w}");
    }
    let (total, decided, accepted) = review.counts();
    let data = review.data();
    eprintln!(
        "reviewing {total} candidates of '{}' from {} in {}",
        data.demo.meta.id,
        data.candidates_path.display(),
        data.scene_desc
    );
    if decided > 0 {
        eprintln!(
            "resuming: {decided} decided ({accepted} accepted), saved in {}",
            review.decisions_file().display()
        );
    }
    for n in review.notes() {
        eprintln!("note: {n}");
    }
    let url = server.url();
    // The URL on stdout, alone on its line, for scripts.
    println!("{url}");
    eprintln!(
        "open {url} in a browser; press Ctrl-C to stop (decisions are saved as they are made)"
    );
    if args.open
        && let Err(e) = webbrowser::open(&url)
    {
        eprintln!("could not open a browser ({e}); open {url} yourself");
    }
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        let _ = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
    }
    match server.serve(&mut review, &stop, None)? {
        ServeOutcome::Finished(report) => {
            println!(
                "wrote {}: the demonstration and {} of {} candidates accepted",
                report.output.display(),
                report.accepted,
                report.reviewed
            );
            Ok(())
        }
        ServeOutcome::Stopped | ServeOutcome::TimedOut => {
            let (total, decided, _) = review.counts();
            if review.all_decided() {
                let report = review.finish()?;
                println!(
                    "wrote {}: the demonstration and {} of {} candidates accepted",
                    report.output.display(),
                    report.accepted,
                    report.reviewed
                );
                Ok(())
            } else {
                bail!(
                    "stopped with {} of {total} candidates undecided; nothing written to {}. \
                     The decisions are saved in {}: run the same command to resume",
                    total - decided,
                    args.output.display(),
                    review.decisions_file().display()
                )
            }
        }
    }
}

fn run_auto(args: &ReviewArgs) -> Result<()> {
    let report = auto_review(&args.input(), &args.rules(), &args.output)?;
    eprintln!("{}", report.rules);
    eprintln!("clearance checked in {}", report.scene);
    for v in &report.verdicts {
        if v.verdict.accepted {
            println!("candidate {} ({}): accepted", v.index, v.id);
        } else {
            println!(
                "candidate {} ({}): rejected: {}",
                v.index,
                v.id,
                v.verdict.reasons.join("; ")
            );
        }
    }
    println!(
        "wrote {}: the demonstration and {} of {} candidates accepted by the rules",
        report.output.display(),
        report.accepted,
        report.reviewed
    );
    if report.accepted < 2 {
        eprintln!(
            "warning: fewer than 2 accepted; `scale --accepted` needs at least 2 (relax the rules or generate more)"
        );
    }
    Ok(())
}

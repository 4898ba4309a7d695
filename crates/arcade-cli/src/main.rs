//! `arcade-cli`: the ARCADE command line. Glue over the library crates: parse
//! flags, call one library function per subcommand, print, map errors to exit
//! codes (2 for bad input or a failed request, 1 for an internal failure).

mod collect_cmd;
mod common;
mod demo_cmd;
mod generate_cmd;
mod import_cmd;
mod inspect_cmd;
mod keyposes_cmd;
mod merge_cmd;
mod review_cmd;
mod robot_cmd;
mod scale_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// ARCADE: scale one robot demonstration into hundreds of validated ones.
#[derive(Parser, Debug)]
#[command(name = "arcade-cli", version, about, long_about = None)]
struct Cli {
    /// More log output (-v: info, -vv: debug). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print a robot's groups, joints and limits, and FK / IK for a configuration, as JSON.
    Robot(robot_cmd::RobotArgs),
    /// Record the built-in demonstration of a task (simulated AR hand tracking or kinesthetic bag).
    Demo(demo_cmd::DemoArgs),
    /// Import a ROS 2 bag of /joint_states or a hand-tracking recording as a demonstration.
    Import(import_cmd::ImportArgs),
    /// Generate candidate demonstrations from one demonstration (waypoints, IK, RRT-Connect).
    Generate(generate_cmd::GenerateArgs),
    /// The key poses of a demonstration (Algorithm 1) and why each was chosen.
    Keyposes(keyposes_cmd::KeyPosesArgs),
    /// Review candidates in the browser (3D replay, accept / reject), or by rules with --auto.
    Review(review_cmd::ReviewArgs),
    /// Generate candidates and validate them with DTW (Algorithm 2) until --target are kept.
    Scale(scale_cmd::ScaleArgs),
    /// Merge the shard files of one scale run (`scale --shard K/N`) into the run's dataset.
    Merge(merge_cmd::MergeArgs),
    /// Episodes, lengths, joints and sources of a dataset file.
    Inspect(inspect_cmd::InspectArgs),
    /// Live AR collection: serve the HoloLens app (ROS-TCP-Endpoint), answer palm poses with IK, record.
    Collect(collect_cmd::CollectArgs),
}

fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    let result = match cli.command {
        Command::Robot(args) => robot_cmd::run(&args),
        Command::Demo(args) => demo_cmd::run(&args),
        Command::Import(args) => import_cmd::run(&args),
        Command::Generate(args) => generate_cmd::run(&args),
        Command::Keyposes(args) => keyposes_cmd::run(&args),
        Command::Review(args) => review_cmd::run(&args),
        Command::Scale(args) => scale_cmd::run(&args),
        Command::Merge(args) => merge_cmd::run(&args),
        Command::Inspect(args) => inspect_cmd::run(&args),
        Command::Collect(args) => collect_cmd::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

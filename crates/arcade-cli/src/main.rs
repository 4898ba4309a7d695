//! `arcade-cli`: the ARCADE command line. Glue over the library crates: parse
//! flags, call one library function per subcommand, print, map errors to exit
//! codes (2 for bad input or a failed request, 1 for an internal failure).

mod robot_cmd;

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
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

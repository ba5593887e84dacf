//! The command-line front end: parsing (`args`) and printing only; the work is done by the
//! library modules. It lives in the library so its output formatting is unit-testable; like a
//! binary it reports errors through `anyhow`.
//!
//! Exit statuses: 0 success, 1 error, 2 usage error (clap), 3 completed but data was lost or
//! damaged (`info`, `recover`, `record`, `dataset verify`, `dataset pull`), or completed with
//! some recordings failed (`batch process`).

mod args;
mod batch;
mod calibrate;
mod catalog;
mod dataset;
mod demo;
mod filter;
mod info;
mod process;
mod progress;
mod record;
mod recover;
mod remote;
mod sim;
mod urg;

use std::process::ExitCode;

use clap::Parser;

pub use args::{Cli, Command};

/// Exit status of a command that completed but lost data (as `mcap recover` does).
pub const EXIT_DATA_LOST: u8 = 3;

/// Parses the command line, runs the command and prints any error.
pub fn main() -> ExitCode {
    restore_sigpipe();
    let cli = Cli::parse();
    init_tracing(cli.verbose);
    match run(cli.command) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {}", describe(&error));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by `: `, each said once: a typed error's message already
/// quotes its source (`{path}: {source}`), which the chain would repeat.
fn describe(error: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in error.chain() {
        let message = cause.to_string();
        if text.contains(&message) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&message);
    }
    text
}

fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Demo => demo::run(),
        Command::Info(args) => info::run(&args),
        Command::Recover(args) => recover::run(&args),
        Command::Record(args) => record::run(&args),
        Command::Urg(command) => urg::run(&command),
        Command::Calibrate(command) => calibrate::run(command),
        Command::Process(args) => process::run(&args),
        Command::Filter(args) => filter::run(&args),
        Command::Dataset(command) => dataset::run(command),
        Command::Catalog(args) => catalog::run(&args),
        Command::Batch(command) => batch::run(command),
        Command::Sim(args) => match &args.device {
            Some(args::SimDevice::Urg { tcp, profile }) => {
                sim::run_urg(tcp.as_deref(), profile, args.json)
            }
            None => sim::run_rig(&args),
            Some(args::SimDevice::Maestro) => sim::run_maestro(args.json),
            Some(args::SimDevice::Snapshot { out }) => sim::run_snapshot(&args, out),
        },
    }
}

/// Output into a closed pipe (`scanrig info x.mcap | head`) ends the process quietly, as it
/// does for other command-line tools, instead of failing the next print. Rust starts
/// programs with SIGPIPE ignored; this puts back the default.
fn restore_sigpipe() {
    use nix::sys::signal::{SigHandler, Signal, signal};
    // SAFETY: SIG_DFL installs no handler code; called once, before any thread starts.
    let _ = unsafe { signal(Signal::SIGPIPE, SigHandler::SigDfl) };
}

/// A flag set by Ctrl-C or SIGTERM, for commands that run until stopped.
fn stop_on_signals() -> anyhow::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, std::sync::Arc::clone(&stop))
            .map_err(|e| anyhow::anyhow!("installing the Ctrl-C / SIGTERM handler: {e}"))?;
    }
    Ok(stop)
}

fn init_tracing(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    // A second initialisation (tests calling main twice) is harmless to ignore.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

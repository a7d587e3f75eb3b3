//! The command line (architecture.md §3): argument parsing, the one place that prints to the
//! user, and the mapping of every outcome to an exit code.
//!
//! Exit codes: 0 session completed; 1 runtime fault (latched safety fault, device failure);
//! 2 usage or configuration error; 3 stopped by the operator; 4 emergency stop.

mod check;
mod fis;
mod monitor;
mod run;
mod run_report;
mod signals;
mod simulate;
mod stop;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::config::{Config, ConfigError};
pub use monitor::MonitorArgs;

/// Exit code: session completed.
pub const EXIT_OK: i32 = 0;
/// Exit code: runtime fault.
pub const EXIT_FAULT: i32 = 1;
/// Exit code: usage or configuration error.
pub const EXIT_USAGE: i32 = 2;
/// Exit code: stopped by the operator.
pub const EXIT_STOPPED: i32 = 3;
/// Exit code: emergency stop.
pub const EXIT_EMERGENCY: i32 = 4;

/// fesd — FES swinging control of the paralysed knee.
#[derive(Debug, Parser)]
#[command(name = "fesd", version, about, args_conflicts_with_subcommands = true)]
pub struct Cli {
    /// A subcommand; without one, `fesd --config FILE` runs a session (= `fesd run`).
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Arguments of the default `run`.
    #[command(flatten)]
    pub run: RunArgs,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a session (the default).
    Run(RunArgs),
    /// Validate the configuration and print the session plan; never stimulates.
    Check(ConfigArgs),
    /// The configured session on the simulated leg, as fast as the CPU allows.
    Simulate(SimulateArgs),
    /// Evaluate, plot, show or convert a fuzzy system (.fis, .fll, .toml).
    Fis(fis::FisArgs),
    /// Stop a running session through its live interface (iceoryx2).
    Stop(StopArgs),
    /// Live view of a running session; space sends STOP, E an emergency stop.
    Monitor(MonitorArgs),
}

/// `--config FILE` and `--set key=value ...`.
#[derive(Debug, Args, Clone, Default)]
pub struct ConfigArgs {
    /// Subject configuration (subject.toml).
    #[arg(long, short = 'c', value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override a configuration key, e.g. --set loop.rate_hz=1000 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Arguments of `run`.
#[derive(Debug, Args, Clone, Default)]
pub struct RunArgs {
    /// Configuration.
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Session length in seconds (overrides session.duration_s).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Recording path (overrides session.record).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Also write the session summary with the latency histograms as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
}

/// Arguments of `stop`.
#[derive(Debug, Args, Clone)]
pub struct StopArgs {
    /// Instance of the session (telemetry.instance; NAME of fesd@NAME).
    #[arg(long, value_name = "NAME", default_value = "default")]
    pub service: String,
    /// Emergency stop: zero output at once instead of ramping down.
    #[arg(long)]
    pub emergency: bool,
    /// Seconds to wait for the session's answer.
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub timeout: f64,
    /// Wait until the session has ended.
    #[arg(long)]
    pub wait: bool,
    /// Seconds --wait waits at most.
    #[arg(long = "wait-s", value_name = "S", default_value_t = 30.0)]
    pub wait_s: f64,
}

/// Arguments of `simulate`.
#[derive(Debug, Args, Clone, Default)]
pub struct SimulateArgs {
    /// Configuration.
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Simulated session length in seconds (overrides session.duration_s).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Recording path (overrides session.record).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Do not print the summary.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// An error that ends the command, with the exit code it maps to.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// Wrong usage (missing argument, bad combination).
    #[error("{0}")]
    Usage(String),
    /// An invalid configuration or input file.
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// An input file (FIS, recording) is malformed.
    #[error("{0}")]
    Input(String),
    /// A failure while running (device, recording, fault).
    #[error("{0}")]
    Runtime(String),
}

impl AppError {
    /// The exit code of this error.
    #[must_use]
    pub fn exit_code(&self) -> i32 {
        match self {
            AppError::Usage(_) | AppError::Config(_) | AppError::Input(_) => EXIT_USAGE,
            AppError::Runtime(_) => EXIT_FAULT,
        }
    }
}

/// How a command that ran a session ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Finished normally.
    Completed,
    /// A latched fault ended the session; the message says which.
    Faulted(String),
    /// The operator stopped it.
    Stopped,
    /// Emergency stop.
    EmergencyStopped,
}

impl Outcome {
    /// The exit code of this outcome.
    #[must_use]
    pub fn exit_code(&self) -> i32 {
        match self {
            Outcome::Completed => EXIT_OK,
            Outcome::Faulted(_) => EXIT_FAULT,
            Outcome::Stopped => EXIT_STOPPED,
            Outcome::EmergencyStopped => EXIT_EMERGENCY,
        }
    }
}

/// Load the configuration named by `args`, with `extra` overrides applied after `--set`.
pub fn load_config(args: &ConfigArgs, extra: &[String]) -> Result<Config, AppError> {
    let Some(path) = &args.config else {
        return Err(AppError::Usage(
            "no configuration given; use --config FILE (the demo is config/subject.toml)"
                .to_string(),
        ));
    };
    let mut overrides = args.set.clone();
    overrides.extend_from_slice(extra);
    Ok(Config::load(path, &overrides)?)
}

/// The iceoryx2 instance named by a `--service` argument: `NAME`, `fesd/NAME` or one of its
/// service names (`fesd/NAME/state`, `/command`, `/events`) all mean instance `NAME`.
fn instance_of(service: &str) -> &str {
    let s = service.strip_prefix("fesd/").unwrap_or(service);
    let s = ["/state", "/command", "/events"]
        .iter()
        .find_map(|suffix| s.strip_suffix(suffix))
        .unwrap_or(s);
    s.trim_end_matches('/')
}

/// Wall-clock now [ns since the Unix epoch] (0 before 1970, saturating far in the future): the
/// origin a session pairs with its monotonic time.
fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<Outcome, AppError> {
    match cli.command {
        Some(Command::Check(args)) => check::run(&args),
        Some(Command::Simulate(args)) => simulate::run(&args),
        Some(Command::Fis(args)) => fis::run(&args),
        Some(Command::Run(args)) => run::run(&args),
        Some(Command::Stop(args)) => stop::run(&args),
        Some(Command::Monitor(args)) => monitor::run(&args),
        None => run::run(&cli.run),
    }
}

#[cfg(test)]
mod tests {
    use super::instance_of;

    #[test]
    fn service_names_reduce_to_the_instance() {
        assert_eq!(instance_of("default"), "default");
        assert_eq!(instance_of("fesd/lab2"), "lab2");
        assert_eq!(instance_of("fesd/lab2/state"), "lab2");
        assert_eq!(instance_of("fesd/lab2/command"), "lab2");
        assert_eq!(instance_of("fesd/lab2/events"), "lab2");
    }
}

//! The command line (architecture.md §3): argument parsing, the one place that prints to the
//! user, and the mapping of every outcome to an exit code.
//!
//! Exit codes: 0 session completed; 1 runtime fault (latched safety fault, device failure);
//! 2 usage or configuration error; 3 stopped by the operator; 4 emergency stop.

mod check;
mod fis;
mod identify;
mod identify_progress;
mod log;
mod monitor;
mod replay;
mod report;
mod run;
mod run_report;
mod simulate;
mod stop;
mod tune;

use std::io::Write as _;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::config::{Config, ConfigError};
use crate::identify::{ActiveError, PassiveError};
use crate::report::ReportError;
pub use crate::session::Outcome;
use crate::session::{PlanError, RunError, SimulateError};
use crate::telemetry::RecorderOpenError;
pub use log::init_logging;
pub use monitor::MonitorArgs;

/// Exit code: session completed.
pub const EXIT_OK: i32 = 0;
/// Longest wait any command accepts [s] (`fesd stop --timeout/--wait-s`, the monitor's
/// times): a session lasts at most a day (`session.duration_s`), so no wait needs longer.
pub const MAX_WAIT_S: f64 = 86_400.0;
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
    /// Log level of the messages fesd writes to stderr besides its one-line errors
    /// (error, warn, info, debug, trace; RUST_LOG overrides it with a filter).
    #[arg(long, global = true, value_name = "LEVEL", default_value = "info")]
    pub log_level: String,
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
    /// The session page of a recording as SVG or PNG (angle, stimulation, cycles, events).
    Report(report::ReportArgs),
    /// Replay a recording through the same loop and compare every output bit for bit.
    Replay(replay::ReplayArgs),
    /// Identify the subject's knee model from a recorded test.
    Identify(identify::IdentifyArgs),
    /// Tune the trajectory controller in simulation (tracking, energy).
    Tune(tune::TuneArgs),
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
    #[arg(long, allow_negative_numbers = true, value_name = "S")]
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
    #[arg(
        long,
        allow_negative_numbers = true,
        value_name = "S",
        default_value_t = 2.0
    )]
    pub timeout: f64,
    /// Wait until the session has ended.
    #[arg(long)]
    pub wait: bool,
    /// Seconds --wait waits at most.
    #[arg(
        long = "wait-s",
        allow_negative_numbers = true,
        value_name = "S",
        default_value_t = 30.0
    )]
    pub wait_s: f64,
}

/// Arguments of `simulate`.
#[derive(Debug, Args, Clone, Default)]
pub struct SimulateArgs {
    /// Configuration.
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Simulated session length in seconds (overrides session.duration_s).
    #[arg(long, allow_negative_numbers = true, value_name = "S")]
    pub duration: Option<f64>,
    /// Recording path (overrides session.record).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Do not print the summary.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// An error that ends the command, with the exit code it maps to. Library rooms report typed
/// errors (the first variants); the last three are sentences the CLI composes itself about
/// its own arguments and files.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// An invalid configuration.
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// A configuration that cannot become a session.
    #[error("{0}")]
    Plan(#[from] PlanError),
    /// A real-time session that could not start.
    #[error("{0}")]
    Run(#[from] RunError),
    /// A simulation that could not run.
    #[error("{0}")]
    Simulate(#[from] SimulateError),
    /// A recording that could not be created.
    #[error("{0}")]
    Recording(#[from] RecorderOpenError),
    /// A report that could not be made.
    #[error("{0}")]
    Report(#[from] ReportError),
    /// Wrong usage (missing argument, bad combination, unusable output path).
    #[error("{0}")]
    Usage(String),
    /// An input file (FIS, recording) is malformed.
    #[error("{0}")]
    Input(String),
    /// A failure while running (device, output, iceoryx2).
    #[error("{0}")]
    Runtime(String),
    /// A passive identification that produced no model.
    #[error("{0}")]
    Identify(#[from] PassiveError),
    /// An active identification that produced no model.
    #[error("{0}")]
    IdentifyActive(#[from] ActiveError),
    /// A tuning that could not start or found no design.
    #[error("{0}")]
    Tune(#[from] crate::tune::TuneError),
}

impl AppError {
    /// The exit code of this error.
    #[must_use]
    pub fn exit_code(&self) -> i32 {
        match self {
            AppError::Config(_) | AppError::Plan(_) | AppError::Usage(_) | AppError::Input(_) => {
                EXIT_USAGE
            }
            AppError::Run(e) if e.is_usage() => EXIT_USAGE,
            AppError::Simulate(SimulateError::NoDuration) => EXIT_USAGE,
            AppError::Recording(RecorderOpenError::Write { .. }) => EXIT_FAULT,
            AppError::Recording(_) => EXIT_USAGE,
            AppError::Report(ReportError::Draw(_) | ReportError::Write { .. }) => EXIT_FAULT,
            AppError::Report(_) => EXIT_USAGE,
            AppError::Identify(e) if e.is_bad_input() => EXIT_USAGE,
            AppError::IdentifyActive(e) if e.is_bad_input() => EXIT_USAGE,
            AppError::Tune(e) if e.is_bad_input() => EXIT_USAGE,
            AppError::Run(_)
            | AppError::Simulate(_)
            | AppError::Runtime(_)
            | AppError::Identify(_)
            | AppError::IdentifyActive(_)
            | AppError::Tune(_) => EXIT_FAULT,
        }
    }
}

/// The exit code of a session's outcome (architecture.md §3).
#[must_use]
pub fn exit_code(outcome: &Outcome) -> i32 {
    match outcome {
        Outcome::Completed => EXIT_OK,
        Outcome::Faulted(_) => EXIT_FAULT,
        Outcome::Stopped => EXIT_STOPPED,
        Outcome::EmergencyStopped => EXIT_EMERGENCY,
    }
}

/// Write `line` to stdout. A closed or broken stdout changes nothing about the session: the
/// error is ignored (a diagnostic must never panic, issue 11).
pub fn say(line: &str) {
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

/// Write `line` to stderr, with the same rule as [`say`].
pub fn tell(line: &str) {
    let _ = writeln!(std::io::stderr().lock(), "{line}");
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

/// Print a command-line parse error and return the exit code: `--help` and `--version` as
/// clap renders them (exit 0); a usage error as one line with clap's tip, if any, and a hint
/// where the options are listed (exit 2), instead of clap's three to five lines.
pub fn report_usage_error(e: &clap::Error) -> u8 {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        say(e.render().to_string().trim_end());
        return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
            EXIT_USAGE as u8
        } else {
            EXIT_OK as u8
        };
    }
    tell(&usage_error_line(&e.render().to_string()));
    EXIT_USAGE as u8
}

/// clap's rendered error (`error: …`, an optional `tip: …`, a usage block, `For more
/// information, try '…'`) as one line.
fn usage_error_line(rendered: &str) -> String {
    let mut lines = rendered.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines
        .next()
        .unwrap_or("invalid command line")
        .trim_start_matches("error: ");
    let mut out = format!("fesd: {first}");
    let mut command = None;
    for l in lines {
        if let Some(tip) = l.strip_prefix("tip: ") {
            out.push_str(&format!(" ({tip})"));
        } else if let Some(usage) = l.strip_prefix("Usage: ") {
            // `fesd run [OPTIONS]` → `fesd run`: the command whose options to list.
            let words: Vec<&str> = usage
                .split_whitespace()
                .take_while(|w| !w.starts_with(['[', '<', '-']))
                .collect();
            command.get_or_insert(words.join(" "));
        }
    }
    let command = command.filter(|c| !c.is_empty());
    out.push_str(&format!(
        "; see '{} --help'",
        command.as_deref().unwrap_or("fesd")
    ));
    out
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

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<Outcome, AppError> {
    match cli.command {
        Some(Command::Check(args)) => check::run(&args),
        Some(Command::Simulate(args)) => simulate::run(&args),
        Some(Command::Fis(args)) => fis::run(&args),
        Some(Command::Run(args)) => run::run(&args),
        Some(Command::Stop(args)) => stop::run(&args),
        Some(Command::Monitor(args)) => monitor::run(&args),
        Some(Command::Report(args)) => report::run(&args),
        Some(Command::Replay(args)) => replay::run(&args),
        Some(Command::Identify(args)) => identify::run(&args),
        Some(Command::Tune(args)) => tune::run(&args),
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

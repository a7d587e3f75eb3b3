//! `fesd monitor [--service NAME] [--plain ...]`: the operator's live view of the session
//! running as NAME (its `telemetry.instance`). The terminal view needs a terminal on stdout;
//! `--plain` prints one text line per interval instead (SSH sessions, logs, tests).
//!
//! Exit codes: 0 the operator quit (the session is never stopped by quitting); 1 the monitor
//! failed (iceoryx2 or the terminal); 2 usage, or no terminal without `--plain`.

use std::io::IsTerminal;
use std::time::Duration;

use clap::Args;

use super::{AppError, Outcome, instance_of};
use crate::monitor::app::QuitOnSignals;
use crate::monitor::{MonitorError, PlainOptions, run_plain, run_tui};

/// Arguments of `monitor`.
#[derive(Debug, Args, Clone)]
pub struct MonitorArgs {
    /// Instance of the session (telemetry.instance; NAME of fesd@NAME).
    #[arg(long, value_name = "NAME", default_value = "default")]
    pub service: String,
    /// Text mode: one line per interval with the key figures, no keys (for SSH and logs).
    #[arg(long)]
    pub plain: bool,
    /// Seconds between the text mode's lines.
    #[arg(
        long,
        allow_negative_numbers = true,
        value_name = "S",
        default_value_t = 1.0,
        requires = "plain"
    )]
    pub interval: f64,
    /// Text mode: stop after N lines.
    #[arg(long, value_name = "N", requires = "plain")]
    pub count: Option<u64>,
    /// Text mode: stop after S seconds.
    #[arg(
        long,
        allow_negative_numbers = true,
        value_name = "S",
        requires = "plain"
    )]
    pub duration: Option<f64>,
    /// Seconds of knee angle the scrolling plot shows.
    #[arg(long, allow_negative_numbers = true, value_name = "S", default_value_t = crate::monitor::view::DEFAULT_WINDOW_S)]
    pub window: f64,
}

/// `--service` takes the instance name; the service prefix and suffix are accepted too, as
/// users copy them from the monitor's own "waiting for fesd/NAME/state".
fn seconds(v: f64, flag: &str) -> Result<Duration, AppError> {
    match Duration::try_from_secs_f64(v) {
        Ok(d) if !d.is_zero() && v <= super::MAX_WAIT_S => Ok(d),
        _ => Err(AppError::Usage(format!(
            "{flag} {}: give a number of seconds > 0 and at most {}",
            crate::config::fmt_num(v),
            super::MAX_WAIT_S
        ))),
    }
}

fn runtime(e: MonitorError) -> AppError {
    AppError::Runtime(e.to_string())
}

pub(super) fn run(args: &MonitorArgs) -> Result<Outcome, AppError> {
    let instance = instance_of(&args.service);
    if instance.is_empty() {
        return Err(AppError::Usage(
            "--service needs an instance name, e.g. --service default".to_string(),
        ));
    }
    let window_s = seconds(args.window, "--window")?.as_secs_f64();
    if args.plain {
        let opts = PlainOptions {
            instance: instance.to_string(),
            interval: seconds(args.interval, "--interval")?,
            count: args.count,
            duration: args
                .duration
                .map(|d| seconds(d, "--duration"))
                .transpose()?,
        };
        let signals = QuitOnSignals::install().map_err(runtime)?;
        let mut out = std::io::stdout().lock();
        run_plain(&opts, &mut out, signals.flag()).map_err(runtime)?;
        return Ok(Outcome::Completed);
    }
    if !std::io::stdout().is_terminal() {
        return Err(AppError::Usage(
            "fesd monitor needs a terminal, and stdout is not one; use fesd monitor --plain for one text line per interval".to_string(),
        ));
    }
    run_tui(instance, window_s).map_err(runtime)?;
    Ok(Outcome::Completed)
}

//! `fesd stop [--service NAME] [--emergency] [--wait]`: send STOP (ramp down, then Stop) or
//! EMERGENCY_STOP (zero output at once) to a running session through its iceoryx2 command
//! service `fesd/NAME/command`, and report the daemon's answer.
//!
//! Exit codes: 0 the session accepted the command (and, with `--wait`, has ended); 1 no session
//! runs as NAME, it refused, did not answer, or did not end in time; 2 usage.

use std::time::Duration;

use super::{AppError, Outcome, StopArgs, instance_of};
use crate::telemetry::CommandClient;
use crate::telemetry::live::{
    COMMAND_EMERGENCY_STOP, COMMAND_STOP, REPLY_ACCEPTED, REPLY_SESSION_ENDED,
};

/// `--service` takes the instance name (`default`, or NAME of `fesd@NAME`); the service
/// prefix and suffix are accepted too, as users copy them from logs.
fn seconds(v: f64, flag: &str) -> Result<Duration, AppError> {
    match Duration::try_from_secs_f64(v) {
        Ok(d) if v <= super::MAX_WAIT_S => Ok(d),
        _ => Err(AppError::Usage(format!(
            "{flag} {}: give a number of seconds from 0 to {}",
            crate::config::fmt_num(v),
            super::MAX_WAIT_S
        ))),
    }
}

pub(super) fn run(args: &StopArgs) -> Result<Outcome, AppError> {
    let instance = instance_of(&args.service);
    if instance.is_empty() {
        return Err(AppError::Usage(
            "--service needs an instance name, e.g. --service default".to_string(),
        ));
    }
    let timeout = seconds(args.timeout, "--timeout")?;
    let (code, name) = if args.emergency {
        (COMMAND_EMERGENCY_STOP, "EMERGENCY_STOP")
    } else {
        (COMMAND_STOP, "STOP")
    };
    let client = CommandClient::connect(instance).map_err(|e| AppError::Runtime(e.to_string()))?;
    let reply = client
        .send(code, timeout)
        .map_err(|e| AppError::Runtime(e.to_string()))?;
    match reply.status {
        REPLY_ACCEPTED => println!("fesd/{instance}: {name} accepted after tick {}", reply.tick),
        REPLY_SESSION_ENDED => {
            return Err(AppError::Runtime(format!(
                "fesd/{instance}: the session has already ended; nothing to stop"
            )));
        }
        other => {
            return Err(AppError::Runtime(format!(
                "fesd/{instance} refused {name} (status {other})"
            )));
        }
    }
    if args.wait {
        let wait = seconds(args.wait_s, "--wait-s")?;
        if !client.wait_for_session_end(wait) {
            return Err(AppError::Runtime(format!(
                "fesd/{instance} accepted {name} but did not report the end of its session within {wait:?}"
            )));
        }
        println!("fesd/{instance}: session ended");
    }
    Ok(Outcome::Completed)
}

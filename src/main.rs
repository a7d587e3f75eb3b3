//! The `fesd` binary: parse, run, map the outcome to an exit code. Nothing else lives here.

use std::process::ExitCode;

use clap::Parser as _;

fn main() -> ExitCode {
    // A panic is a bug; it must still reach the user as one line and exit code 1, and the
    // hook itself must never fail (a closed stderr is ignored, never a second panic).
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        fesd::cli::tell(&format!(
            "fesd: internal error{at}: {msg} (this is a bug; please report it)"
        ));
    }));
    let cli = match fesd::cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return ExitCode::from(fesd::cli::report_usage_error(&e)),
    };
    fesd::cli::init_logging(&cli.log_level);
    let code = match std::panic::catch_unwind(move || fesd::cli::run(cli)) {
        Ok(Ok(outcome)) => {
            if let fesd::cli::Outcome::Faulted(msg) = &outcome {
                fesd::cli::tell(&format!("fesd: {msg}"));
            }
            fesd::cli::exit_code(&outcome)
        }
        Ok(Err(e)) => {
            fesd::cli::tell(&format!("fesd: {e}"));
            e.exit_code()
        }
        Err(_) => fesd::cli::EXIT_FAULT,
    };
    ExitCode::from(u8::try_from(code).unwrap_or(1))
}

//! The one `tracing` subscriber of the process, set up in `main`: everything outside the rt
//! thread logs through `tracing` (the rt thread logs nothing; the recorder and bridge threads
//! turn its counters into events).
//!
//! `--log-level LEVEL` sets the level; `RUST_LOG` (an env-filter expression) overrides it.
//! On a terminal or a pipe a line reads `fesd: message` (`fesd: warning: ...` for warnings);
//! under systemd (stderr connected to the journal, `JOURNAL_STREAM`) it is `<N>message` with
//! the syslog priority N and no timestamp, since journald stamps and classifies lines itself.
//!
//! A closed or broken stderr changes nothing: every write error is swallowed here, so no log
//! line can panic or abort a stop path (issue 11).

use std::fmt;
use std::io::{self, Write};

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields, MakeWriter};
use tracing_subscriber::registry::LookupSpan;

/// How lines are framed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Framing {
    /// `fesd: warning: message`.
    Terminal,
    /// `<4>message` (sd-daemon(3) priority prefixes).
    Journal,
}

/// The line format (see the module doc).
struct LineFormat(Framing);

impl<S, N> FormatEvent<S, N> for LineFormat
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut w: Writer<'_>,
        event: &Event<'_>,
    ) -> fmt::Result {
        let level = *event.metadata().level();
        match self.0 {
            Framing::Journal => write!(w, "<{}>", syslog_priority(level))?,
            Framing::Terminal => {
                w.write_str("fesd: ")?;
                match level {
                    Level::ERROR => w.write_str("error: ")?,
                    Level::WARN => w.write_str("warning: ")?,
                    Level::INFO => {}
                    Level::DEBUG => w.write_str("debug: ")?,
                    Level::TRACE => w.write_str("trace: ")?,
                }
            }
        }
        ctx.field_format().format_fields(w.by_ref(), event)?;
        writeln!(w)
    }
}

/// The syslog priority journald reads from a `<N>` prefix.
fn syslog_priority(level: Level) -> u8 {
    match level {
        Level::ERROR => 3,
        Level::WARN => 4,
        Level::INFO => 6,
        Level::DEBUG | Level::TRACE => 7,
    }
}

/// stderr, with every error swallowed.
struct QuietStderr;

impl Write for QuietStderr {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let _ = io::stderr().lock().write_all(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        let _ = io::stderr().lock().flush();
        Ok(())
    }
}

impl<'a> MakeWriter<'a> for QuietStderr {
    type Writer = QuietStderr;

    fn make_writer(&'a self) -> Self::Writer {
        QuietStderr
    }
}

/// True when stderr is the journal stream systemd gave this service (`JOURNAL_STREAM` names
/// its device and inode).
fn stderr_is_journal() -> bool {
    use std::os::unix::fs::MetadataExt as _;
    let Ok(stream) = std::env::var("JOURNAL_STREAM") else {
        return false;
    };
    let Some((dev, ino)) = stream.split_once(':') else {
        return false;
    };
    let Ok(meta) = std::fs::metadata("/proc/self/fd/2") else {
        return false;
    };
    dev.parse::<u64>().is_ok_and(|d| d == meta.dev())
        && ino.parse::<u64>().is_ok_and(|i| i == meta.ino())
}

/// Install the process's subscriber at `level` (overridden by `RUST_LOG`). An unusable level
/// falls back to `info` and says so once.
pub fn init_logging(level: &str) {
    let (filter, bad_level) = match std::env::var("RUST_LOG") {
        Ok(spec) if !spec.trim().is_empty() => (EnvFilter::new(spec), None),
        _ => match level.parse::<Level>() {
            Ok(l) => (EnvFilter::new(l.as_str()), None),
            Err(_) => (EnvFilter::new("info"), Some(level.to_string())),
        },
    };
    let framing = if stderr_is_journal() {
        Framing::Journal
    } else {
        Framing::Terminal
    };
    let subscriber = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(QuietStderr)
        .event_format(LineFormat(framing))
        .finish();
    // A second initialisation (tests calling the CLI in-process) keeps the first subscriber.
    let _ = tracing::subscriber::set_global_default(subscriber);
    if let Some(l) = bad_level {
        tracing::warn!(
            "--log-level {l:?} is not a level (error, warn, info, debug, trace); using info"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn journald_priorities_follow_syslog() {
        assert_eq!(syslog_priority(Level::ERROR), 3);
        assert_eq!(syslog_priority(Level::WARN), 4);
        assert_eq!(syslog_priority(Level::INFO), 6);
        assert_eq!(syslog_priority(Level::DEBUG), 7);
    }

    #[test]
    fn without_journal_stream_stderr_is_not_the_journal() {
        // SAFETY-free check: only reads the environment of this test process.
        if std::env::var_os("JOURNAL_STREAM").is_none() {
            assert!(!stderr_is_journal());
        }
    }
}

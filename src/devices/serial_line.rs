//! The `serial-line` goniometer protocol (devices.md §4.2), pure: bytes in, samples out.
//!
//! * [`parse_line`] — one labelled line (`seq:1041 t_us:10410388 adc0:512`) → [`LineFields`];
//! * [`LineSplitter`] — a byte stream → lines of at most [`LINE_MAX_BYTES`], overlong lines
//!   discarded to the next `\n` and counted;
//! * [`SerialLineAdapter`] — the adapter state machine: `seq`/`t_us` validation, gaps,
//!   duplicates, backwards jumps and sensor restarts, the sample period (configured or measured
//!   over the first second), the start-up skip of the Arduino reset, backlog and garbage.
//!
//! Invariants: no I/O, no allocation, no panic on any input; every line that is not a valid
//! sample is counted, and a rejected sample is delivered with its status (the conditioning
//! refuses it) but never advances the adapter's notion of the last good sample. Rail and
//! plausibility are the conditioning's checks (devices.md §4.7), not the adapter's.

use super::{GonioFault, RawSample, SampleBuf, SampleStatus};
use crate::config::GonioSignal;

/// Longest line [bytes] without its `\n` (devices.md §4.2).
pub const LINE_MAX_BYTES: usize = 120;
/// Most `label:value` parts one line can carry (a 120-byte line has at most 40 `a:1` parts).
const PARTS_MAX: usize = LINE_MAX_BYTES / 3 + 1;
/// Consistent samples after a backwards jump that make a sensor restart (devices.md §4.2).
pub const RESTART_CONSISTENT_SAMPLES: u32 = 3;
/// Unparseable lines in a row, after the first valid line, that latch a garbage fault
/// (devices.md §5.4 "too many parse errors"; a default to settle on the bench).
pub const GARBAGE_LINES_FOR_FAULT: u32 = 10;
/// Samples in a row with a sample time inconsistent with their counter that latch a fault.
pub const CLOCK_ERRORS_FOR_FAULT: u32 = 3;
/// Lowest accepted ratio of Δt to the expected d·period (devices.md §4.2).
pub const DT_RATIO_MIN: f64 = 0.5;
/// Highest accepted ratio of Δt to the expected d·period.
pub const DT_RATIO_MAX: f64 = 2.0;
/// Device time over which the period is measured when not configured [µs] (§4.2: the first
/// second).
pub const PERIOD_MEASURE_US: u32 = 1_000_000;
/// How long after open input is ignored until the first valid line: the Arduino resets when
/// the port opens (§4.2) [ns].
pub const RESET_SKIP_NS: u64 = 3_000_000_000;

/// The fields fesd uses from one line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFields {
    /// Sample counter.
    pub seq: u32,
    /// Device sampling time [µs].
    pub t_us: u32,
    /// `adc0` counts or `knee_mV` millivolts, per `goniometer.signal`.
    pub value: f64,
}

/// Why a line is not a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineError {
    /// Only labels, no values (a plotter header): skipped, counted.
    Header,
    /// A part without `label:` (an unlabelled plotter line): skipped, counted.
    Unlabelled,
    /// A bad label or value, NaN/inf, a duplicate label, a missing required label, a
    /// non-UTF-8 byte: a parse error.
    Malformed,
    /// `adc0` outside 0..2^adc_bits−1.
    OutOfRange,
}

fn is_sep(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b',')
}

fn valid_label(l: &[u8]) -> bool {
    match l.split_first() {
        Some((&c, rest)) => {
            (c.is_ascii_alphabetic() || c == b'_')
                && rest.iter().all(|&c| c.is_ascii_alphanumeric() || c == b'_')
        }
        None => false,
    }
}

/// A decimal integer or fraction: optional sign, digits, at most one point, at least one
/// digit (so NaN, inf and exponents are refused before `str::parse` sees them).
fn number(v: &[u8]) -> Option<f64> {
    let digits = v
        .strip_prefix(b"-")
        .or_else(|| v.strip_prefix(b"+"))
        .unwrap_or(v);
    let points = digits.iter().filter(|&&b| b == b'.').count();
    let ok = points <= 1
        && digits.iter().any(u8::is_ascii_digit)
        && digits.iter().all(|&b| b.is_ascii_digit() || b == b'.');
    if !ok {
        return None;
    }
    std::str::from_utf8(v).ok()?.parse::<f64>().ok()
}

fn integer_u32(v: &[u8]) -> Option<u32> {
    if v.is_empty() || !v.iter().all(u8::is_ascii_digit) {
        return None;
    }
    std::str::from_utf8(v).ok()?.parse::<u32>().ok()
}

/// Parse one line (without `\n`; a trailing `\r` is stripped here).
pub fn parse_line(line: &[u8], signal: GonioSignal, adc_bits: u8) -> Result<LineFields, LineError> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    if line.len() > LINE_MAX_BYTES {
        return Err(LineError::Malformed);
    }
    let want = match signal {
        GonioSignal::Adc0 => &b"adc0"[..],
        GonioSignal::KneeMv => &b"knee_mV"[..],
    };
    let mut labels: [&[u8]; PARTS_MAX] = [&[]; PARTS_MAX];
    let (mut n_parts, mut n_valued) = (0, 0);
    let (mut seq, mut t_us, mut value) = (None, None, None);
    for part in line.split(|&b| is_sep(b)).filter(|p| !p.is_empty()) {
        let Some(colon) = part.iter().position(|&b| b == b':') else {
            // A bare label is a header part; a bare number an unlabelled value.
            return Err(match valid_label(part) {
                true if n_valued == 0 => LineError::Header,
                true => LineError::Malformed,
                false if number(part).is_some() => LineError::Unlabelled,
                false => LineError::Malformed,
            });
        };
        let (label, v) = (&part[..colon], &part[colon + 1..]);
        if !valid_label(label) || n_parts == PARTS_MAX || labels[..n_parts].contains(&label) {
            return Err(LineError::Malformed);
        }
        labels[n_parts] = label;
        n_parts += 1;
        if v.is_empty() {
            continue; // `label:` alone, a header part
        }
        n_valued += 1;
        match label {
            b"seq" => seq = Some(integer_u32(v).ok_or(LineError::Malformed)?),
            b"t_us" => t_us = Some(integer_u32(v).ok_or(LineError::Malformed)?),
            l if l == want => value = Some(number(v).ok_or(LineError::Malformed)?),
            _ => {
                number(v).ok_or(LineError::Malformed)?;
            }
        }
    }
    if n_valued == 0 {
        return Err(if n_parts == 0 {
            LineError::Unlabelled
        } else {
            LineError::Header
        });
    }
    let (Some(seq), Some(t_us), Some(value)) = (seq, t_us, value) else {
        return Err(LineError::Malformed);
    };
    if signal == GonioSignal::Adc0 {
        let full = f64::from((1u32 << adc_bits.min(31)) - 1);
        if value.fract() != 0.0 || !(0.0..=full).contains(&value) {
            return Err(LineError::OutOfRange);
        }
    }
    Ok(LineFields { seq, t_us, value })
}

/// What [`LineSplitter::push_byte`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitEvent {
    /// Nothing yet.
    None,
    /// A line is complete: read it with [`LineSplitter::line`].
    Line,
    /// An overlong line ended (its bytes were discarded).
    Overlong,
}

/// Splits bytes into lines of at most [`LINE_MAX_BYTES`] (+ an optional `\r`).
#[derive(Debug, Clone)]
pub struct LineSplitter {
    buf: [u8; LINE_MAX_BYTES + 1],
    len: usize,
    overlong: bool,
    ready: bool,
}

impl Default for LineSplitter {
    fn default() -> Self {
        Self {
            buf: [0; LINE_MAX_BYTES + 1],
            len: 0,
            overlong: false,
            ready: false,
        }
    }
}

impl LineSplitter {
    /// Take one byte.
    pub fn push_byte(&mut self, b: u8) -> SplitEvent {
        if self.ready {
            self.ready = false;
            self.len = 0;
        }
        if b == b'\n' {
            if std::mem::take(&mut self.overlong) {
                self.len = 0;
                return SplitEvent::Overlong;
            }
            self.ready = true;
            return SplitEvent::Line;
        }
        if self.overlong {
            return SplitEvent::None;
        }
        if self.len == self.buf.len() {
            self.overlong = true;
            return SplitEvent::None;
        }
        self.buf[self.len] = b;
        self.len += 1;
        SplitEvent::None
    }

    /// The completed line (valid right after [`SplitEvent::Line`]).
    #[must_use]
    pub fn line(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

/// Counters of the adapter (for `/fesd/event` and `fesd check`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LineCounters {
    /// Valid samples delivered.
    pub samples: u64,
    /// Lines skipped before the first valid line (Arduino reset).
    pub skipped_at_start: u64,
    /// Header and unlabelled lines skipped.
    pub headers: u64,
    /// Lines that could not be parsed (overlong included).
    pub parse_errors: u64,
    /// Samples lost according to `seq`.
    pub lost: u64,
    /// Duplicate or stale samples (same `seq`, or same `t_us`).
    pub stale: u64,
    /// Samples whose `seq` went backwards.
    pub backwards: u64,
    /// Samples whose `t_us` does not fit their `seq`.
    pub clock_errors: u64,
    /// Sensor restarts resynchronised while idle.
    pub restarts: u64,
    /// Polls that found a backlog (more than twice the expected samples).
    pub backlogs: u64,
}

/// Settings of the adapter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSettings {
    /// `goniometer.signal`.
    pub signal: GonioSignal,
    /// `goniometer.adc_bits`.
    pub adc_bits: u8,
    /// `goniometer.adc_vref_v`.
    pub adc_vref_v: f64,
    /// `goniometer.sample_rate_hz`, if configured.
    pub sample_rate_hz: Option<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Chain {
    seq: u32,
    t_us: u32,
    consistent: u32,
}

/// The serial-line adapter state machine over a byte stream.
#[derive(Debug, Clone)]
pub struct SerialLineAdapter {
    settings: LineSettings,
    splitter: LineSplitter,
    opened_ns: u64,
    synced: bool,
    last: Option<(u32, u32)>,
    candidate: Option<Chain>,
    period_us: Option<f64>,
    measure_from: Option<(u32, u32)>,
    garbage_run: u32,
    clock_run: u32,
    /// What the adapter counted.
    pub counters: LineCounters,
}

impl SerialLineAdapter {
    /// A new adapter; `opened_ns` is when the port was opened (the reset skip starts there).
    #[must_use]
    pub fn new(settings: LineSettings, opened_ns: u64) -> Self {
        let period_us = settings
            .sample_rate_hz
            .filter(|r| r.is_finite() && *r > 0.0)
            .map(|r| 1e6 / r);
        Self {
            settings,
            splitter: LineSplitter::default(),
            opened_ns,
            synced: false,
            last: None,
            candidate: None,
            period_us,
            measure_from: None,
            garbage_run: 0,
            clock_run: 0,
            counters: LineCounters::default(),
        }
    }

    /// The sample period [µs]: configured, or measured (`None` until measured).
    #[must_use]
    pub fn period_us(&self) -> Option<f64> {
        self.period_us
    }

    /// True once the first valid line arrived.
    #[must_use]
    pub fn synced(&self) -> bool {
        self.synced
    }

    /// Feed `bytes` received at `now_ns`; samples go to `out`. `stimulating` says whether a
    /// sensor restart is a fault (during stimulation) or resynchronised (idle).
    pub fn feed(
        &mut self,
        bytes: &[u8],
        now_ns: u64,
        stimulating: bool,
        out: &mut SampleBuf,
    ) -> Result<(), GonioFault> {
        for &b in bytes {
            match self.splitter.push_byte(b) {
                SplitEvent::None => {}
                SplitEvent::Overlong => self.bad_line(now_ns, out)?,
                SplitEvent::Line => {
                    let parsed = parse_line(
                        self.splitter.line(),
                        self.settings.signal,
                        self.settings.adc_bits,
                    );
                    match parsed {
                        Ok(f) => self.on_fields(f, now_ns, stimulating, out)?,
                        Err(LineError::Header | LineError::Unlabelled) => {
                            self.counters.headers += 1;
                        }
                        Err(LineError::Malformed | LineError::OutOfRange) => {
                            self.bad_line(now_ns, out)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Judge whether `n` samples in one poll spanning `poll_dt_ns` are a backlog (more than
    /// twice the expected number); counted, the samples are all kept.
    pub fn note_poll(&mut self, n: usize, poll_dt_ns: u64) -> bool {
        let Some(p) = self.period_us else {
            return false;
        };
        let expected = (poll_dt_ns as f64 / 1e3 / p).max(1.0);
        let backlog = n as f64 > 2.0 * expected;
        if backlog {
            self.counters.backlogs += 1;
        }
        backlog
    }

    fn bad_line(&mut self, now_ns: u64, out: &mut SampleBuf) -> Result<(), GonioFault> {
        if !self.synced && now_ns.saturating_sub(self.opened_ns) <= RESET_SKIP_NS {
            self.counters.skipped_at_start += 1;
            return Ok(());
        }
        self.counters.parse_errors += 1;
        self.garbage_run += 1;
        out.push(RawSample {
            t_host_ns: now_ns,
            raw: f64::NAN,
            volts: f64::NAN,
            status: SampleStatus::ParseError,
            ..RawSample::default()
        });
        if self.garbage_run >= GARBAGE_LINES_FOR_FAULT {
            return Err(GonioFault::Garbage);
        }
        Ok(())
    }

    fn volts(&self, value: f64) -> f64 {
        match self.settings.signal {
            GonioSignal::Adc0 => {
                let full = f64::from((1u32 << self.settings.adc_bits.min(31)) - 1);
                value / full * self.settings.adc_vref_v
            }
            GonioSignal::KneeMv => value / 1000.0,
        }
    }

    fn on_fields(
        &mut self,
        f: LineFields,
        now_ns: u64,
        stimulating: bool,
        out: &mut SampleBuf,
    ) -> Result<(), GonioFault> {
        self.synced = true;
        self.garbage_run = 0;
        let status = self.judge(f, stimulating)?;
        if matches!(status, SampleStatus::Ok | SampleStatus::Gap) {
            self.counters.samples += 1;
        }
        out.push(RawSample {
            t_host_ns: now_ns,
            raw: f.value,
            volts: self.volts(f.value),
            seq: f.seq,
            t_dev_us: f.t_us,
            status,
            ..RawSample::default()
        });
        Ok(())
    }

    /// Validation steps 2 and 3 of devices.md §4.2.
    fn judge(&mut self, f: LineFields, stimulating: bool) -> Result<SampleStatus, GonioFault> {
        let Some((last_seq, last_t)) = self.last else {
            self.accept(f);
            return Ok(SampleStatus::Ok);
        };
        let d = f.seq.wrapping_sub(last_seq);
        if d == 0 {
            self.counters.stale += 1;
            return Ok(SampleStatus::Stale);
        }
        if d >= 1 << 31 {
            self.counters.backwards += 1;
            return self.restart_candidate(f, stimulating);
        }
        // A sample consistent with the old chain: a pending restart was a stray line.
        self.candidate = None;
        let dt = f.t_us.wrapping_sub(last_t);
        if dt == 0 {
            self.counters.stale += 1;
            return Ok(SampleStatus::Stale);
        }
        if !self.dt_fits(d, dt) {
            self.counters.clock_errors += 1;
            self.clock_run += 1;
            if self.clock_run >= CLOCK_ERRORS_FOR_FAULT {
                return Err(GonioFault::ClockInconsistent);
            }
            return Ok(SampleStatus::Implausible);
        }
        self.clock_run = 0;
        self.measure(f);
        self.accept(f);
        if d == 1 {
            Ok(SampleStatus::Ok)
        } else {
            self.counters.lost += u64::from(d - 1);
            Ok(SampleStatus::Gap)
        }
    }

    fn dt_fits(&self, d: u32, dt: u32) -> bool {
        if dt >= 1 << 31 {
            return false; // time went backwards
        }
        match self.period_us {
            None => true,
            Some(p) => {
                let r = f64::from(dt) / (f64::from(d) * p);
                (DT_RATIO_MIN..=DT_RATIO_MAX).contains(&r)
            }
        }
    }

    fn accept(&mut self, f: LineFields) {
        self.last = Some((f.seq, f.t_us));
        if self.period_us.is_none() && self.measure_from.is_none() {
            self.measure_from = Some((f.seq, f.t_us));
        }
    }

    fn measure(&mut self, f: LineFields) {
        if self.period_us.is_some() {
            return;
        }
        if let Some((s0, t0)) = self.measure_from {
            let span_us = f.t_us.wrapping_sub(t0);
            let n = f.seq.wrapping_sub(s0);
            if span_us >= PERIOD_MEASURE_US && n > 0 {
                self.period_us = Some(f64::from(span_us) / f64::from(n));
            }
        }
    }

    fn restart_candidate(
        &mut self,
        f: LineFields,
        stimulating: bool,
    ) -> Result<SampleStatus, GonioFault> {
        let chain = match self.candidate {
            Some(c)
                if f.seq.wrapping_sub(c.seq) == 1
                    && (1..1 << 31).contains(&f.t_us.wrapping_sub(c.t_us)) =>
            {
                Chain {
                    seq: f.seq,
                    t_us: f.t_us,
                    consistent: c.consistent + 1,
                }
            }
            _ => Chain {
                seq: f.seq,
                t_us: f.t_us,
                consistent: 1,
            },
        };
        if chain.consistent < RESTART_CONSISTENT_SAMPLES {
            self.candidate = Some(chain);
            return Ok(SampleStatus::Implausible);
        }
        if stimulating {
            return Err(GonioFault::Restarted);
        }
        self.counters.restarts += 1;
        self.candidate = None;
        self.last = Some((chain.seq, chain.t_us));
        Ok(SampleStatus::Ok)
    }
}

#[cfg(test)]
mod tests;

//! The supervisor state machine: stops, sensor and angle checks, the burst bound and the
//! latched faults, around the per-channel limits of [`channel`](super::channel).
//!
//! Owns the order of the checks within a tick and the state carried between ticks. It must
//! not allocate, lock, log, read a clock or panic in [`Supervisor::apply`]; the same inputs
//! give the same outputs. The rules it implements are listed in the module doc of
//! [`crate::safety`].

use super::approved::{ApprovedPw, Output};
use super::channel::{self, Ask, Prev};
use super::flags::{FaultFlags, SafetyCounters, SafetyEvents as E};
use super::limits::{Derived, SafetyLimits};
use crate::config::MAX_CHANNELS;
use crate::control::PwRequest;

/// Supervisor state (`supervisor_state` in `/fesd/state`).
///
/// `Running → RampingDown → Stopped` is the normal stop. `Faulted` and `EmergencyStopped` are
/// final: the first of them reached stays (later faults or an emergency stop only add fault
/// bits). A completed stop (`Stopped`) can still turn into either of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum SupervisorState {
    /// Passing requests through the limits.
    #[default]
    Running = 0,
    /// A normal stop: ramping every channel down at the slew limit.
    RampingDown = 1,
    /// The normal stop finished; output is zero.
    Stopped = 2,
    /// A fault latched; output is zero until a new session.
    Faulted = 3,
    /// Emergency stop; output is zero until a new session.
    EmergencyStopped = 4,
}

impl SupervisorState {
    /// Every state with its snake_case name, in value order: the one table of these names
    /// (recorded events and schema constants, the session summary, the monitor).
    pub const ALL: [(SupervisorState, &'static str); 5] = [
        (SupervisorState::Running, "running"),
        (SupervisorState::RampingDown, "ramping_down"),
        (SupervisorState::Stopped, "stopped"),
        (SupervisorState::Faulted, "faulted"),
        (SupervisorState::EmergencyStopped, "emergency_stopped"),
    ];

    /// The state of a recorded value; `None` for a value no state has.
    #[must_use]
    pub fn from_u8(v: u8) -> Option<Self> {
        Self::ALL.iter().map(|(s, _)| *s).find(|s| *s as u8 == v)
    }

    /// The snake_case name.
    #[must_use]
    pub fn name(self) -> &'static str {
        Self::ALL[self as usize].1
    }
}

/// How a stop was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopKind {
    /// Ramp down, then stop (operator STOP, SIGINT, SIGTERM, session end).
    Normal,
    /// Zero at once (second SIGINT, `fesd stop --emergency`, device e-stop).
    Emergency,
}

/// When a tick runs: its index and its time on the loop's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickTime {
    /// Tick index since session start.
    pub tick: u64,
    /// Time since session start [ns] (monotonic, or virtual in `simulate` and replay).
    pub t_ns: u64,
}

/// What the supervisor knows about the sensor and the devices this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// Newest valid *measured* knee angle [deg] (calibrated and plausibility-checked, not
    /// low-pass filtered; 0 = full extension, positive = flexion); NaN when none. The angle
    /// window is judged on it, so filter lag cannot hide an excursion.
    pub angle_deg: f64,
    /// Age of the newest valid sample at this tick [ns]; `u64::MAX` when there never was one.
    pub sample_age_ns: u64,
    /// The sensor conditioning reported a fault (rail, implausible, spikes) this tick.
    pub sensor_fault: bool,
    /// The loop is healthy this tick: a fresh sample in hand, the goniometer read without
    /// error and the stimulator answered its last command. The deadman latches after
    /// `safety.deadman_ms` without a healthy tick.
    pub healthy: bool,
}

impl Sensed {
    /// A fresh, plausible sample at `angle_deg`, devices healthy.
    #[must_use]
    pub const fn fresh(angle_deg: f64) -> Self {
        Self {
            angle_deg,
            sample_age_ns: 0,
            sensor_fault: false,
            healthy: true,
        }
    }
}

/// Rounding allowance for time limits [ns]: the loop period is a whole number of
/// nanoseconds, so `n` regular ticks can sum to a few hundred ns more than `n · dt_s`; without
/// the allowance a 2 s burst at 600 Hz would lose its last tick to rounding. Far below any
/// period (≥ 500 µs), so it never admits a whole extra tick.
const TIME_SLACK_NS: u64 = 1_000;

/// Continuous-stimulation bookkeeping (see "max_burst_s" in the module doc of `safety`), on
/// the loop's clock: a frozen process ends a burst on its first tick back, however few ticks
/// it ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Burst {
    /// A burst is in progress (output on, or off for less than a rest).
    active: bool,
    /// When the burst began [ns].
    start_ns: u64,
    /// Since when output has been zero within the burst [ns], if it is.
    zero_since_ns: Option<u64>,
    /// Zero output that ends the burst: one pulse period of its frequency [ns].
    rest_ns: u64,
}

/// The supervisor. One per session; it holds the limits and its own state.
///
/// It is not `Clone`: a copy taken before a fault would keep approving after the original
/// latched.
///
/// ```compile_fail
/// fn fork(s: &fesd::safety::Supervisor) -> fesd::safety::Supervisor {
///     s.clone()
/// }
/// ```
///
/// Nor does it hand out an approval outside [`Supervisor::apply`] (there is no `last()`):
///
/// ```compile_fail
/// fn replay(s: &fesd::safety::Supervisor) -> fesd::safety::ApprovedPw {
///     s.last()
/// }
/// ```
#[derive(Debug)]
pub struct Supervisor {
    limits: SafetyLimits,
    d: Derived,
    state: SupervisorState,
    faults: FaultFlags,
    last: Output,
    level_us: [f32; MAX_CHANNELS],
    burst: Burst,
    first_t_ns: Option<u64>,
    unhealthy_since_ns: Option<u64>,
    seen_sample: bool,
    counters: SafetyCounters,
    events: E,
    pending_stop: Option<StopKind>,
}

/// The request of one tick, sanitised.
struct Asked {
    ch: [Ask; MAX_CHANNELS],
    frequency_hz: f32,
    any_on: bool,
}

impl Supervisor {
    /// A supervisor enforcing `limits`, starting from zero output. Only the session's
    /// pipeline builds one (`rt::Pipeline::new`), so every approval a stimulator sees comes
    /// from the one supervisor of its session; code outside the crate cannot make one:
    ///
    /// ```compile_fail
    /// fn second(l: fesd::safety::SafetyLimits) -> fesd::safety::Supervisor {
    ///     fesd::safety::Supervisor::new(l)
    /// }
    /// ```
    ///
    /// Never fails: a limit that is not a usable number allows no output at all (a NaN cap is
    /// a cap of 0). [`SafetyLimits::new`] reports such limits as errors beforehand.
    #[must_use]
    pub(crate) fn new(limits: SafetyLimits) -> Self {
        Self {
            d: Derived::new(&limits),
            limits,
            state: SupervisorState::Running,
            faults: FaultFlags::default(),
            last: Output::ZERO,
            level_us: [0.0; MAX_CHANNELS],
            burst: Burst::default(),
            first_t_ns: None,
            unhealthy_since_ns: None,
            seen_sample: false,
            counters: SafetyCounters::default(),
            events: E::default(),
            pending_stop: None,
        }
    }

    /// The limits in force.
    #[must_use]
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }

    /// Current state.
    #[must_use]
    pub fn state(&self) -> SupervisorState {
        self.state
    }

    /// Latched faults.
    #[must_use]
    pub fn faults(&self) -> FaultFlags {
        self.faults
    }

    /// Totals since the session started.
    #[must_use]
    pub fn counters(&self) -> &SafetyCounters {
        &self.counters
    }

    /// What happened on the last `apply` (and any `latch` after it).
    #[must_use]
    pub fn events(&self) -> E {
        self.events
    }

    /// Ask for a stop; it takes effect on the next `apply`. An emergency stop overrides a
    /// normal one; nothing overrides an emergency stop.
    pub fn request_stop(&mut self, kind: StopKind) {
        self.pending_stop = match (self.pending_stop, kind) {
            (Some(StopKind::Emergency), _) | (_, StopKind::Emergency) => Some(StopKind::Emergency),
            _ => Some(StopKind::Normal),
        };
    }

    /// Latch a fault found outside the supervisor (device, loop, recorder). The state changes
    /// at once (so [`is_finished`](Self::is_finished) is true right after) and output is zero
    /// from the next `apply` on. The bits show in [`events`](Self::events) of the tick just
    /// applied as `FAULT_LATCHED`. Latching `EMERGENCY_STOP` is an emergency stop.
    pub fn latch(&mut self, fault_bits: u32) {
        let new = fault_bits & !self.faults.0;
        if new == 0 {
            return;
        }
        self.faults.0 |= new;
        let mut added = E::FAULT_LATCHED;
        if new & FaultFlags::EMERGENCY_STOP != 0 {
            added |= E::EMERGENCY_STOP;
        }
        let fresh = added & !self.events.0;
        self.events.0 |= added;
        self.counters.count(fresh);
        self.settle_state();
    }

    /// True once output is zero for good (stopped, faulted or emergency-stopped).
    #[must_use]
    pub fn is_finished(&self) -> bool {
        matches!(
            self.state,
            SupervisorState::Stopped | SupervisorState::Faulted | SupervisorState::EmergencyStopped
        )
    }

    /// Turn this tick's request into an approved command (once per tick, in tick order).
    ///
    /// `at` is the tick and its time on the loop's clock: every time limit (sensor silence
    /// before the first sample, the burst bound, the deadman) is measured on it, not in ticks.
    pub fn apply(&mut self, req: &PwRequest, sensed: &Sensed, at: TickTime) -> ApprovedPw {
        let d = self.d;
        let first_t_ns = *self.first_t_ns.get_or_insert(at.t_ns);
        let prev = self.last;
        let prev_on = !prev.is_zero();
        let faults_at_start = self.faults.0;
        let finished_at_start = self.is_finished();
        let mut ev = 0u32;

        // 1. Stops asked for since the last tick.
        match self.pending_stop.take() {
            Some(StopKind::Emergency) => {
                if self.faults.0 & FaultFlags::EMERGENCY_STOP == 0 {
                    ev |= E::EMERGENCY_STOP;
                }
                self.faults.0 |= FaultFlags::EMERGENCY_STOP;
            }
            Some(StopKind::Normal) if self.state == SupervisorState::Running => {
                self.state = SupervisorState::RampingDown;
                ev |= E::STOP_REQUESTED;
            }
            Some(StopKind::Normal) | None => {}
        }

        // 2. The request, sanitised: anything that is not a valid number is "off".
        let asked = self.read_request(req, &mut ev);

        // 3. The sensor: stale, not yet delivering, or implausible → zero on this tick.
        let no_sample = sensed.sample_age_ns == u64::MAX;
        let age_ns = if no_sample && !self.seen_sample {
            // Before the first sample the session start stands in for it.
            at.t_ns.saturating_sub(first_t_ns)
        } else {
            sensed.sample_age_ns
        };
        self.seen_sample |= !no_sample;
        let stale = age_ns > d.sensor_timeout_ns;
        let waiting = no_sample && !stale;
        let implausible = sensed.sensor_fault || (!no_sample && !sensed.angle_deg.is_finite());
        if stale {
            self.faults.0 |= FaultFlags::SENSOR_STALE;
        }
        if implausible {
            self.faults.0 |= FaultFlags::SENSOR_FAULT;
            ev |= E::SENSOR_IMPLAUSIBLE;
        }
        if stale || waiting {
            ev |= E::SENSOR_INHIBIT;
        }
        let sensor_blocks = stale || waiting || implausible;
        // Before the first sample the start-up grace of the stale rule applies instead.
        self.check_deadman(sensed.healthy || !self.seen_sample, at.t_ns);
        self.settle_state();

        // 4. The angle window (judged only on a trustworthy angle). Outside it output is zero;
        //    if stimulation could have resulted (asked for while running, or on last tick),
        //    it is a latched fault.
        let a = sensed.angle_deg;
        let outside =
            !sensor_blocks && a.is_finite() && !(a >= d.angle_min_deg && a <= d.angle_max_deg);
        if outside {
            ev |= E::ANGLE_INHIBIT;
            if (asked.any_on && self.state == SupervisorState::Running) || prev_on {
                self.faults.0 |= FaultFlags::ANGLE_LIMIT;
            }
        }
        self.settle_state();

        // 5. The output.
        let blocked = self.faults.any() || sensor_blocks || outside || self.is_finished();
        let mut out = Output::ZERO;
        if blocked {
            if asked.any_on && finished_at_start {
                ev |= E::FAULT_INHIBIT;
            }
            self.level_us = [0.0; MAX_CHANNELS];
            self.account_burst(false, 0.0, at.t_ns);
        } else {
            let ramping = self.state == SupervisorState::RampingDown;
            out = self.limit_channels(&asked, ramping, &prev, &mut ev);
            // 6. The burst bound: cut at once when stimulation is still asked for after
            //    max_burst_s; the supervisor's own ramp-down at the end of a burst (bounded by
            //    pw cap / slew) is allowed to finish.
            let on = !out.is_zero();
            // This tick's output lasts one period: the burst would then be this long.
            let start_ns = if self.burst.active {
                self.burst.start_ns
            } else {
                at.t_ns
            };
            let elapsed_if_on_ns = at.t_ns.saturating_sub(start_ns).saturating_add(d.period_ns);
            let too_long = elapsed_if_on_ns > d.max_burst_ns.saturating_add(TIME_SLACK_NS);
            if on && too_long && asked.any_on && !ramping {
                self.faults.0 |= FaultFlags::BURST_TOO_LONG;
                ev |= E::BURST_LIMIT;
                out = Output::ZERO;
                self.level_us = [0.0; MAX_CHANNELS];
                self.settle_state();
            }
            self.account_burst(!out.is_zero(), out.frequency_hz(), at.t_ns);
        }
        // 7. A normal stop ends once every channel is at zero, whatever made it zero (an
        //    inhibit that does not latch, like the angle window with nothing delivered, must
        //    not keep the stop from completing).
        if self.state == SupervisorState::RampingDown && out.is_zero() {
            self.state = SupervisorState::Stopped;
            self.level_us = [0.0; MAX_CHANNELS];
            ev |= E::STOPPED;
        }

        if self.faults.0 & !faults_at_start != 0 {
            ev |= E::FAULT_LATCHED;
        }
        self.counters.count(ev);
        self.events = E(ev);
        self.last = out;
        ApprovedPw::stamp(out, at.tick)
    }

    /// The deadman (devices.md §5.2): every tick must have a fresh sample and devices that
    /// answer; after `safety.deadman_ms` of unhealthy ticks without a break the fault latches
    /// (the unhealthy tick itself counts for one period, so at the default 30 ms and 100 Hz
    /// the third unhealthy tick in a row latches).
    fn check_deadman(&mut self, healthy: bool, t_ns: u64) {
        if healthy {
            self.unhealthy_since_ns = None;
            return;
        }
        let since = *self.unhealthy_since_ns.get_or_insert(t_ns);
        let unhealthy_ns = t_ns.saturating_sub(since).saturating_add(self.d.period_ns);
        if unhealthy_ns.saturating_add(TIME_SLACK_NS) >= self.d.deadman_ns {
            self.faults.0 |= FaultFlags::DEADMAN;
        }
    }

    /// Sanitise the request: per configured slot, pulse width and current must be finite and
    /// ≥ 0 (else the slot is off and `INVALID_REQUEST` raised); a slot asks for stimulation
    /// when both are > 0. Output on a slot beyond the configured ones is refused the same way.
    /// A frequency outside the device range turns every slot off.
    fn read_request(&self, req: &PwRequest, ev: &mut u32) -> Asked {
        let d = &self.d;
        let mut ch = [Ask::OFF; MAX_CHANNELS];
        let mut invalid = false;
        for (i, slot) in ch.iter_mut().enumerate() {
            let (pw, cur) = (req.pw_us[i], req.current_ma[i]);
            if i >= d.channels {
                // NaN != 0 too: anything but a plain zero on an unconfigured slot is refused.
                invalid |= pw != 0.0 || cur != 0.0;
                continue;
            }
            let valid = |v: f32| v.is_finite() && v >= 0.0;
            if !(valid(pw) && valid(cur)) {
                invalid = true;
                continue;
            }
            *slot = Ask {
                pw_us: pw,
                current_ma: cur,
                on: pw > 0.0 && cur > 0.0,
            };
        }
        let f = req.frequency_hz;
        let mut any_on = ch.iter().any(|a| a.on);
        if any_on && !(f >= d.frequency_min_hz && f <= d.frequency_max_hz) {
            invalid = true;
            ch = [Ask::OFF; MAX_CHANNELS];
            any_on = false;
        }
        if invalid {
            *ev |= E::INVALID_REQUEST;
        }
        Asked {
            ch,
            frequency_hz: f,
            any_on,
        }
    }

    /// Run the per-channel limits on every configured slot and pick the frequency.
    fn limit_channels(
        &mut self,
        asked: &Asked,
        ramping: bool,
        prev: &Output,
        ev: &mut u32,
    ) -> Output {
        let d = self.d;
        let (prev_pw, prev_cur) = (prev.pw_us(), prev.current_ma());
        let mut pw = [0.0; MAX_CHANNELS];
        let mut cur = [0.0; MAX_CHANNELS];
        for i in 0..MAX_CHANNELS {
            if i >= d.channels {
                self.level_us[i] = 0.0;
                continue;
            }
            let ask = if ramping { Ask::OFF } else { asked.ch[i] };
            let r = channel::limit(
                &d,
                ask,
                Prev {
                    level_us: self.level_us[i],
                    pw_us: prev_pw[i],
                    current_ma: prev_cur[i],
                },
            );
            *ev |= r.events;
            self.level_us[i] = r.level_us;
            pw[i] = r.pw_us;
            cur[i] = r.current_ma;
        }
        // The pulse frequency is a session setting: fixed for the length of a burst.
        let frequency_hz = if !prev.is_zero() {
            if asked.any_on && !ramping && asked.frequency_hz != prev.frequency_hz() {
                *ev |= E::CHANGE_HELD;
            }
            prev.frequency_hz()
        } else if asked.any_on && !ramping {
            asked.frequency_hz
        } else {
            0.0
        };
        Output::new(pw, cur, frequency_hz)
    }

    /// Advance the burst clock to the tick at `t_ns` with output `on` at `frequency_hz`.
    fn account_burst(&mut self, on: bool, frequency_hz: f32, t_ns: u64) {
        let period_ns = self.d.period_ns;
        let b = &mut self.burst;
        if on {
            if !b.active {
                *b = Burst {
                    active: true,
                    start_ns: t_ns,
                    zero_since_ns: None,
                    rest_ns: rest_ns(frequency_hz, period_ns),
                };
            }
            b.zero_since_ns = None;
        } else if b.active {
            let since = *b.zero_since_ns.get_or_insert(t_ns);
            // This tick's zero output lasts one period too.
            let rest = t_ns.saturating_sub(since).saturating_add(period_ns);
            if rest.saturating_add(TIME_SLACK_NS) >= b.rest_ns {
                *b = Burst::default();
            }
        }
    }

    /// Derive the state from the latched faults: an emergency stop, else a fault, is final.
    fn settle_state(&mut self) {
        use SupervisorState as S;
        if self.faults.0 & FaultFlags::EMERGENCY_STOP != 0 && self.state != S::Faulted {
            self.state = S::EmergencyStopped;
        } else if self.faults.any() && !matches!(self.state, S::Faulted | S::EmergencyStopped) {
            self.state = S::Faulted;
        }
    }
}

/// Zero output that ends a burst [ns]: one pulse period (1/f) of the burst's frequency, at
/// least one loop period. A shorter gap may not even drop a pulse on the device (it samples
/// its set-point once per period), so it is not a rest.
fn rest_ns(frequency_hz: f32, period_ns: u64) -> u64 {
    let f = f64::from(frequency_hz);
    if f.is_nan() || f <= 0.0 {
        return period_ns;
    }
    ((1e9 / f).round() as u64).max(period_ns)
}

#[cfg(test)]
mod alloc;
#[cfg(test)]
mod props;
#[cfg(test)]
mod tests;

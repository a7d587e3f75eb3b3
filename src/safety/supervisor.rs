//! The supervisor state machine, its limits, fault flags and counters.

use crate::config::{Config, DeviceCaps};
use crate::control::{MAX_CHANNELS, PwRequest};

/// Latched fault bits (`fault_flags` in `/fesd/state`). Once set, a bit stays set until the
/// supervisor is rebuilt for a new session: there is no clearing method on purpose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultFlags(pub u32);

impl FaultFlags {
    /// No valid sample for longer than `safety.sensor_timeout_ms`.
    pub const SENSOR_STALE: u32 = 1 << 0;
    /// The sensor reported a rail, implausible value, restart or too many bad samples.
    pub const SENSOR_FAULT: u32 = 1 << 1;
    /// Stimulation was requested or delivered while the knee was outside the angle window.
    pub const ANGLE_LIMIT: u32 = 1 << 2;
    /// Continuous stimulation exceeded `safety.max_burst_s`.
    pub const BURST_TOO_LONG: u32 = 1 << 3;
    /// The stimulator reported an error or stopped answering.
    pub const STIMULATOR: u32 = 1 << 4;
    /// A run of loop overruns (`rt.overrun_fault_streak`).
    pub const OVERRUN: u32 = 1 << 5;
    /// The rt heartbeat stalled (seen by the main thread).
    pub const HEARTBEAT: u32 = 1 << 6;
    /// The recorder could not write (clean stop).
    pub const RECORDER: u32 = 1 << 7;
    /// `safety.deadman_ticks` consecutive failed ticks.
    pub const DEADMAN: u32 = 1 << 8;
    /// An emergency stop (operator or device e-stop).
    pub const EMERGENCY_STOP: u32 = 1 << 9;

    /// True when any bit is set.
    #[must_use]
    pub fn any(self) -> bool {
        self.0 != 0
    }

    /// True when all bits of `mask` are set.
    #[must_use]
    pub fn contains(self, mask: u32) -> bool {
        self.0 & mask == mask
    }
}

/// Per-tick event bits: what the supervisor did to this tick's request. The telemetry threads
/// turn rising edges of these into `/fesd/event` messages; the counters hold the totals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SafetyEvents(pub u32);

impl SafetyEvents {
    /// A pulse width was lowered to the subject or device cap.
    pub const PW_CLAMPED: u32 = 1 << 0;
    /// A current was lowered to the subject or device cap.
    pub const CURRENT_CLAMPED: u32 = 1 << 1;
    /// A pulse width was lowered to keep I·PW under the charge cap.
    pub const CHARGE_CLAMPED: u32 = 1 << 2;
    /// A pulse-width change was limited by the slew rate.
    pub const SLEW_LIMITED: u32 = 1 << 3;
    /// Output forced to zero: angle outside the window.
    pub const ANGLE_INHIBIT: u32 = 1 << 4;
    /// Output forced to zero: sensor stale or implausible this tick.
    pub const SENSOR_INHIBIT: u32 = 1 << 5;
    /// Output forced to zero: a fault is latched.
    pub const FAULT_INHIBIT: u32 = 1 << 6;
    /// A pulse width below the device minimum was sent as zero.
    pub const BELOW_DEVICE_MIN: u32 = 1 << 7;
    /// A new fault latched on this tick.
    pub const FAULT_LATCHED: u32 = 1 << 8;
    /// A normal stop began (ramp-down).
    pub const STOP_REQUESTED: u32 = 1 << 9;
    /// An emergency stop happened.
    pub const EMERGENCY_STOP: u32 = 1 << 10;
    /// The ramp-down finished; output is zero.
    pub const STOPPED: u32 = 1 << 11;
}

/// Totals since the session started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SafetyCounters {
    /// Ticks with a pulse-width clamp.
    pub pw_clamps: u64,
    /// Ticks with a current clamp.
    pub current_clamps: u64,
    /// Ticks with a charge clamp.
    pub charge_clamps: u64,
    /// Ticks with a slew limit.
    pub slew_limits: u64,
    /// Ticks with output refused because of the angle window.
    pub angle_inhibits: u64,
    /// Ticks with output refused because of the sensor.
    pub sensor_inhibits: u64,
    /// Ticks with output refused because a fault is latched.
    pub fault_inhibits: u64,
}

/// Supervisor state (`supervisor_state` in `/fesd/state`).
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
    /// Emergency stop; output is zero.
    EmergencyStopped = 4,
}

/// How a stop was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopKind {
    /// Ramp down, then stop (operator STOP, SIGINT, SIGTERM, session end).
    Normal,
    /// Zero at once (second SIGINT, `fesd stop --emergency`, device e-stop).
    Emergency,
}

/// What the supervisor knows about the sensor this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// Filtered knee angle [deg]; NaN when none.
    pub angle_deg: f64,
    /// Age of the newest valid sample at this tick [ns]; `u64::MAX` when there never was one.
    pub sample_age_ns: u64,
    /// The sensor conditioning reported a fault (rail, implausible, restart) this tick.
    pub sensor_fault: bool,
}

/// The limits in force: the lower of the device cap and the subject cap, per quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    /// Pulse-width cap [µs].
    pub pw_max_us: f32,
    /// Smallest non-zero pulse width the device delivers [µs].
    pub pw_min_us: f32,
    /// Current cap [mA].
    pub current_max_ma: f32,
    /// Current resolution of the device [mA].
    pub current_step_ma: f32,
    /// Charge-per-phase cap [µC].
    pub charge_max_uc: f32,
    /// Pulse-width slew limit [µs/s].
    pub pw_slew_us_per_s: f32,
    /// Angle window [deg].
    pub angle_min_deg: f64,
    /// Angle window [deg].
    pub angle_max_deg: f64,
    /// Sensor staleness timeout [ns].
    pub sensor_timeout_ns: u64,
    /// Longest continuous stimulation [s].
    pub max_burst_s: f64,
    /// Frequency range of the device [Hz].
    pub frequency_min_hz: f32,
    /// Frequency range of the device [Hz].
    pub frequency_max_hz: f32,
    /// Loop period [s].
    pub dt_s: f64,
    /// Number of configured channel slots.
    pub channels: usize,
}

impl SafetyLimits {
    /// The limits of a validated configuration.
    pub fn from_config(cfg: &Config) -> Result<Self, String> {
        let caps: DeviceCaps = cfg.device_caps()?;
        let s = &cfg.safety;
        Ok(Self {
            pw_max_us: (s.pw_max_us as f32).min(caps.pw_max_us),
            pw_min_us: caps.pw_min_us,
            current_max_ma: (s.current_max_ma as f32).min(caps.current_max_ma),
            current_step_ma: caps.current_step_ma,
            charge_max_uc: s.charge_max_uc as f32,
            pw_slew_us_per_s: s.pw_slew_us_per_s as f32,
            angle_min_deg: s.angle_min_deg,
            angle_max_deg: s.angle_max_deg,
            sensor_timeout_ns: (s.sensor_timeout_ms * 1e6) as u64,
            max_burst_s: s.max_burst_s,
            frequency_min_hz: caps.frequency_min_hz,
            frequency_max_hz: caps.frequency_max_hz,
            dt_s: cfg.loop_.period_s(),
            channels: cfg.stimulator.channels.len().min(MAX_CHANNELS),
        })
    }
}

/// A stimulation command that passed the supervisor. Only this module can make one.
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use]
pub struct ApprovedPw {
    pw_us: [f32; MAX_CHANNELS],
    current_ma: [f32; MAX_CHANNELS],
    frequency_hz: f32,
}

impl ApprovedPw {
    /// No output on any channel (pulse width 0 and current 0).
    pub const fn zero() -> Self {
        Self {
            pw_us: [0.0; MAX_CHANNELS],
            current_ma: [0.0; MAX_CHANNELS],
            frequency_hz: 0.0,
        }
    }

    /// Approved pulse width per channel slot [µs].
    #[must_use]
    pub fn pw_us(&self) -> [f32; MAX_CHANNELS] {
        self.pw_us
    }

    /// Approved current per channel slot [mA] (0 wherever the pulse width is 0).
    #[must_use]
    pub fn current_ma(&self) -> [f32; MAX_CHANNELS] {
        self.current_ma
    }

    /// Pulse frequency [Hz].
    #[must_use]
    pub fn frequency_hz(&self) -> f32 {
        self.frequency_hz
    }

    /// True when every channel is off.
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.pw_us.iter().all(|&p| p == 0.0)
    }
}

/// The supervisor. Build one per session; it holds the limits and its own state.
#[derive(Debug, Clone)]
pub struct Supervisor {
    limits: SafetyLimits,
    state: SupervisorState,
    faults: FaultFlags,
    last: ApprovedPw,
    burst_s: f64,
    counters: SafetyCounters,
    events: SafetyEvents,
    pending_stop: Option<StopKind>,
}

impl Supervisor {
    /// A supervisor enforcing `limits`, starting from zero output.
    #[must_use]
    pub fn new(limits: SafetyLimits) -> Self {
        Self {
            limits,
            state: SupervisorState::Running,
            faults: FaultFlags::default(),
            last: ApprovedPw::zero(),
            burst_s: 0.0,
            counters: SafetyCounters::default(),
            events: SafetyEvents::default(),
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

    /// What happened on the last `apply`.
    #[must_use]
    pub fn events(&self) -> SafetyEvents {
        self.events
    }

    /// The last approved command.
    pub fn last(&self) -> ApprovedPw {
        self.last
    }

    /// Ask for a stop; it takes effect on the next `apply`. An emergency stop overrides a
    /// normal one; nothing overrides an emergency stop.
    pub fn request_stop(&mut self, kind: StopKind) {
        self.pending_stop = match (self.pending_stop, kind) {
            (Some(StopKind::Emergency), _) | (_, StopKind::Emergency) => Some(StopKind::Emergency),
            _ => Some(StopKind::Normal),
        };
    }

    /// Latch a fault found outside the supervisor (device, loop, recorder). Output is zero
    /// from the next `apply` on.
    pub fn latch(&mut self, fault_bits: u32) {
        if fault_bits != 0 {
            self.faults.0 |= fault_bits;
        }
    }

    /// True once output is zero for good (stopped, faulted or emergency-stopped).
    #[must_use]
    pub fn is_finished(&self) -> bool {
        matches!(
            self.state,
            SupervisorState::Stopped | SupervisorState::Faulted | SupervisorState::EmergencyStopped
        )
    }

    /// Turn this tick's request into an approved command.
    ///
    /// ```
    /// # fn main() -> Result<(), String> {
    /// use fesd::control::PwRequest;
    /// use fesd::safety::{Sensed, SafetyLimits, Supervisor};
    /// let cfg = fesd::config::Config::demo().map_err(|e| e.to_string())?;
    /// let mut sup = Supervisor::new(SafetyLimits::from_config(&cfg)?);
    /// let mut req = PwRequest::zero();
    /// req.pw_us[0] = 10_000.0; // far above every cap
    /// req.current_ma[0] = 40.0;
    /// req.frequency_hz = 20.0;
    /// let sensed = Sensed { angle_deg: 60.0, sample_age_ns: 0, sensor_fault: false };
    /// let mut pw = 0.0;
    /// for tick in 0..100 {
    ///     pw = sup.apply(&req, &sensed, tick).pw_us()[0];
    /// }
    /// assert!(pw <= 300.0); // the demo's safety.pw_max_us
    /// # Ok(()) }
    /// ```
    pub fn apply(&mut self, req: &PwRequest, sensed: &Sensed, tick: u64) -> ApprovedPw {
        let _ = tick;
        let mut ev = 0u32;
        let faults_before = self.faults.0;
        let l = self.limits;

        if let Some(kind) = self.pending_stop.take() {
            match kind {
                StopKind::Emergency => {
                    if self.state != SupervisorState::EmergencyStopped {
                        ev |= SafetyEvents::EMERGENCY_STOP;
                    }
                    self.faults.0 |= FaultFlags::EMERGENCY_STOP;
                    self.state = SupervisorState::EmergencyStopped;
                }
                StopKind::Normal => {
                    if self.state == SupervisorState::Running {
                        self.state = SupervisorState::RampingDown;
                        ev |= SafetyEvents::STOP_REQUESTED;
                    }
                }
            }
        }

        // Sensor: stale or implausible → zero now, and latch.
        let stale = sensed.sample_age_ns > l.sensor_timeout_ns;
        if stale {
            self.faults.0 |= FaultFlags::SENSOR_STALE;
        }
        if sensed.sensor_fault || !sensed.angle_deg.is_finite() {
            self.faults.0 |= FaultFlags::SENSOR_FAULT;
        }

        let wants_output =
            req.pw_us.iter().take(l.channels).any(|&p| p > 0.0) || !self.last.is_zero();
        let outside = !(sensed.angle_deg >= l.angle_min_deg && sensed.angle_deg <= l.angle_max_deg);
        if outside && wants_output && sensed.angle_deg.is_finite() {
            self.faults.0 |= FaultFlags::ANGLE_LIMIT;
        }

        if self.faults.any() && !matches!(self.state, SupervisorState::EmergencyStopped) {
            self.state = SupervisorState::Faulted;
        }
        if self.faults.0 != faults_before {
            ev |= SafetyEvents::FAULT_LATCHED;
        }

        let mut out = ApprovedPw::zero();
        match self.state {
            SupervisorState::Faulted
            | SupervisorState::EmergencyStopped
            | SupervisorState::Stopped => {
                if wants_output {
                    ev |= SafetyEvents::FAULT_INHIBIT;
                    self.counters.fault_inhibits += 1;
                }
                if stale || sensed.sensor_fault {
                    ev |= SafetyEvents::SENSOR_INHIBIT;
                }
                if outside && wants_output {
                    ev |= SafetyEvents::ANGLE_INHIBIT;
                }
            }
            SupervisorState::Running | SupervisorState::RampingDown => {
                let ramping = self.state == SupervisorState::RampingDown;
                let max_step = l.pw_slew_us_per_s * l.dt_s as f32;
                let freq = req
                    .frequency_hz
                    .clamp(l.frequency_min_hz, l.frequency_max_hz);
                for i in 0..l.channels {
                    let mut pw = if ramping { 0.0 } else { req.pw_us[i] };
                    if !pw.is_finite() || pw < 0.0 {
                        pw = 0.0;
                    }
                    let mut cur = req.current_ma[i];
                    if !cur.is_finite() || cur < 0.0 {
                        cur = 0.0;
                    }
                    if cur > l.current_max_ma {
                        cur = l.current_max_ma;
                        ev |= SafetyEvents::CURRENT_CLAMPED;
                    }
                    if l.current_step_ma > 0.0 {
                        cur = (cur / l.current_step_ma).floor() * l.current_step_ma;
                    }
                    if pw > l.pw_max_us {
                        pw = l.pw_max_us;
                        ev |= SafetyEvents::PW_CLAMPED;
                    }
                    if cur > 0.0 {
                        let pw_charge = l.charge_max_uc / cur * 1000.0;
                        if pw > pw_charge {
                            pw = pw_charge;
                            ev |= SafetyEvents::CHARGE_CLAMPED;
                        }
                    }
                    let target = pw;
                    let prev = self.last.pw_us[i];
                    if pw > prev + max_step {
                        pw = prev + max_step;
                        ev |= SafetyEvents::SLEW_LIMITED;
                    } else if pw < prev - max_step {
                        pw = prev - max_step;
                        ev |= SafetyEvents::SLEW_LIMITED;
                    }
                    if pw > 0.0 && pw < l.pw_min_us {
                        // The device cannot deliver a pulse this short. A ramp up starts at the
                        // device minimum (the slew limit applies from there); anything else is
                        // sent as no pulse.
                        ev |= SafetyEvents::BELOW_DEVICE_MIN;
                        pw = if target >= l.pw_min_us && prev < l.pw_min_us {
                            l.pw_min_us
                        } else {
                            0.0
                        };
                    }
                    if cur <= 0.0 || freq <= 0.0 {
                        pw = 0.0;
                    }
                    out.pw_us[i] = pw;
                    out.current_ma[i] = if pw > 0.0 { cur } else { 0.0 };
                }
                out.frequency_hz = if out.is_zero() { 0.0 } else { freq };
                if ramping && out.is_zero() {
                    self.state = SupervisorState::Stopped;
                    ev |= SafetyEvents::STOPPED;
                }
            }
        }

        // Burst length bound.
        if out.is_zero() {
            self.burst_s = 0.0;
        } else {
            self.burst_s += l.dt_s;
            if self.burst_s > l.max_burst_s + 1e-9 {
                self.faults.0 |= FaultFlags::BURST_TOO_LONG;
                self.state = SupervisorState::Faulted;
                ev |= SafetyEvents::FAULT_LATCHED | SafetyEvents::FAULT_INHIBIT;
                out = ApprovedPw::zero();
                self.burst_s = 0.0;
            }
        }

        self.count(ev);
        self.events = SafetyEvents(ev);
        self.last = out;
        out
    }

    fn count(&mut self, ev: u32) {
        let c = &mut self.counters;
        let bump = |n: &mut u64, bit: u32| {
            if ev & bit != 0 {
                *n += 1;
            }
        };
        bump(&mut c.pw_clamps, SafetyEvents::PW_CLAMPED);
        bump(&mut c.current_clamps, SafetyEvents::CURRENT_CLAMPED);
        bump(&mut c.charge_clamps, SafetyEvents::CHARGE_CLAMPED);
        bump(&mut c.slew_limits, SafetyEvents::SLEW_LIMITED);
        bump(&mut c.angle_inhibits, SafetyEvents::ANGLE_INHIBIT);
        bump(&mut c.sensor_inhibits, SafetyEvents::SENSOR_INHIBIT);
    }
}

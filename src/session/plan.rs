//! The session plan: everything a session needs, built once from the validated [`Config`],
//! typed and checked. Strings and `Config` end here: each room below gets its own parameter
//! struct ([`PipelinePlan`], [`ControllerPlan`], [`DevicePlan`], [`LegPlan`], the loop's
//! [`StopPolicy`]), and rule-base files are read and checked now, so that nothing after the
//! plan reads a file or can fail for a configuration reason.
//!
//! Must not: open a device, start a thread, touch the clock.

use std::path::PathBuf;

use crate::config::{
    Config, ConfigError, ControllerKind, DEFAULT_BURST_PW_US, DeviceCaps, DeviceProfileError,
    HARD_STALL_FAULT_MAX_MS, MAX_CHANNELS, SessionConfig,
};
use crate::control::{
    self, C2C_DEFAULT_FIS, C2cParams, ControllerBuildError, ControllerPlan, NaturalSwing,
    TRAJECTORY_DEFAULT_FIS, TrajectoryParams,
};
use crate::devices::sim::SimPlan;
use crate::devices::{DevicePlan, HardwarePlan};
use crate::fuzzy::Fis;
use crate::model::LegPlan;
use crate::model::analysis::{PendulumTest, simulate_pendulum_test};
use crate::rt::{PipelinePlan, RtThreadConfig};
use crate::safety::{LoopFacts, SafetyLimits, SafetyLimitsError};
use crate::telemetry::{Provenance, RecorderOpenError, RecorderOptions, RuleBaseText};

use super::drive::StopPolicy;

/// Ticks added to the computed ramp-down length before a normal stop that has not finished is
/// escalated to an emergency stop (a guard against a defect, never reached in normal operation).
pub const RAMP_SLACK_TICKS: u64 = 2;

/// Why a configuration cannot become a session.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The configuration itself.
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// A rule base, or the natural swing the trajectory controller needs.
    #[error("{0}")]
    Controller(#[from] ControllerBuildError),
    /// The limits (a defective device profile).
    #[error("{0}")]
    Limits(#[from] SafetyLimitsError),
    /// The stimulator's compiled-in device profile.
    #[error("{0}")]
    Profile(#[from] DeviceProfileError),
    /// `[telemetry]` cannot make a recording.
    #[error("{0}")]
    Recorder(#[from] RecorderOpenError),
    /// A session length that is not one.
    #[error(
        "the session length {} s is not usable: give seconds from 0 (until stopped) to {} s",
        crate::config::fmt_num(*value_s),
        crate::config::fmt_num(*max_s)
    )]
    Duration {
        /// What was given.
        value_s: f64,
        /// The longest session fesd runs [s].
        max_s: f64,
    },
}

/// Longest session fesd runs [s]: `session.duration_s`'s own bound (24 h), which `--duration`
/// shares.
pub const MAX_SESSION_S: f64 = SessionConfig::MAX_DURATION_S;

/// Everything a session needs, typed (see the module doc).
#[derive(Debug, Clone)]
pub struct SessionPlan {
    /// `subject.id`.
    pub subject_id: String,
    /// Loop rate [Hz].
    pub rate_hz: u32,
    /// Loop period [ns].
    pub period_ns: u64,
    /// When and how the loop stops.
    pub stop: StopPolicy,
    /// The rt thread's priority, core and stack.
    pub rt_thread: RtThreadConfig,
    /// `rt.required`: refuse to run without SCHED_FIFO and locked memory.
    pub rt_required: bool,
    /// `rt.dma_latency`: hold `/dev/cpu_dma_latency` at 0 while the loop runs.
    pub rt_dma_latency: bool,
    /// The devices to open.
    pub devices: DevicePlan,
    /// The per-tick pipeline's parameters.
    pub pipeline: PipelinePlan,
    /// The controller.
    pub controller: ControllerPlan,
    /// The device profile of the configured stimulator.
    pub device_caps: DeviceCaps,
    /// Live state and recording.
    pub telemetry: TelemetryPlan,
    /// What the recording says about where the session came from.
    pub provenance: Provenance,
}

/// Live state and recording.
#[derive(Debug, Clone)]
pub struct TelemetryPlan {
    /// iceoryx2 instance name.
    pub instance: String,
    /// Publish live state.
    pub live: bool,
    /// Capacity of each telemetry queue [records].
    pub queue_len: usize,
    /// Recorder settings (`overwrite` is decided per command).
    pub recorder: RecorderOptions,
    /// `session.record` (with `{subject}` and `{time}` unexpanded); empty = off.
    pub record_template: String,
}

impl SessionPlan {
    /// The plan of a validated configuration.
    pub fn new(cfg: &Config) -> Result<Self, PlanError> {
        Self::build(cfg, &[])
    }

    /// The plan of a recorded configuration: a rule base named in `recorded` (by its key,
    /// `controller.fis`) is parsed from the recorded text, not read from disk, so a replay
    /// runs the rules the session ran even when the file has changed or is gone since.
    pub fn with_recorded_rule_bases(
        cfg: &Config,
        recorded: &[RuleBaseText],
    ) -> Result<Self, PlanError> {
        Self::build(cfg, recorded)
    }

    fn build(cfg: &Config, recorded: &[RuleBaseText]) -> Result<Self, PlanError> {
        let caps = DeviceCaps::for_kind(cfg.stimulator.kind)?;
        let rate_hz = cfg.loop_.rate_hz;
        let period_ns = cfg.loop_.period_ns();
        let channels = cfg.stimulator.channels.len().min(MAX_CHANNELS);
        let limits = SafetyLimits::new(
            &cfg.safety,
            &caps,
            LoopFacts {
                dt_s: cfg.loop_.period_s(),
                channels,
            },
        )?;
        let leg = leg_plan(cfg);
        let (controller, rule_bases) = controller_plan(cfg, &leg, recorded)?;
        let mut plan = Self {
            subject_id: cfg.subject.id.clone(),
            rate_hz,
            period_ns,
            stop: StopPolicy {
                duration_ns: None,
                ramp_limit_ticks: limits.ramp_down_ticks() + RAMP_SLACK_TICKS,
                stall_fault_ns: stall_fault_ns(cfg),
            },
            rt_thread: RtThreadConfig {
                priority: cfg.rt.priority,
                cpu: cfg.rt.cpu.unwrap_or_else(crate::rt::setup::default_rt_cpu),
                stack_kb: cfg.rt.stack_kb,
            },
            rt_required: cfg.rt.required,
            rt_dma_latency: cfg.rt.dma_latency,
            devices: DevicePlan {
                goniometer: cfg.goniometer.kind,
                stimulator: cfg.stimulator.kind,
                sim: SimPlan {
                    leg,
                    quadriceps_slot: cfg.quadriceps_slot(),
                    sample_rate_hz: f64::from(rate_hz),
                },
                hardware: HardwarePlan::from_config(&cfg.goniometer, &cfg.stimulator),
            },
            pipeline: PipelinePlan {
                conditioning: cfg.goniometer.clone(),
                limits,
                channels,
                current_ma: cfg.stimulator.current_ma as f32,
                frequency_hz: cfg.stimulator.frequency_hz as f32,
                period_ns,
            },
            controller,
            device_caps: caps,
            telemetry: TelemetryPlan {
                instance: cfg.telemetry.instance.clone(),
                live: cfg.telemetry.live,
                queue_len: cfg.telemetry.queue_len,
                recorder: RecorderOptions::from_config(&cfg.telemetry, false)?,
                record_template: cfg.session.record.clone(),
            },
            provenance: provenance(cfg, rule_bases),
        };
        plan.set_duration_s(cfg.session.duration_s)?;
        Ok(plan)
    }

    /// Run for `duration_s` (0 = until stopped) instead of `session.duration_s`.
    pub fn set_duration_s(&mut self, duration_s: f64) -> Result<(), PlanError> {
        if !(duration_s.is_finite() && (0.0..=MAX_SESSION_S).contains(&duration_s)) {
            return Err(PlanError::Duration {
                value_s: duration_s,
                max_s: MAX_SESSION_S,
            });
        }
        self.stop.duration_ns = (duration_s > 0.0).then(|| (duration_s * 1e9).round() as u64);
        Ok(())
    }

    /// The session length [s] (0 = until stopped).
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        // Divided, not multiplied by 1e-9: 60 s prints as 60, not 60.00000000000001.
        self.stop.duration_ns.map_or(0.0, |ns| ns as f64 / 1e9)
    }

    /// The loop period [s].
    #[must_use]
    pub fn period_s(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }

    /// The recording path with `{subject}` and `{time}` expanded (`time` as UTC
    /// `YYYYMMDDTHHMMSSZ`); `None` when recording is off.
    #[must_use]
    pub fn record_path(&self, unix_time_s: u64) -> Option<PathBuf> {
        let t = &self.telemetry.record_template;
        if t.is_empty() {
            return None;
        }
        let stamp = crate::config::utc_stamp(unix_time_s);
        Some(PathBuf::from(
            t.replace("{subject}", &self.subject_id)
                .replace("{time}", &stamp),
        ))
    }
}

/// The simulated leg of a configuration (also what identification and tools simulate).
#[must_use]
pub fn leg_plan(cfg: &Config) -> LegPlan {
    LegPlan {
        leg: cfg.leg.clone(),
        subject: cfg.subject.clone(),
        stimulator_frequency_hz: cfg.stimulator.frequency_hz,
        calibration: cfg.goniometer.calibration.clone(),
    }
}

/// `rt.stall_fault_ms`, defaulting to the sensor timeout, never above the hard cap.
fn stall_fault_ns(cfg: &Config) -> u64 {
    let ms = cfg
        .rt
        .stall_fault_ms
        .unwrap_or(cfg.safety.sensor_timeout_ms)
        .min(HARD_STALL_FAULT_MAX_MS);
    (ms * 1e6).round() as u64
}

/// The controller's plan and the text of every rule base it uses (for the recording).
fn controller_plan(
    cfg: &Config,
    leg: &LegPlan,
    recorded: &[RuleBaseText],
) -> Result<(ControllerPlan, Vec<RuleBaseText>), PlanError> {
    let slot = cfg.quadriceps_slot();
    let c = &cfg.controller;
    Ok(match c.kind {
        ControllerKind::PendulumTest => (ControllerPlan::PendulumTest, Vec::new()),
        ControllerKind::Constant => (
            ControllerPlan::Constant {
                pw_us: c.pw_us,
                slot,
            },
            Vec::new(),
        ),
        ControllerKind::StimTest => (
            ControllerPlan::StimTest {
                test: c.stim_test.clone(),
                slot,
            },
            Vec::new(),
        ),
        ControllerKind::C2c => {
            let (rules, text) = load_rules(cfg, C2C_DEFAULT_FIS, C2C_BUILTIN_NAME, None, recorded)?;
            let params = C2cParams {
                target_deg: c.target_deg,
                burst_pw_us: c.burst_pw_us.unwrap_or(DEFAULT_BURST_PW_US),
                // An explicit burst pulse width is the clinician's choice: no staircase.
                dose_finding: c.c2c.dose_finding && c.burst_pw_us.is_none(),
                pw_cap_us: cfg.safety.pw_max_us,
                frequency_hz: cfg.stimulator.frequency_hz,
                slot,
                c2c: c.c2c.clone(),
            };
            (ControllerPlan::C2c { params, rules }, vec![text])
        }
        ControllerKind::Trajectory => {
            let t = &c.trajectory;
            let weights: Option<Vec<f64>> = t
                .weights
                .as_ref()
                .map(|w| w.iter().flatten().copied().collect());
            let shaped = trajectory_fis_text(t);
            let (builtin, builtin_name) = match &shaped {
                Some(text) => (text.as_str(), TRAJECTORY_SHAPED_NAME),
                None => (TRAJECTORY_DEFAULT_FIS, TRAJECTORY_BUILTIN_NAME),
            };
            let (rules, text) =
                load_rules(cfg, builtin, builtin_name, weights.as_deref(), recorded)?;
            let params = TrajectoryParams {
                swing: natural_swing(cfg, leg)?,
                amplitude_deg: t.amplitude_deg,
                k_e_per_deg: t.k_e_per_deg,
                k_ce_per_dps: t.k_ce_per_dps,
                pw_offset_us: t.pw_offset_us,
                pw_span_us: t.pw_span_us,
                u_min: t.u_min,
                slot,
            };
            (ControllerPlan::Trajectory { params, rules }, vec![text])
        }
    })
}

/// How the built-in c2c rule base is named in messages and recordings.
const C2C_BUILTIN_NAME: &str = "<built-in config/fis/c2c-default.fis>";
/// How the built-in trajectory rule base is named in messages and recordings.
const TRAJECTORY_BUILTIN_NAME: &str = "<built-in config/fis/trajectory-default.fis>";

/// How the built-in trajectory rule base is named when the configuration moves its
/// membership-function peaks or output singletons.
const TRAJECTORY_SHAPED_NAME: &str =
    "<built-in config/fis/trajectory-default.fis with configured centres>";

/// The built-in trajectory rule base's MF peaks and singletons (config/fis/trajectory-default.fis).
const TRAJECTORY_DEFAULT_CENTRES: [f64; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];
const TRAJECTORY_DEFAULT_OUTPUTS: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

/// The built-in trajectory rule base with the configured `e_centres`, `ce_centres` and
/// `outputs` (models.md §8.5 genes), or `None` when none is set. Each input keeps the
/// built-in's shape: a triangular partition through the five peaks, the outer two open
/// shoulders, so the memberships still sum to one on [-1, 1]. The rules are the built-in's.
fn trajectory_fis_text(t: &crate::config::TrajectoryConfig) -> Option<String> {
    if t.e_centres.is_none() && t.ce_centres.is_none() && t.outputs.is_none() {
        return None;
    }
    let five = |v: &Option<Vec<f64>>, d: [f64; 5]| -> [f64; 5] {
        v.as_deref()
            .and_then(|v| <[f64; 5]>::try_from(v).ok())
            .unwrap_or(d)
    };
    let input = |n: usize, name: &str, c: [f64; 5]| {
        format!(
            "[Input{n}]\nName='{name}'\nRange=[-1 1]\nNumMFs=5\n\
             MF1='NB':'trapmf',[-3 -2 {} {}]\nMF2='NS':'trimf',[{} {} {}]\n\
             MF3='Z':'trimf',[{} {} {}]\nMF4='PS':'trimf',[{} {} {}]\n\
             MF5='PB':'trapmf',[{} {} 2 3]\n\n",
            c[0], c[1], c[0], c[1], c[2], c[1], c[2], c[3], c[2], c[3], c[4], c[3], c[4]
        )
    };
    let o = five(&t.outputs, TRAJECTORY_DEFAULT_OUTPUTS);
    let (head, rest) = TRAJECTORY_DEFAULT_FIS.split_once("[Input1]")?;
    let rules = rest.split_once("[Rules]")?.1;
    Some(format!(
        "{head}{}{}[Output1]\nName='u'\nRange=[0 1]\nNumMFs=5\n\
         MF1='Z':'constant',[{}]\nMF2='S':'constant',[{}]\nMF3='M':'constant',[{}]\n\
         MF4='L':'constant',[{}]\nMF5='VL':'constant',[{}]\n\n[Rules]{rules}",
        input(1, "e", five(&t.e_centres, TRAJECTORY_DEFAULT_CENTRES)),
        input(2, "ce", five(&t.ce_centres, TRAJECTORY_DEFAULT_CENTRES)),
        o[0],
        o[1],
        o[2],
        o[3],
        o[4]
    ))
}

/// The key under which the controller's rule base is recorded.
const CONTROLLER_FIS_KEY: &str = "controller.fis";

/// The controller's rule base: the recorded text when `recorded` has one, else the user's
/// `controller.fis` or the built-in one, read, parsed and checked, with its text for the
/// recording.
fn load_rules(
    cfg: &Config,
    builtin: &str,
    builtin_name: &str,
    weights: Option<&[f64]>,
    recorded: &[RuleBaseText],
) -> Result<(Fis, RuleBaseText), PlanError> {
    let rb = |message: String| ControllerBuildError::RuleBase { message };
    let from_recording = recorded.iter().find(|r| r.key == CONTROLLER_FIS_KEY);
    let (fis, name, text) = match (from_recording, cfg.controller_fis_path()) {
        (Some(r), _) => {
            let path = std::path::Path::new(&r.name);
            let format = crate::fuzzy::detect_format(path, r.text.as_bytes());
            let fis = crate::fuzzy::parse_as(format, r.text.as_bytes(), &r.name)
                .map_err(|e| rb(e.to_string()))?;
            (fis, r.name.clone(), r.text.clone())
        }
        (None, Some(path)) => {
            let (fis, bytes) =
                crate::fuzzy::load_path_with_bytes(&path).map_err(|e| rb(e.to_string()))?;
            let text = String::from_utf8_lossy(&bytes).into_owned();
            (fis, path.display().to_string(), text)
        }
        (None, None) => {
            let fis =
                crate::fuzzy::parse_fis(builtin, builtin_name).map_err(|e| rb(e.to_string()))?;
            (fis, builtin_name.to_string(), builtin.to_string())
        }
    };
    let fis = control::rule_base(fis, &name, weights)?;
    Ok((
        fis,
        RuleBaseText {
            key: CONTROLLER_FIS_KEY.to_string(),
            name,
            text,
        },
    ))
}

/// θ_rest and T_n for the trajectory reference: from `[controller.trajectory]`, else from a
/// simulated pendulum test of the configured plant (models.md §7.1, §7.3).
pub fn natural_swing(cfg: &Config, leg: &LegPlan) -> Result<NaturalSwing, ControllerBuildError> {
    let t = &cfg.controller.trajectory;
    if let (Some(rest_deg), Some(period_s)) = (t.rest_deg, t.period_s) {
        return Ok(NaturalSwing { rest_deg, period_s });
    }
    let sim = simulate_pendulum_test(leg, &PendulumTest::default()).map_err(|e| {
        ControllerBuildError::NaturalSwing {
            message: format!("simulated pendulum test failed: {e}"),
        }
    })?;
    let Some(period_s) = t.period_s.or(sim.period_s()) else {
        return Err(ControllerBuildError::NaturalSwing {
            message: "the simulated pendulum test shows fewer than two swing cycles".to_string(),
        });
    };
    Ok(NaturalSwing {
        rest_deg: t.rest_deg.unwrap_or(sim.rest_deg()),
        period_s,
    })
}

/// What the recording says about the configuration the session ran.
fn provenance(cfg: &Config, rule_bases: Vec<RuleBaseText>) -> Provenance {
    Provenance {
        config_name: cfg.source.name.clone(),
        config_text: cfg.source.text.clone(),
        effective_toml: cfg.effective_toml(),
        overrides: cfg.source.overrides.clone(),
        subject_id: cfg.subject.id.clone(),
        rate_hz: cfg.loop_.rate_hz,
        controller_kind: cfg.controller.kind.name(),
        plant: cfg.leg.plant.name(),
        seed: cfg.leg.seed,
        rule_bases,
        replay_of: None,
    }
}

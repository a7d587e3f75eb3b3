//! `[goniometer]` and `[stimulator]`: which devices, on which ports, with which settings.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::check::Checker;
use super::profiles::DeviceCaps;
/// Number of stimulation channel slots every record carries (`pw_us: float32[4]`): the most
/// `stimulator.channels` may list.
pub const MAX_CHANNELS: usize = 4;
/// Lowest low-pass cut-off fesd accepts for the knee angle [Hz]. The controller sees the
/// filtered angle; at 5 Hz a 2nd-order Butterworth delays it by about 45 ms (√2/(2π·fc)),
/// more than a swing controller tolerates (devices.md §4.8 recommends 10–15 Hz). The
/// supervisor judges the angle window on the unfiltered angle whatever the cut-off. (At loop
/// rates too slow for a 5 Hz filter, the highest cut-off the rate allows is the only one.)
pub const FILTER_HZ_MIN: f64 = 5.0;

/// `goniometer.kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GoniometerKind {
    /// The simulated leg's angle through a simulated ADC.
    #[default]
    Sim,
    /// Labelled text lines from a microcontroller (devices.md §4.2).
    SerialLine,
    /// StandardFirmata analog reporting (devices.md §4.3).
    Firmata,
    /// A Comedi DAQ card (cargo feature `comedi`).
    Comedi,
}

/// `stimulator.kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum StimulatorKind {
    /// The simulated leg's muscle input.
    #[default]
    Sim,
    /// Hasomed RehaStim, ScienceMode 1.
    Rehastim,
    /// Hasomed RehaStim2, ScienceMode2.
    Rehastim2,
    /// Hasomed RehaMove3, ScienceMode3.
    Rehamove3,
}

impl StimulatorKind {
    /// The name used in `stimulator.kind`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            StimulatorKind::Sim => "sim",
            StimulatorKind::Rehastim => "rehastim",
            StimulatorKind::Rehastim2 => "rehastim2",
            StimulatorKind::Rehamove3 => "rehamove3",
        }
    }
}

impl GoniometerKind {
    /// The name used in `goniometer.kind`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            GoniometerKind::Sim => "sim",
            GoniometerKind::SerialLine => "serial-line",
            GoniometerKind::Firmata => "firmata",
            GoniometerKind::Comedi => "comedi",
        }
    }
}

/// Which value a `serial-line` goniometer reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum GonioSignal {
    /// ADC counts (`adc0:` label).
    #[default]
    #[serde(rename = "adc0")]
    Adc0,
    /// Millivolts at the DAQ input (`knee_mV:` label).
    #[serde(rename = "knee_mV")]
    KneeMv,
}

/// Linear calibration θ = gain·V + offset (devices.md §4.7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Calibration {
    /// Slope [deg/V].
    pub gain_deg_per_v: f64,
    /// Angle at 0 V [deg].
    pub offset_deg: f64,
}

impl Default for Calibration {
    fn default() -> Self {
        // models.md §10 sim default: 60 deg/V with 1.0 V at 0 deg, i.e. 0..4 V spans -60..180 deg.
        Self {
            gain_deg_per_v: 60.0,
            offset_deg: -60.0,
        }
    }
}

/// `[goniometer]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GoniometerConfig {
    /// Adapter kind.
    pub kind: GoniometerKind,
    /// Device path (serial port or `/dev/comediN`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub port: Option<PathBuf>,
    /// Serial baud rate.
    pub baud: u32,
    /// Value reported by a `serial-line` adapter.
    pub signal: GonioSignal,
    /// ADC resolution of a hardware adapter [bits] (the sim uses `leg.sensor.adc_bits`).
    pub adc_bits: u8,
    /// ADC reference voltage of a hardware adapter [V] (the sim uses `leg.sensor.vref_v`).
    pub adc_vref_v: f64,
    /// ADC / DAQ channel.
    pub channel: u8,
    /// Nominal sample rate of the adapter [Hz]; measured if absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_rate_hz: Option<f64>,
    /// Voltages at or below this are a rail fault [V].
    pub rail_low_v: f64,
    /// Voltages at or above this are a rail fault [V].
    pub rail_high_v: f64,
    /// Low-pass cut-off of the angle filter [Hz].
    pub filter_hz: f64,
    /// Angle rate above which a sample is rejected as a spike [deg/s].
    pub max_rate_dps: f64,
    /// Volts → degrees.
    pub calibration: Calibration,
}

impl Default for GoniometerConfig {
    fn default() -> Self {
        Self {
            kind: GoniometerKind::Sim,
            port: None,
            baud: 115_200,
            signal: GonioSignal::Adc0,
            adc_bits: 10,
            adc_vref_v: 5.0,
            channel: 0,
            sample_rate_hz: None,
            rail_low_v: 0.05,
            rail_high_v: 3.95,
            filter_hz: 10.0,
            max_rate_dps: 1000.0,
            calibration: Calibration::default(),
        }
    }
}

impl GoniometerConfig {
    pub(crate) fn check(&self, c: &mut Checker, rate_hz: u32) {
        if self.kind != GoniometerKind::Sim && self.port.is_none() {
            c.fail(
                "goniometer.port",
                format!(
                    "a device path for goniometer.kind = \"{}\"",
                    self.kind.name()
                ),
                "none",
            );
        }
        c.range(
            "goniometer.baud",
            f64::from(self.baud),
            1200.0,
            12_000_000.0,
            "",
        );
        c.range(
            "goniometer.adc_bits",
            f64::from(self.adc_bits),
            8.0,
            24.0,
            " bits",
        );
        c.range("goniometer.adc_vref_v", self.adc_vref_v, 0.5, 12.0, " V");
        if let Some(r) = self.sample_rate_hz {
            c.range("goniometer.sample_rate_hz", r, 10.0, 10_000.0, " Hz");
        }
        c.range("goniometer.rail_low_v", self.rail_low_v, -12.0, 12.0, " V");
        if self.rail_high_v <= self.rail_low_v {
            c.fail(
                "goniometer.rail_high_v",
                format!("more than goniometer.rail_low_v ({} V)", self.rail_low_v),
                format!("{} V", self.rail_high_v),
            );
        }
        // The Butterworth design needs fc well below Nyquist (bilinear transform with prewarp).
        let nyquist = f64::from(rate_hz) / 2.0;
        let filter_max_hz = 0.45 * nyquist;
        c.range(
            "goniometer.filter_hz",
            self.filter_hz,
            FILTER_HZ_MIN.min(filter_max_hz),
            filter_max_hz,
            " Hz",
        );
        c.range(
            "goniometer.max_rate_dps",
            self.max_rate_dps,
            100.0,
            5000.0,
            " deg/s",
        );
        let g = self.calibration.gain_deg_per_v;
        if !(g.is_finite() && g.abs() >= 1.0 && g.abs() <= 10_000.0) {
            c.fail(
                "goniometer.calibration.gain_deg_per_v",
                "a slope with 1 <= |gain| <= 10000 deg/V",
                format!("{g}"),
            );
        }
        c.range(
            "goniometer.calibration.offset_deg",
            self.calibration.offset_deg,
            -10_000.0,
            10_000.0,
            " deg",
        );
        if self.kind == GoniometerKind::Comedi && !cfg!(feature = "comedi") {
            c.fail(
                "goniometer.kind",
                "a kind this build supports (rebuild with `--features comedi` and install libcomedi-dev for \"comedi\")",
                "\"comedi\"",
            );
        }
    }
}

/// `[stimulator]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StimulatorConfig {
    /// Stimulator kind.
    pub kind: StimulatorKind,
    /// Serial port of a hardware stimulator.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub port: Option<PathBuf>,
    /// Stimulated channels (1-based device numbers); slot i of every record is `channels[i]`.
    pub channels: Vec<u8>,
    /// Stimulation current [mA] (the same on every channel).
    pub current_ma: f64,
    /// Pulse frequency [Hz].
    pub frequency_hz: f64,
}

impl Default for StimulatorConfig {
    fn default() -> Self {
        Self {
            kind: StimulatorKind::Sim,
            port: None,
            channels: vec![1],
            current_ma: 40.0,
            frequency_hz: 20.0,
        }
    }
}

impl StimulatorConfig {
    pub(crate) fn check(&self, c: &mut Checker, caps: &DeviceCaps) {
        if self.kind != StimulatorKind::Sim && self.port.is_none() {
            c.fail(
                "stimulator.port",
                format!(
                    "a serial port for stimulator.kind = \"{}\"",
                    self.kind.name()
                ),
                "none",
            );
        }
        if self.channels.is_empty() || self.channels.len() > MAX_CHANNELS {
            c.fail(
                "stimulator.channels",
                format!("a list of 1 to {MAX_CHANNELS} channel numbers"),
                format!("{} entries", self.channels.len()),
            );
        }
        for (i, &ch) in self.channels.iter().enumerate() {
            if ch == 0 || ch > caps.channels {
                c.fail(
                    &format!("stimulator.channels[{i}]"),
                    format!(
                        "a channel number from 1 to {} ({})",
                        caps.channels, caps.description
                    ),
                    format!("{ch}"),
                );
            }
            if self.channels[..i].contains(&ch) {
                c.fail(
                    &format!("stimulator.channels[{i}]"),
                    "each channel once",
                    format!("channel {ch} twice"),
                );
            }
        }
        c.range(
            "stimulator.frequency_hz",
            self.frequency_hz,
            f64::from(caps.frequency_min_hz),
            f64::from(caps.frequency_max_hz),
            " Hz",
        );
        c.range(
            "stimulator.current_ma",
            self.current_ma,
            0.0,
            f64::from(caps.current_max_ma),
            " mA",
        );
    }
}

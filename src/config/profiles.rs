//! Device profiles: the hard caps of each stimulator kind, from `hw/profiles/*.toml`.
//!
//! The profiles are compiled into the binary so that an installed `fesd` enforces the same caps
//! as the source tree documents. A subject config can lower a cap (`[safety]`) but never raise
//! one: that is a configuration error naming key, value and cap.

use serde::Deserialize;

use super::devices::StimulatorKind;

/// Hard limits of one stimulator kind.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceCaps {
    /// Seals the type: a `DeviceCaps` exists only as a compiled-in profile
    /// ([`DeviceCaps::for_kind`]), so limits built from one are never looser than the device.
    ///
    /// ```compile_fail
    /// let caps = fesd::config::DeviceCaps {
    ///     kind: "sim".into(), description: String::new(), pw_max_us: 10_000.0,
    ///     pw_min_us: 0.0, current_max_ma: 500.0, current_step_ma: 1.0,
    ///     frequency_min_hz: 1.0, frequency_max_hz: 1000.0, channels: 8,
    /// };
    /// ```
    #[serde(skip)]
    sealed: Sealed,
    /// `stimulator.kind` this profile belongs to.
    pub kind: String,
    /// Human-readable device name.
    pub description: String,
    /// Largest pulse width the device accepts [µs].
    pub pw_max_us: f32,
    /// Smallest non-zero pulse width; smaller requests are sent as 0 [µs].
    pub pw_min_us: f32,
    /// Largest current [mA].
    pub current_max_ma: f32,
    /// Current resolution [mA]; values are rounded down to it.
    pub current_step_ma: f32,
    /// Lowest pulse frequency [Hz].
    pub frequency_min_hz: f32,
    /// Highest pulse frequency [Hz].
    pub frequency_max_hz: f32,
    /// Number of output channels (1-based numbers up to this).
    pub channels: u8,
}

/// The private field that keeps [`DeviceCaps`] from being built outside this module.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Sealed;

/// A compiled-in device profile that does not parse (a defect of this build).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "the built-in device profile for stimulator.kind = \"{kind}\" is invalid: {reason} (this is a bug)"
)]
pub struct DeviceProfileError {
    /// The stimulator kind.
    pub kind: &'static str,
    /// What the TOML parser said.
    pub reason: String,
}

const SIM: &str = include_str!("../../hw/profiles/sim.toml");
const REHASTIM: &str = include_str!("../../hw/profiles/rehastim.toml");
const REHASTIM2: &str = include_str!("../../hw/profiles/rehastim2.toml");
const REHAMOVE3: &str = include_str!("../../hw/profiles/rehamove3.toml");

impl DeviceCaps {
    /// The compiled-in profile of `kind`.
    ///
    /// The profiles are part of the source tree and checked by a unit test, so a parse failure
    /// here is a build defect, reported as an error rather than a panic all the same.
    pub fn for_kind(kind: StimulatorKind) -> Result<DeviceCaps, DeviceProfileError> {
        let text = match kind {
            StimulatorKind::Sim => SIM,
            StimulatorKind::Rehastim => REHASTIM,
            StimulatorKind::Rehastim2 => REHASTIM2,
            StimulatorKind::Rehamove3 => REHAMOVE3,
        };
        toml::from_str(text).map_err(|e: toml::de::Error| DeviceProfileError {
            kind: kind.name(),
            reason: e.message().to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_profile_parses_and_names_its_kind() {
        for (kind, name) in [
            (StimulatorKind::Sim, "sim"),
            (StimulatorKind::Rehastim, "rehastim"),
            (StimulatorKind::Rehastim2, "rehastim2"),
            (StimulatorKind::Rehamove3, "rehamove3"),
        ] {
            let caps = DeviceCaps::for_kind(kind).expect("profile parses");
            assert_eq!(caps.kind, name);
            assert!(caps.pw_max_us <= 500.0 && caps.pw_min_us > 0.0);
            assert!(caps.current_max_ma <= 130.0);
            assert!(caps.frequency_min_hz < caps.frequency_max_hz);
        }
    }

    #[test]
    fn rehastim_current_cap_is_126_ma() {
        // devices.md §1.1: 0..126 mA in 2 mA steps.
        let caps = DeviceCaps::for_kind(StimulatorKind::Rehastim).expect("profile");
        assert_eq!(caps.current_max_ma, 126.0);
        assert_eq!(caps.current_step_ma, 2.0);
    }
}

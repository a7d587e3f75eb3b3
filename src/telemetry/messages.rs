//! The recording's CDR messages: one Rust struct per ROS 2 message type, with its `.msg`
//! schema text, encoder and decoder generated from one field list, so the three cannot drift
//! apart (architecture.md §5, §8).
//!
//! | topic | type | one message per |
//! |---|---|---|
//! | `/fesd/state` | [`StateMsg`] (`fesd_msgs/msg/State`) | tick |
//! | `/fesd/cycle` | [`CycleMsg`] (`fesd_msgs/msg/Cycle`) | completed swing cycle |
//! | `/fesd/stim/tx`, `/fesd/stim/rx` | [`StimFrameMsg`] (`fesd_msgs/msg/StimFrame`) | stimulator frame |
//! | `/fesd/sensor/raw` | [`SensorRawMsg`] (`fesd_msgs/msg/SensorRaw`) | goniometer sample |
//!
//! The field names of architecture.md §8 are fixed; fields may be added, never renamed. Units
//! are in the names; angles are knee flexion in degrees (0 = full extension, about 90 = shank
//! hanging, positive = flexion). Enumerations and bit sets are `uint8`/`uint32` fields whose
//! values are declared as constants in the schema, so a user reading the schema in Foxglove
//! sees what `supervisor_state = 3` means.
//!
//! Must not: do I/O or know about MCAP (that is the recorder).

use super::cdr::{CdrError, CdrField, CdrReader, CdrWriter, put_byte_seq};
use super::events::{
    controller_flag_names, fault_names, operator_names, phase_names, policy_stop_names,
    safety_event_names, supervisor_state_names,
};
use crate::control::CycleRecord;
use crate::devices::{Frame, GonioFault, RawSample, SampleStatus, SampleVerdict, StimFault};
use crate::rt::TickRecord;

/// Topic of the per-tick state.
pub const TOPIC_STATE: &str = "/fesd/state";
/// Topic of the per-cycle records.
pub const TOPIC_CYCLE: &str = "/fesd/cycle";
/// Topic of the frames sent to the stimulator.
pub const TOPIC_STIM_TX: &str = "/fesd/stim/tx";
/// Topic of the frames received from the stimulator.
pub const TOPIC_STIM_RX: &str = "/fesd/stim/rx";
/// Topic of the raw goniometer samples (the input of replay).
pub const TOPIC_SENSOR_RAW: &str = "/fesd/sensor/raw";
/// Topic of the session events (JSON).
pub const TOPIC_EVENT: &str = "/fesd/event";

/// A named constant declared in a message schema: (ROS type, name, value).
pub type SchemaConstant = (&'static str, String, u64);

/// A message type of the recording: schema, encoder and decoder.
pub trait CdrMessage: Sized {
    /// The ROS 2 type name used as the MCAP schema name.
    const SCHEMA_NAME: &'static str;
    /// The `.msg` text (encoding `ros2msg`).
    fn schema_text() -> String;
    /// Encode into `buf` (cleared first; its capacity is reused).
    fn encode_into(&self, buf: &mut Vec<u8>);
    /// Decode one message.
    fn decode(msg: &[u8]) -> Result<Self, CdrError>;
}

macro_rules! cdr_message {
    (
        $(#[$meta:meta])*
        pub struct $name:ident = $ros_name:literal;
        constants = $consts:expr;
        {
            $( $(#[doc = $doc:literal])+ pub $field:ident : $ty:ty ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Default)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty ),+
        }

        impl $name {
            /// Field names in schema order.
            pub const FIELDS: &'static [&'static str] = &[$(stringify!($field)),+];

            /// Append the fields (after the header) to `w`.
            #[inline]
            pub fn encode(&self, w: &mut CdrWriter<'_>) {
                $( CdrField::put(&self.$field, w); )+
            }

            fn constants() -> Vec<SchemaConstant> {
                $consts
            }
        }

        impl CdrMessage for $name {
            const SCHEMA_NAME: &'static str = $ros_name;

            fn schema_text() -> String {
                let mut s = format!(
                    "# {} (fesd {}). Units are in the field names; angles are knee flexion in\n\
                     # degrees: 0 = full extension, about 90 = shank hanging, positive = flexion.\n",
                    $ros_name,
                    env!("CARGO_PKG_VERSION"),
                );
                for (ty, name, value) in Self::constants() {
                    s.push_str(&format!("{ty} {name}={value}\n"));
                }
                $(
                    let doc: &[&str] = &[$($doc),+];
                    let doc = doc.iter().map(|d| d.trim()).collect::<Vec<_>>().join(" ");
                    s.push_str(&format!(
                        "{} {}  # {}\n",
                        <$ty as CdrField>::ROS_TYPE,
                        stringify!($field),
                        doc
                    ));
                )+
                s
            }

            fn encode_into(&self, buf: &mut Vec<u8>) {
                let mut w = CdrWriter::new(buf);
                self.encode(&mut w);
            }

            fn decode(msg: &[u8]) -> Result<Self, CdrError> {
                let mut r = CdrReader::new(msg)?;
                Ok(Self { $( $field: <$ty as CdrField>::get(&mut r)?, )+ })
            }
        }
    };
}

fn named<'a>(
    ty: &'static str,
    prefix: &str,
    names: impl IntoIterator<Item = (u32, &'a str)>,
) -> Vec<SchemaConstant> {
    names
        .into_iter()
        .map(|(v, n)| {
            (
                ty,
                format!("{prefix}{}", n.to_ascii_uppercase().replace('-', "_")),
                u64::from(v),
            )
        })
        .collect()
}

fn state_constants() -> Vec<SchemaConstant> {
    let mut c = named("uint8", "PHASE_", phase_names());
    c.extend(named("uint8", "SUPERVISOR_", supervisor_state_names()));
    c.extend(named("uint8", "OPERATOR_", operator_names()));
    c.extend(named("uint32", "FAULT_", fault_names()));
    c.extend(named("uint32", "SAFETY_", safety_event_names()));
    c.extend(named("uint32", "CONTROLLER_FLAG_", controller_flag_names()));
    c.extend(named("uint8", "POLICY_", policy_stop_names()));
    let stim: Vec<(u32, &str)> = StimFault::ALL
        .iter()
        .map(|f| (u32::from(f.code()), f.name()))
        .collect();
    c.extend(named("uint8", "STIM_FAULT_", stim));
    let gonio: Vec<(u32, &str)> = GonioFault::ALL
        .iter()
        .map(|f| (u32::from(f.code()), f.name()))
        .collect();
    c.extend(named("uint8", "GONIO_FAULT_", gonio));
    c
}

cdr_message! {
    /// `/fesd/state`: everything one tick did (architecture.md §5, fixed fields of §8 first).
    pub struct StateMsg = "fesd_msgs/msg/State";
    constants = state_constants();
    {
        /// Tick index since session start.
        pub tick: u64,
        /// Time since session start [ns] (monotonic; simulated time in simulate and replay).
        pub t_ns: u64,
        /// Filtered knee flexion angle [deg].
        pub knee_angle_deg: f64,
        /// Knee angular velocity [deg/s] (from the filtered angle).
        pub knee_velocity_dps: f64,
        /// Pulse width applied after the safety supervisor, per channel slot [us].
        pub pw_us: [f32; 4],
        /// Current applied per channel slot [mA].
        pub current_ma: [f32; 4],
        /// Controller reference [deg] (trajectory reference, c2c target); NaN when none.
        pub reference_deg: f64,
        /// Simulated quadriceps moment [N m]; NaN on real hardware.
        pub active_moment_nm: f64,
        /// Wake-up latency of the tick [us]; 0 on a virtual clock.
        pub wake_latency_us: f32,
        /// Latched supervisor faults (FAULT_* bits).
        pub fault_flags: u32,
        /// Controller's requested pulse width per channel slot, before the supervisor [us].
        pub pw_cmd_us: [f32; 4],
        /// Pulse frequency applied [Hz].
        pub frequency_hz: f32,
        /// Newest accepted calibrated angle, unfiltered [deg].
        pub raw_angle_deg: f64,
        /// Newest raw adapter value of the tick (ADC counts or mV, as the adapter reports).
        pub sensor_raw: f64,
        /// Age of the newest valid goniometer sample [ms]; inf before the first.
        pub sensor_age_ms: f32,
        /// Goniometer samples drained this tick (one message each on /fesd/sensor/raw).
        pub sensor_samples: u8,
        /// Controller phase (PHASE_* values).
        pub controller_phase: u8,
        /// Safety supervisor state (SUPERVISOR_* values).
        pub supervisor_state: u8,
        /// Operator command seen this tick (OPERATOR_* values).
        pub operator_cmd: u8,
        /// What the supervisor did to this tick's request (SAFETY_* bits).
        pub safety_events: u32,
        /// Flags the controller raised this tick (CONTROLLER_FLAG_* bits).
        pub controller_flags: u32,
        /// Simulated true knee angle [deg]; NaN on real hardware.
        pub true_angle_deg: f64,
        /// Simulated mean muscle fitness in [fit_min, 1]; NaN on real hardware.
        pub fitness: f64,
        /// Duration of the tick's work [us]; 0 on a virtual clock.
        pub exec_us: f32,
        /// Overrunning ticks so far.
        pub overruns: u32,
        /// Deadlines missed so far (woke later than one period).
        pub missed_deadlines: u32,
        /// Records the loop could not queue so far.
        pub queue_drops: u32,
        /// Input: the loop's own stop request this tick (POLICY_* values).
        pub policy_stop: u8,
        /// Input: fault bits found outside the step and latched before it (FAULT_* bits:
        /// heartbeat, recorder, loop stall).
        pub external_faults: u32,
        /// Input: the goniometer's error this tick (GONIO_FAULT_* values, 0 = none).
        pub gonio_fault: u8,
        /// Input: the stimulator answered healthy this tick.
        pub stim_healthy: bool,
        /// Input: the stimulator's fault this tick (STIM_FAULT_* values, 0 = none).
        pub stim_fault: u8,
    }
}

impl StateMsg {
    /// The state message of one tick.
    #[must_use]
    pub fn from_record(r: &TickRecord) -> Self {
        Self {
            tick: r.tick,
            t_ns: r.t_ns,
            knee_angle_deg: r.knee_angle_deg,
            knee_velocity_dps: r.knee_velocity_dps,
            pw_us: r.pw_us,
            current_ma: r.current_ma,
            reference_deg: r.reference_deg,
            active_moment_nm: r.active_moment_nm,
            wake_latency_us: r.wake_latency_us,
            fault_flags: r.fault_flags,
            pw_cmd_us: r.pw_cmd_us,
            frequency_hz: r.frequency_hz,
            raw_angle_deg: r.raw_angle_deg,
            sensor_raw: r.sensor_raw,
            sensor_age_ms: r.sensor_age_ms,
            sensor_samples: r.samples.len().min(usize::from(u8::MAX)) as u8,
            controller_phase: r.controller_phase,
            supervisor_state: r.supervisor_state,
            operator_cmd: r.operator as u8,
            safety_events: r.safety_events,
            controller_flags: r.controller_flags,
            true_angle_deg: r.true_angle_deg,
            fitness: r.fitness,
            exec_us: r.exec_us,
            overruns: r.overruns,
            missed_deadlines: r.missed_deadlines,
            queue_drops: r.queue_drops,
            policy_stop: r.policy_stop as u8,
            external_faults: r.external_faults,
            gonio_fault: r.gonio_fault,
            stim_healthy: r.stim_healthy,
            stim_fault: r.stim_fault,
        }
    }
}

cdr_message! {
    /// `/fesd/cycle`: one completed swing cycle (architecture.md §8).
    pub struct CycleMsg = "fesd_msgs/msg/Cycle";
    constants = Vec::new();
    {
        /// Cycle index, 1 for the first completed cycle.
        pub cycle: u32,
        /// Maximum flexion (largest angle) that started the cycle [deg].
        pub max_flexion_deg: f64,
        /// Maximum extension (smallest angle) reached in the cycle [deg].
        pub max_extension_deg: f64,
        /// Cycle error [deg] (c2c: max extension - target; trajectory: RMS error); NaN if none.
        pub error_deg: f64,
        /// Stimulation delivered in the cycle (applied pulse width > 0) [s].
        pub burst_s: f64,
        /// Burst duration the controller will use in the next cycle [s]; NaN if none.
        pub next_burst_s: f64,
        /// c2c fatigue indicator: slope of the burst duration over the last 10 cycles
        /// [s per cycle]; NaN until known.
        pub t_on_trend_s_per_cycle: f64,
        /// c2c adaptive gain: estimate of d(max extension)/d(burst duration) [deg/s]; NaN
        /// when not estimated.
        pub sensitivity_deg_per_s: f64,
        /// c2c adaptive gain: factor applied to the fuzzy output (1 = fixed gain); NaN for
        /// other controllers.
        pub output_gain: f64,
        /// c2c: pulse width of the bursts [us] (the dose found, once found); NaN otherwise.
        pub burst_pw_us: f64,
        /// 0 for a swing cycle; n for step n of the c2c dose-finding staircase (then
        /// max_flexion_deg is the start angle, max_extension_deg the furthest extension,
        /// error_deg the movement minus the wanted movement).
        pub dose_step: u32,
        /// Tick on which the cycle completed.
        pub tick: u64,
        /// Time of that tick since session start [ns].
        pub t_ns: u64,
    }
}

impl CycleMsg {
    /// The cycle message of a record that completed a cycle.
    #[must_use]
    pub fn from_record(tick: u64, t_ns: u64, c: &CycleRecord) -> Self {
        Self {
            cycle: c.cycle,
            max_flexion_deg: c.max_flexion_deg,
            max_extension_deg: c.max_extension_deg,
            error_deg: c.error_deg,
            burst_s: c.burst_s,
            next_burst_s: c.next_burst_s,
            t_on_trend_s_per_cycle: c.t_on_trend_s_per_cycle,
            sensitivity_deg_per_s: c.sensitivity_deg_per_s,
            output_gain: c.output_gain,
            burst_pw_us: c.burst_pw_us,
            dose_step: c.dose_step,
            tick,
            t_ns,
        }
    }
}

fn sample_constants() -> Vec<SchemaConstant> {
    let statuses = SampleStatus::ALL
        .iter()
        .map(|(s, n)| (u32::from(*s as u8), *n));
    let mut c = named("uint8", "STATUS_", statuses);
    let verdicts = SampleVerdict::ALL
        .iter()
        .map(|(v, n)| (u32::from(*v as u8), *n));
    c.extend(named("uint8", "VERDICT_", verdicts));
    c
}

cdr_message! {
    /// `/fesd/sensor/raw`: one goniometer sample as the adapter delivered it (replay input).
    pub struct SensorRawMsg = "fesd_msgs/msg/SensorRaw";
    constants = sample_constants();
    {
        /// Tick that drained the sample.
        pub tick: u64,
        /// Host monotonic time when the sample was read [ns since session start].
        pub t_host_ns: u64,
        /// Adapter value: ADC counts or millivolts, as the adapter reports it.
        pub raw: f64,
        /// Voltage at the DAQ input [V].
        pub volts: f64,
        /// Device sample counter (0 when the adapter has none).
        pub seq: u32,
        /// Device sampling time [us] (0 when the adapter has none).
        pub t_dev_us: u32,
        /// Input: the sample's status as the adapter delivered it (STATUS_* values).
        pub status: u8,
        /// Output: what the signal conditioning made of it (VERDICT_* values).
        pub verdict: u8,
    }
}

impl SensorRawMsg {
    /// The message of one sample drained on `tick`.
    #[must_use]
    pub fn from_sample(tick: u64, s: &RawSample) -> Self {
        Self {
            tick,
            t_host_ns: s.t_host_ns,
            raw: s.raw,
            volts: s.volts,
            seq: s.seq,
            t_dev_us: s.t_dev_us,
            status: s.status as u8,
            verdict: s.verdict as u8,
        }
    }
}

cdr_message! {
    /// `/fesd/stim/tx` and `/fesd/stim/rx`: one stimulator frame, byte for byte.
    pub struct StimFrameMsg = "fesd_msgs/msg/StimFrame";
    constants = Vec::new();
    {
        /// Tick that sent or received the frame.
        pub tick: u64,
        /// Host monotonic time of the frame [ns since session start].
        pub t_ns: u64,
        /// True when the frame was longer than the log holds and was cut.
        pub truncated: bool,
        /// The frame's bytes, as on the wire.
        pub data: Vec<u8>,
    }
}

/// Encode `f` exactly as [`StimFrameMsg`] would, without copying the bytes into a `Vec`.
pub fn encode_frame(tick: u64, f: &Frame, buf: &mut Vec<u8>) {
    let mut w = CdrWriter::new(buf);
    tick.put(&mut w);
    f.t_ns.put(&mut w);
    f.truncated.put(&mut w);
    put_byte_seq(&mut w, &f.bytes[..usize::from(f.len)]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::devices::{FrameDir, FrameLog};

    #[test]
    fn state_schema_has_the_fixed_fields_with_their_types() {
        let text = StateMsg::schema_text();
        for line in [
            "uint64 tick ",
            "uint64 t_ns ",
            "float64 knee_angle_deg ",
            "float64 knee_velocity_dps ",
            "float32[4] pw_us ",
            "float32[4] current_ma ",
            "float64 reference_deg ",
            "float64 active_moment_nm ",
            "float32 wake_latency_us ",
            "uint32 fault_flags ",
        ] {
            assert!(
                text.lines().any(|l| l.starts_with(line)),
                "missing `{line}` in\n{text}"
            );
        }
        assert!(text.contains("uint8 SUPERVISOR_FAULTED=3\n"), "{text}");
        assert!(text.contains("uint32 FAULT_SENSOR_STALE=1\n"), "{text}");
    }

    #[test]
    fn cycle_schema_has_the_fixed_fields() {
        let text = CycleMsg::schema_text();
        for line in [
            "uint32 cycle ",
            "float64 max_flexion_deg ",
            "float64 max_extension_deg ",
            "float64 error_deg ",
            "float64 burst_s ",
        ] {
            assert!(text.lines().any(|l| l.starts_with(line)), "{line}");
        }
    }

    #[test]
    fn constant_names_are_valid_ros_identifiers() {
        for (_, name, _) in state_constants().into_iter().chain(sample_constants()) {
            assert!(
                name.chars()
                    .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
                    && !name.ends_with('_')
                    && !name.contains("__"),
                "{name}"
            );
        }
    }

    #[test]
    fn state_round_trips_through_cdr() {
        let mut r = TickRecord {
            tick: 42,
            t_ns: 420_000_000,
            knee_angle_deg: 61.5,
            pw_us: [120.0, 0.0, 0.0, 0.0],
            fault_flags: 0x204,
            supervisor_state: 3,
            ..TickRecord::default()
        };
        r.samples.push(RawSample::default());
        let msg = StateMsg::from_record(&r);
        let mut buf = Vec::new();
        msg.encode_into(&mut buf);
        let back = StateMsg::decode(&buf).expect("own encoding decodes");
        // NaN fields make `==` false; compare the encodings instead.
        let mut again = Vec::new();
        back.encode_into(&mut again);
        assert_eq!(buf, again);
        assert_eq!(back.tick, 42);
        assert_eq!(back.pw_us[0], 120.0);
        assert_eq!(back.sensor_samples, 1);
        assert!(back.reference_deg.is_nan());
    }

    #[test]
    fn frame_encoding_matches_the_generated_encoder() {
        let mut log = FrameLog::default();
        log.push(5, FrameDir::Tx, &[0xf0, 0x81, 0x0f]);
        let f = &log.as_slice()[0];
        let mut direct = Vec::new();
        encode_frame(9, f, &mut direct);
        let mut generated = Vec::new();
        StimFrameMsg {
            tick: 9,
            t_ns: 5,
            truncated: false,
            data: vec![0xf0, 0x81, 0x0f],
        }
        .encode_into(&mut generated);
        assert_eq!(direct, generated);
        let back = StimFrameMsg::decode(&direct).expect("decodes");
        assert_eq!(back.data, vec![0xf0, 0x81, 0x0f]);
    }

    #[test]
    fn decoding_a_short_message_fails_cleanly() {
        let mut buf = Vec::new();
        CycleMsg::default().encode_into(&mut buf);
        buf.truncate(buf.len() - 3);
        assert!(matches!(
            CycleMsg::decode(&buf),
            Err(CdrError::Truncated { .. })
        ));
    }
}

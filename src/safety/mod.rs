//! The safety supervisor: the only path from a controller's request to a stimulator.
//!
//! Every tick, [`Supervisor::apply`] turns a [`PwRequest`](crate::control::PwRequest) into an
//! [`ApprovedPw`]. `ApprovedPw` can only be constructed here (apart from the always-safe
//! [`ApprovedPw::zero`]), and it is the only thing a `Stimulator` accepts, so the type system
//! makes the supervisor impossible to bypass (the `joint_limits` idea of ros2_control,
//! enforced by type rather than by convention). Sources: devices.md §0.6 and §5, models.md
//! §6.2, architecture.md §3.
//!
//! Must not: allocate, lock, log, read a clock or panic in `apply`; clear a latched fault.
//! `apply` is deterministic: the same limits and input sequence give the same outputs (replay
//! `verify` depends on it). Units: pulse width µs, current mA, charge µC (nC = mA·µs inside),
//! angle deg (0 = full extension, positive = flexion), time s/ns as named.
//!
//! # Rules, in the order `apply` checks them
//!
//! "Zero output" is pulse width 0 **and** current 0 on every channel, frequency 0. "Step" is
//! `pw_slew_us_per_s · dt_s`, the largest pulse-width change per tick.
//!
//! | rule | condition | output | latches | event bit |
//! |---|---|---|---|---|
//! | emergency stop | `request_stop(Emergency)` or `latch(EMERGENCY_STOP)` | zero at once, and forever | `EMERGENCY_STOP`; state `EmergencyStopped` | `EMERGENCY_STOP` |
//! | normal stop | `request_stop(Normal)` while running | every channel ramps down at the step, requests ignored; then state `Stopped`, zero forever | — | `STOP_REQUESTED`, `SLEW_LIMITED` while ramping, `STOPPED` |
//! | invalid request | NaN/±inf/negative pw or current; output asked on a slot beyond `stimulator.channels`; frequency outside the device range | that slot (for a bad frequency: every slot) is treated as "off", i.e. ramps down like a 0 request | — | `INVALID_REQUEST` |
//! | sensor stale | newest valid sample older than `sensor_timeout_ms`; with no sample ever, counted from the first tick | zero on that tick | `SENSOR_STALE` | `SENSOR_INHIBIT` |
//! | sensor not yet delivering | no sample ever, for less than `sensor_timeout_ms` since the first tick | zero | — (start-up grace) | `SENSOR_INHIBIT` |
//! | sensor implausible | conditioning fault (rail, implausible, spike streak), or NaN angle although a sample exists | zero on that tick | `SENSOR_FAULT` | `SENSOR_IMPLAUSIBLE` |
//! | angle window | trustworthy angle outside `[angle_min_deg, angle_max_deg]` | zero on that tick | `ANGLE_LIMIT` only if stimulation was asked for while running, or output was on last tick | `ANGLE_INHIBIT` |
//! | latched / finished | any fault bit, or state `Stopped` | zero | — | `FAULT_INHIBIT` when stimulation is asked for after the tick it ended |
//! | current cap | current > min(device, `current_max_ma`) | lowered to the cap, then rounded **down** to the device step | — | `CURRENT_CLAMPED` |
//! | current change in a burst | current rise, or any frequency change, while the channel was on last tick | previous value kept until the next onset (a current fall applies at once) | — | `CHANGE_HELD` |
//! | pulse-width cap | pw > min(device, `pw_max_us`) | lowered to the cap | — | `PW_CLAMPED` |
//! | charge cap | I·PW > `charge_max_uc` | pw lowered to the largest value with I·PW ≤ cap | — | `CHARGE_CLAMPED` |
//! | device minimum | capped pw below the device's `pw_min_us`, or current rounding to 0 | that channel's target is 0 | — | `BELOW_DEVICE_MIN` |
//! | slew | target differs from the level by more than a step | level moves one step toward it (up and down) | — | `SLEW_LIMITED` |
//! | burst length | output on, stimulation still asked for, and the burst older than `max_burst_s` | zero at once | `BURST_TOO_LONG` | `BURST_LIMIT` |
//!
//! Every new fault bit also raises `FAULT_LATCHED` on the tick it latches. Rounding a current
//! down to the device step (41 → 40 mA on a RehaStim) is the device's resolution, not a clamp:
//! it raises no event (the applied current is in every tick's record). Each event bit has
//! its own counter in [`SafetyCounters`] (ticks on which it was set).
//!
//! **Slew and the device minimum.** The slew limit moves a continuous level per channel; the
//! output is that level where the device can deliver it (≥ `pw_min_us`) and 0 below. A ramp
//! from zero therefore never stalls under the device minimum, however small the step (2 kHz,
//! slow slew), and reaches each value at the same time an ideal ramp would. While a channel
//! ramps down its current is held at the last applied value (the pipeline asks for current 0
//! together with pulse width 0), so bursts end as softly as they start.
//!
//! **Transitions exempt from the slew limit** (checked by `tests/supervisor_props.rs`): a rise
//! from 0 to a value below `pw_min_us + step` (the device minimum crossed on the way up), a
//! fall from below `pw_min_us + step` to 0 (crossed on the way down), and a fall to exactly 0
//! on a tick that is stale, implausible, outside the angle window, emergency-stopped, faulted
//! or cut by the burst bound. Every other change is at most one step.
//!
//! **Ramp-down timing.** From a pulse width `pw ≥ pw_min_us`, a ramp-down (normal stop, or a
//! request that went to 0) reaches zero output after `n = floor((pw − pw_min_us) / step) + 1`
//! ticks: `ceil(pw / step)` on a device without a minimum, and never more than that (300 µs
//! at 50 µs per tick with a 20 µs minimum: 6 ticks; at 48 µs per tick: 6 ticks, not 7,
//! because the last level, 12 µs, is below the minimum).
//!
//! **Angle window.** Outside the window output is always zero. It latches `ANGLE_LIMIT` (and
//! ends the session) only when stimulation could have resulted: asked for while running, or
//! still on from the last tick (devices.md §5.4). A leg that swings out of the window with no
//! stimulation asked for or applied (a pendulum test released near full extension) is
//! inhibited, not faulted: nothing was done to the knee, and the recording stays usable.
//!
//! **Burst length.** A burst begins with the first tick of non-zero output and ends after a
//! rest of zero output lasting at least one pulse period (1/f, at least one tick); shorter gaps
//! count towards the burst, so toggling the output cannot reset the clock. The first
//! `floor(max_burst_s / dt_s)` ticks are allowed; on any later tick with output on and
//! stimulation still asked for, output is cut to zero and `BURST_TOO_LONG` latches. A burst
//! whose request has ended may overrun by its own ramp-down (at most `pw cap / slew`), so that
//! a burst of exactly `max_burst_s` keeps its soft end.
//!
//! **Faults are never cleared.** There is no clearing API; a new session builds a new
//! supervisor ("explicit restart"). `Faulted` and `EmergencyStopped` are final, whichever came
//! first; later faults add bits only.
//!
//! Pulse widths are not snapped to the device's 1 µs grid: encoders truncate (see
//! [`ApprovedPw`]).

mod approved;
mod channel;
mod flags;
mod limits;
mod supervisor;

pub use approved::ApprovedPw;
pub use flags::{FaultFlags, SafetyCounters, SafetyEvents, fault_message};
pub use limits::{LoopFacts, SafetyLimits, SafetyLimitsError};
pub use supervisor::{Sensed, StopKind, Supervisor, SupervisorState, TickTime};

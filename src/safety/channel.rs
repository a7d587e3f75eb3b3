//! The limits of one channel slot for one tick, as a pure function: caps (current, pulse
//! width, charge), device resolution and minimum, and the pulse-width slew.
//!
//! Owns the arithmetic; it must not know about sensors, stops or faults (the supervisor
//! decides whether a channel may stimulate at all before calling it). Units: µs, mA, nC
//! (= mA·µs, the unit of I·PW).
//!
//! The slew limit acts on a continuous *level* per channel rather than on the output itself:
//! the output is the level where the device can deliver it (level ≥ device minimum) and 0
//! below. A ramp from zero therefore climbs through the range the device cannot deliver at the
//! slew rate and never stalls there, whatever the loop rate (at 2 kHz and 1000 µs/s the level
//! takes 40 ticks of 0.5 µs to reach a 20 µs minimum, then the output follows it).

use super::flags::SafetyEvents as E;
use super::limits::Derived;

/// What one channel slot asks for this tick, after the supervisor sanitised the request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Ask {
    /// Requested pulse width [µs], finite and > 0 when `on`.
    pub pw_us: f32,
    /// Requested current [mA], finite and > 0 when `on`.
    pub current_ma: f32,
    /// The slot asks for stimulation.
    pub on: bool,
}

impl Ask {
    /// No stimulation asked for.
    pub const OFF: Ask = Ask {
        pw_us: 0.0,
        current_ma: 0.0,
        on: false,
    };
}

/// What the channel carried over from the previous tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Prev {
    /// Slew level [µs].
    pub level_us: f32,
    /// Pulse width applied [µs].
    pub pw_us: f32,
    /// Current applied [mA].
    pub current_ma: f32,
}

/// The channel's result for this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Limited {
    /// New slew level [µs].
    pub level_us: f32,
    /// Pulse width to apply [µs]: 0, or ≥ the device minimum.
    pub pw_us: f32,
    /// Current to apply [mA]: 0 exactly when `pw_us` is 0.
    pub current_ma: f32,
    /// [`SafetyEvents`](super::SafetyEvents) bits raised by this channel.
    pub events: u32,
}

/// `current_ma` rounded down to the device step (never up, even by a rounding error).
pub(super) fn round_down_to_step(current_ma: f32, step_ma: f32) -> f32 {
    if !(step_ma > 0.0 && current_ma > 0.0) {
        return 0.0;
    }
    let mut r = (current_ma / step_ma).floor() * step_ma;
    if r > current_ma {
        r -= step_ma;
    }
    r.max(0.0)
}

/// The longest pulse width with I·PW ≤ `charge_cap_nc` at `current_ma` > 0, exact in f64
/// for the returned f32 (the nearest f32 of Q/I may lie one ulp above Q/I).
pub(super) fn charge_pw_us(charge_cap_nc: f64, current_ma: f32) -> f32 {
    if current_ma.is_nan() || current_ma <= 0.0 {
        return f32::INFINITY;
    }
    let i = f64::from(current_ma);
    let mut pw = (charge_cap_nc / i) as f32;
    if f64::from(pw) * i > charge_cap_nc {
        pw = pw.next_down();
    }
    pw.max(0.0)
}

/// Limit one channel for one tick. `ask` is [`Ask::OFF`] during a normal stop.
pub(super) fn limit(d: &Derived, ask: Ask, prev: Prev) -> Limited {
    let mut events = 0;
    let prev_on = prev.pw_us > 0.0;
    // A channel that is on keeps its current while it ramps down, so the end of a burst is
    // as soft as its start (the pipeline requests current 0 together with pulse width 0).
    let held_current_ma = if prev_on { prev.current_ma } else { 0.0 };

    let (target_us, current_ma) = if ask.on {
        let mut cur = ask.current_ma;
        if cur > d.current_cap_ma {
            cur = d.current_cap_ma;
            events |= E::CURRENT_CLAMPED;
        }
        cur = round_down_to_step(cur, d.current_step_ma);
        if prev_on && cur > prev.current_ma {
            // Current is a session setting; a rise during a burst would be an unslewed jump
            // in charge, so it waits for the next onset (a fall is allowed at once).
            cur = prev.current_ma;
            events |= E::CHANGE_HELD;
        }
        if cur > 0.0 {
            let mut pw = ask.pw_us;
            if pw > d.pw_cap_us {
                pw = d.pw_cap_us;
                events |= E::PW_CLAMPED;
            }
            let q_pw = charge_pw_us(d.charge_cap_nc, cur);
            if pw > q_pw {
                pw = q_pw;
                events |= E::CHARGE_CLAMPED;
            }
            if pw < d.pw_min_us {
                events |= E::BELOW_DEVICE_MIN;
                (0.0, held_current_ma)
            } else {
                (pw, cur)
            }
        } else {
            events |= E::BELOW_DEVICE_MIN;
            (0.0, held_current_ma)
        }
    } else {
        (0.0, held_current_ma)
    };

    // Hard ceiling of this tick, whatever the slew: the pulse-width and charge caps at the
    // current actually applied.
    let ceiling_us = if current_ma > 0.0 {
        d.pw_cap_us.min(charge_pw_us(d.charge_cap_nc, current_ma))
    } else {
        0.0
    };
    let up = prev.level_us + d.step_us;
    let down = prev.level_us - d.step_us;
    let mut level = if target_us > up {
        up
    } else if target_us < down {
        down
    } else {
        target_us
    };
    level = level.min(ceiling_us).max(0.0);

    let deliverable = level >= d.pw_min_us && level > 0.0;
    let pw_us = if deliverable { level } else { 0.0 };
    if !deliverable && target_us == 0.0 {
        // Going down and already below what the device can deliver: nothing more to ramp.
        level = 0.0;
    }
    if pw_us != target_us {
        events |= E::SLEW_LIMITED;
    }
    Limited {
        level_us: level,
        pw_us,
        current_ma: if pw_us > 0.0 { current_ma } else { 0.0 },
        events,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::SafetyLimits;

    fn derived(step_us: f32) -> Derived {
        let l = SafetyLimits {
            pw_max_us: 300.0,
            pw_min_us: 20.0,
            current_max_ma: 60.0,
            current_step_ma: 2.0,
            charge_max_uc: 12.0,
            pw_slew_us_per_s: step_us * 100.0,
            angle_min_deg: 5.0,
            angle_max_deg: 120.0,
            sensor_timeout_ns: 50_000_000,
            max_burst_s: 2.0,
            deadman_ns: 30_000_000,
            frequency_min_hz: 1.0,
            frequency_max_hz: 100.0,
            dt_s: 0.01,
            channels: 1,
        };
        Derived::new(&l)
    }

    const IDLE: Prev = Prev {
        level_us: 0.0,
        pw_us: 0.0,
        current_ma: 0.0,
    };

    fn on(pw_us: f32, current_ma: f32) -> Ask {
        Ask {
            pw_us,
            current_ma,
            on: true,
        }
    }

    fn prev_of(r: &Limited) -> Prev {
        Prev {
            level_us: r.level_us,
            pw_us: r.pw_us,
            current_ma: r.current_ma,
        }
    }

    #[test]
    fn charge_clamp_lowers_pw_to_q_over_i() {
        // 12 µC at 40 mA allows 300 µs exactly; at 50 mA 240 µs; at 58 mA 206.896… µs.
        let d = derived(1000.0);
        let r = limit(&d, on(300.0, 40.0), IDLE);
        assert_eq!((r.pw_us, r.current_ma), (300.0, 40.0));
        assert_eq!(r.events & E::CHARGE_CLAMPED, 0, "12 µC is allowed");
        let r = limit(&d, on(300.0, 50.0), IDLE);
        assert_eq!(r.pw_us, 240.0);
        assert_ne!(r.events & E::CHARGE_CLAMPED, 0);
        let r = limit(&d, on(300.0, 58.0), IDLE);
        assert!(f64::from(r.pw_us) * 58.0 <= 12_000.0);
        assert!((f64::from(r.pw_us) - 12_000.0 / 58.0).abs() < 1e-4);
    }

    #[test]
    fn charge_pw_is_never_one_ulp_above_the_cap() {
        for cur in 1..=130u16 {
            for q_nc in [1_000.0, 7_777.0, 12_000.0, 18_000.0, 65_000.0] {
                let pw = charge_pw_us(q_nc, f32::from(cur));
                assert!(
                    f64::from(pw) * f64::from(cur) <= q_nc,
                    "{cur} mA, {q_nc} nC"
                );
                let above = pw.next_up();
                assert!(f64::from(above) * f64::from(cur) > q_nc, "largest such pw");
            }
        }
    }

    #[test]
    fn current_rounds_down_to_the_device_step_and_caps_first() {
        let d = derived(1000.0);
        assert_eq!(limit(&d, on(100.0, 41.0), IDLE).current_ma, 40.0);
        assert_eq!(limit(&d, on(100.0, 41.9), IDLE).current_ma, 40.0);
        let r = limit(&d, on(100.0, 99.0), IDLE);
        assert_eq!(r.current_ma, 60.0);
        assert_ne!(r.events & E::CURRENT_CLAMPED, 0);
        for (cur, step) in [(0.3_f32, 0.1_f32), (126.0, 2.0), (125.0, 2.0), (0.7, 0.35)] {
            let r = round_down_to_step(cur, step);
            assert!(r <= cur && r > cur - step - 1e-6, "{cur} on {step}: {r}");
        }
    }

    #[test]
    fn current_below_one_step_is_no_output() {
        let d = derived(1000.0);
        let r = limit(&d, on(100.0, 1.5), IDLE);
        assert_eq!((r.pw_us, r.current_ma), (0.0, 0.0));
        assert_ne!(r.events & E::BELOW_DEVICE_MIN, 0);
    }

    #[test]
    fn slew_ramps_up_and_down_by_one_step_per_tick() {
        let d = derived(50.0);
        let mut p = IDLE;
        let mut seen = Vec::new();
        for _ in 0..8 {
            let r = limit(&d, on(200.0, 40.0), p);
            seen.push(r.pw_us);
            p = prev_of(&r);
        }
        assert_eq!(
            seen,
            [50.0, 100.0, 150.0, 200.0, 200.0, 200.0, 200.0, 200.0]
        );
        let mut down = Vec::new();
        for _ in 0..5 {
            let r = limit(&d, Ask::OFF, p);
            down.push((r.pw_us, r.current_ma));
            p = prev_of(&r);
        }
        assert_eq!(
            down,
            [
                (150.0, 40.0),
                (100.0, 40.0),
                (50.0, 40.0),
                (0.0, 0.0),
                (0.0, 0.0)
            ],
            "current is held while the pulse width ramps down"
        );
        assert_eq!(p.level_us, 0.0);
    }

    #[test]
    fn below_device_minimum_target_is_sent_as_zero() {
        let d = derived(50.0);
        let r = limit(&d, on(15.0, 40.0), IDLE);
        assert_eq!((r.pw_us, r.current_ma), (0.0, 0.0));
        assert_ne!(r.events & E::BELOW_DEVICE_MIN, 0);
    }

    #[test]
    fn slow_ramp_crosses_the_device_minimum_without_stalling() {
        // 0.5 µs per tick: the level needs 40 ticks to reach 20 µs, then the output follows.
        let d = derived(0.5);
        let mut p = IDLE;
        let mut first_on = None;
        for k in 1..=100u32 {
            let r = limit(&d, on(300.0, 40.0), p);
            if r.pw_us > 0.0 && first_on.is_none() {
                first_on = Some((k, r.pw_us));
            }
            assert!(r.pw_us == 0.0 || r.pw_us >= 20.0);
            p = prev_of(&r);
        }
        assert_eq!(first_on, Some((40, 20.0)));
        assert_eq!(p.pw_us, 50.0);
    }

    #[test]
    fn current_rise_during_a_burst_waits_for_the_next_onset() {
        let d = derived(50.0);
        let r = limit(&d, on(100.0, 30.0), IDLE);
        let r = limit(&d, on(100.0, 50.0), prev_of(&r));
        assert_eq!(r.current_ma, 30.0);
        assert_ne!(r.events & E::CHANGE_HELD, 0);
        let r = limit(&d, on(100.0, 20.0), prev_of(&r));
        assert_eq!(r.current_ma, 20.0, "a fall applies at once");
    }
}

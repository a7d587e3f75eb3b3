//! The `rehastim2` driver against an in-test RehaStim2 emulator on a pseudo-terminal
//! (devices.md §2, §6): the emulator validates every frame the driver sends (framing, CRC,
//! packet numbers, the update rate, nothing before InitAck), runs the 1.2 s device
//! watchdog, sends Init every 500 ms until answered, and injects faults on request.

use std::thread;
use std::time::{Duration, Instant};

use fesd::devices::codec::sm2::{Message, Packet};
use fesd::devices::rehastim2::{Rehastim2, Rehastim2Plan};
use fesd::devices::{FrameDir, FrameLog, StimFault, Stimulator};
use fesd::safety::ApprovedPw;

#[path = "util/sm2_emulator.rs"]
mod sm2_emulator;
use sm2_emulator::Emulator;

fn plan() -> Rehastim2Plan {
    Rehastim2Plan {
        channels: [1, 0, 0, 0],
        frequency_hz: 40.0,
    }
}

fn open() -> (Emulator, Rehastim2) {
    let pty = nix::pty::openpty(None, None).expect("openpty");
    let emu = Emulator::start(pty.master);
    let drv = Rehastim2::open_fd(pty.slave, plan()).expect("handshake");
    (emu, drv)
}

/// Run the driver tick by tick (1 ms) for `dur`; returns the first fault and every tx frame.
fn drive(
    drv: &mut Rehastim2,
    dur: Duration,
    healthy: bool,
    mut on_tick: impl FnMut(Duration),
) -> (Option<(StimFault, Duration)>, Vec<Vec<u8>>, Duration) {
    let t0 = Instant::now();
    let mut tx = Vec::new();
    let mut frames = FrameLog::default();
    let mut worst = Duration::ZERO;
    let mut tick = 0u64;
    while t0.elapsed() < dur {
        on_tick(t0.elapsed());
        frames.clear();
        let a = Instant::now();
        drv.set_target(ApprovedPw::zero(tick));
        let r = drv.poll(t0.elapsed().as_nanos() as u64, healthy, &mut frames);
        worst = worst.max(a.elapsed());
        tx.extend(
            frames
                .as_slice()
                .iter()
                .filter(|f| f.dir == FrameDir::Tx)
                .map(|f| f.bytes[..usize::from(f.len)].to_vec()),
        );
        if let Err(f) = r {
            frames.clear();
            drv.stop(t0.elapsed().as_nanos() as u64, &mut frames)
                .expect("stop written");
            tx.extend(
                frames
                    .as_slice()
                    .iter()
                    .map(|f| f.bytes[..usize::from(f.len)].to_vec()),
            );
            return (Some((f, t0.elapsed())), tx, worst);
        }
        tick += 1;
        thread::sleep(Duration::from_millis(1));
    }
    frames.clear();
    drv.stop(t0.elapsed().as_nanos() as u64, &mut frames)
        .expect("stop written");
    tx.extend(
        frames
            .as_slice()
            .iter()
            .map(|f| f.bytes[..usize::from(f.len)].to_vec()),
    );
    (None, tx, worst)
}

fn decode_all(tx: &[Vec<u8>]) -> Vec<Message> {
    tx.iter()
        .map(|f| Packet::decode(f).expect("every frame sent is valid").0.msg)
        .collect()
}

#[test]
fn handshake_then_a_healthy_loop_keeps_the_device_alive_and_stop_is_last() {
    let (emu, mut drv) = open();
    let (fault, tx, worst) = drive(&mut drv, Duration::from_millis(2600), true, |_| {});
    assert_eq!(fault, None);
    thread::sleep(Duration::from_millis(50));
    let st = emu.stats();
    assert!(st.violations.is_empty(), "{:?}", st.violations);
    assert_eq!(st.invalid_frames, 0);
    assert_eq!(st.watchdog_fired, 0, "the keep-alive lapsed");
    // Handshake order on the wire.
    assert!(matches!(st.received[0], Message::InitAck { result: 0 }));
    assert_eq!(st.received[1], Message::GetStimulationMode);
    assert!(
        matches!(st.received[2], Message::InitClm(c) if c.active == 1 && c.main_interval_code == 48)
    );
    assert!(matches!(st.received[3], Message::StartClm(u) if u.n == 1 && u.pulses[0].pw_us == 0));
    let sent = decode_all(&tx);
    assert_eq!(
        sent.last(),
        Some(&Message::StopClm),
        "Stop is the last frame"
    );
    // Keep-alives every 500 ms without other packets: 5 in 2.6 s, all answered.
    let keep_alives = sent
        .iter()
        .filter(|m| **m == Message::GetStimulationMode)
        .count();
    assert!(
        (4..=6).contains(&keep_alives),
        "{keep_alives} keep-alives in 2.6 s"
    );
    assert_eq!(drv.counters.timeouts, 0);
    assert_eq!(drv.counters.replies, keep_alives as u64);
    assert_eq!(st.received.last(), Some(&Message::StopClm));
    eprintln!(
        "rehastim2: worst poll {worst:?}, {keep_alives} keep-alives, {:?}",
        drv.counters
    );
}

#[test]
fn an_unhealthy_loop_sends_no_keep_alive_and_the_device_watchdog_stops_it() {
    let (emu, mut drv) = open();
    let (fault, tx, _) = drive(&mut drv, Duration::from_millis(2500), false, |_| {});
    let sent = decode_all(&tx);
    assert!(
        !sent.contains(&Message::Watchdog),
        "keep-alive from an unhealthy tick"
    );
    // The device's watchdog fired and it resumed Init: the driver latches a reset.
    let (f, at) = fault.expect("a fault");
    assert_eq!(f, StimFault::DeviceReset);
    assert!(
        at > Duration::from_millis(1200) && at < Duration::from_millis(2000),
        "{at:?}"
    );
    assert!(emu.stats().watchdog_fired >= 1);
}

#[test]
fn a_silent_device_is_a_reply_timeout_fault_well_within_two_seconds() {
    let (emu, mut drv) = open();
    let (fault, tx, _) = drive(&mut drv, Duration::from_millis(3000), true, |t| {
        if t > Duration::from_millis(100) {
            emu.inject(|i| i.silent = true);
        }
    });
    let (f, at) = fault.expect("a fault");
    assert_eq!(f, StimFault::ReplyTimeout);
    assert!(at < Duration::from_millis(2000), "{at:?}");
    let sent = decode_all(&tx);
    assert_eq!(sent.last(), Some(&Message::StopClm));
    // Three answered-or-timed-out commands: the keep-alive and two mode queries.
    assert_eq!(drv.counters.timeouts, 3);
    eprintln!("rehastim2: silent device latched after {at:?}");
}

#[test]
fn stimulation_errors_latch_the_right_fault_at_once() {
    for (code, want) in [
        (-1, StimFault::EmergencySwitch),
        (-2, StimFault::ElectrodeError),
        (-3, StimFault::StimulationError),
    ] {
        let (emu, mut drv) = open();
        let mut injected_at = None;
        let (fault, tx, _) = drive(&mut drv, Duration::from_millis(1000), true, |t| {
            if t > Duration::from_millis(50) && injected_at.is_none() {
                emu.inject(|i| i.stim_error = Some(code));
                injected_at = Some(t);
            }
        });
        let (f, at) = fault.expect("a fault");
        assert_eq!(f, want);
        let reaction = at - injected_at.expect("injected");
        assert!(reaction < Duration::from_millis(500), "{reaction:?}");
        assert_eq!(decode_all(&tx).last(), Some(&Message::StopClm));
        eprintln!("rehastim2: StimulationError {code} -> {f:?} after {reaction:?}");
    }
}

#[test]
fn a_timeout_then_two_busy_replies_latch_busy() {
    let (emu, mut drv) = open();
    let mut phase = 0;
    let (fault, tx, _) = drive(&mut drv, Duration::from_millis(2500), true, |t| {
        if phase == 0 && t > Duration::from_millis(400) {
            emu.inject(|i| i.silent = true);
            phase = 1;
        } else if phase == 1 && t > Duration::from_millis(560) {
            emu.inject(|i| {
                i.silent = false;
                i.busy = true;
            });
            phase = 2;
        }
    });
    let (f, _) =
        fault.unwrap_or_else(|| panic!("no fault: {:?} {:?}", drv.counters, emu.stats().received));
    assert_eq!(f, StimFault::Busy);
    assert_eq!(drv.counters.timeouts, 1);
    assert_eq!(decode_all(&tx).last(), Some(&Message::StopClm));
}

#[test]
fn the_last_resort_stop_reaches_the_device_through_its_own_fd() {
    let (emu, mut drv) = open();
    let lr = drv.last_resort_stop().expect("a port has a last resort");
    let before = emu.stats().received.len();
    lr.fire().expect("written");
    thread::sleep(Duration::from_millis(50));
    let st = emu.stats();
    assert_eq!(st.received.get(before), Some(&Message::StopClm));
    let mut frames = FrameLog::default();
    drv.stop(0, &mut frames).expect("stop");
}

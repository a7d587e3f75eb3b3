//! The `rehastim2` driver against an in-test RehaStim2 emulator on a pseudo-terminal
//! (devices.md §2, §6): the emulator validates every frame the driver sends (framing, CRC,
//! the one-outstanding rule, the update rate, nothing before InitAck), runs the 1.2 s device
//! watchdog, sends Init every 500 ms until answered, and injects faults on request.

use std::os::fd::{AsFd, OwnedFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use fesd::devices::codec::Scanner;
use fesd::devices::codec::sm2::{self, Message, Packet, Sm2};
use fesd::devices::rehastim2::{Rehastim2, Rehastim2Plan};
use fesd::devices::{FrameDir, FrameLog, StimFault, Stimulator};
use fesd::safety::ApprovedPw;
use nix::poll::{PollFd, PollFlags, PollTimeout};

#[derive(Debug, Default, Clone)]
struct Stats {
    received: Vec<Message>,
    invalid_frames: u64,
    violations: Vec<String>,
    watchdog_fired: u32,
    inits_sent: u32,
    last_rx_at: Option<Instant>,
}

#[derive(Debug, Default, Clone, Copy)]
struct Inject {
    silent: bool,
    stim_error: Option<i8>,
    busy: bool,
}

struct Emulator {
    stats: Arc<Mutex<Stats>>,
    inject: Arc<Mutex<Inject>>,
    stop: Arc<AtomicBool>,
    handle: Option<thread::JoinHandle<()>>,
}

const T1: Duration = Duration::from_millis(25);

impl Emulator {
    fn start(master: OwnedFd) -> Self {
        let stats = Arc::new(Mutex::new(Stats::default()));
        let inject = Arc::new(Mutex::new(Inject::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, i, st) = (Arc::clone(&stats), Arc::clone(&inject), Arc::clone(&stop));
        let handle = thread::spawn(move || run(master, &s, &i, &st));
        Self {
            stats,
            inject,
            stop,
            handle: Some(handle),
        }
    }

    fn stats(&self) -> Stats {
        self.stats.lock().expect("stats").clone()
    }

    fn inject(&self, f: impl FnOnce(&mut Inject)) {
        f(&mut self.inject.lock().expect("inject"));
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn send(master: &OwnedFd, pkt: u8, msg: Message) {
    let mut out = [0u8; sm2::FRAME_MAX];
    let n = Packet { pkt, msg }
        .encode_into(&mut out)
        .expect("emulator frame");
    let _ = nix::unistd::write(master, &out[..n]);
}

/// The device side: 0 start mode, 1 CLM initialised, 2 CLM started.
fn run(master: OwnedFd, stats: &Mutex<Stats>, inject: &Mutex<Inject>, stop: &AtomicBool) {
    let mut sc = Scanner::<Sm2>::default();
    let mut buf = [0u8; 512];
    let mut acked = false;
    let mut mode = 0u8;
    let mut dev_pkt = 0u8;
    let mut last_init = Instant::now() - Duration::from_secs(1);
    let mut last_valid = Instant::now();
    let mut last_update: Option<Instant> = None;
    let mut sent_error = false;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let inj = *inject.lock().expect("inject");
        if !acked && now - last_init >= Duration::from_millis(500) {
            dev_pkt = dev_pkt.wrapping_add(1);
            send(&master, dev_pkt, Message::Init { version: 1 });
            stats.lock().expect("stats").inits_sent += 1;
            last_init = now;
        }
        if acked && now - last_valid > Duration::from_millis(1200) {
            acked = false;
            mode = 0;
            stats.lock().expect("stats").watchdog_fired += 1;
        }
        if let (Some(code), false) = (inj.stim_error, sent_error) {
            send(&master, 0, Message::StimulationError { code });
            sent_error = true;
            mode = 0;
        }
        let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
        if !matches!(nix::poll::poll(&mut fds, PollTimeout::from(1u8)), Ok(n) if n > 0) {
            continue;
        }
        let n = match nix::unistd::read(&master, &mut buf) {
            Ok(n) => n,
            Err(_) => break,
        };
        sc.push(&buf[..n]);
        while let Some(r) = sc.next_frame() {
            let mut st = stats.lock().expect("stats");
            st.last_rx_at = Some(now);
            let p = match r {
                Ok(p) => p,
                Err(_) => {
                    st.invalid_frames += 1;
                    continue;
                }
            };
            st.received.push(p.msg);
            if !acked && !matches!(p.msg, Message::InitAck { .. }) {
                st.violations.push(format!("{:?} before InitAck", p.msg));
                continue;
            }
            last_valid = now;
            if sm2::SKIPPED_PKT.contains(&p.pkt) && !matches!(p.msg, Message::InitAck { .. }) {
                st.violations.push(format!("packet number {:#04x}", p.pkt));
            }
            if inj.silent {
                continue;
            }
            let ok = if inj.busy { sm2::result::BUSY } else { 0 };
            let reply = match p.msg {
                Message::InitAck { .. } => {
                    acked = true;
                    None
                }
                Message::Watchdog => None,
                Message::GetStimulationMode => {
                    Some(Message::GetStimulationModeAck { result: ok, mode })
                }
                Message::InitClm(c) => {
                    if c.inter_pulse_code < 13 || c.main_interval_code < 14 {
                        st.violations
                            .push(format!("init below firmware minimum {c:?}"));
                    }
                    mode = 1;
                    Some(Message::InitClmAck { result: ok })
                }
                Message::StartClm(u) => {
                    if let Some(t) = last_update
                        && now - t + Duration::from_millis(2) < T1
                    {
                        st.violations
                            .push(format!("update after {:?} < t1", now - t));
                    }
                    last_update = Some(now);
                    if u.as_slice().iter().any(|p| p.pw_us > 0 && p.pw_us < 20) {
                        st.violations.push("pulse width below 20 us".into());
                    }
                    mode = 2;
                    Some(Message::StartClmAck { result: ok })
                }
                Message::StopClm => {
                    mode = 0;
                    Some(Message::StopClmAck { result: 0 })
                }
                other => {
                    st.violations.push(format!("unexpected {other:?}"));
                    None
                }
            };
            drop(st);
            if let Some(m) = reply {
                send(&master, p.pkt, m);
            }
        }
    }
}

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

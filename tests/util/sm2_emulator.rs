//! A RehaStim2 emulator on a pseudo-terminal master (devices.md §2, §6) for the device tests:
//! validates every frame the driver sends (framing, CRC, nothing before InitAck, packet
//! numbers, the update rate, firmware minimums), runs the 1.2 s device watchdog, sends Init
//! every 500 ms until answered, and injects silence, Busy and StimulationError on request.

#![allow(dead_code)]

use std::os::fd::{AsFd, OwnedFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use fesd::devices::codec::Scanner;
use fesd::devices::codec::sm2::{self, Message, Packet, Sm2};
use nix::poll::{PollFd, PollFlags, PollTimeout};

#[derive(Debug, Default, Clone)]
pub struct Stats {
    pub received: Vec<Message>,
    pub invalid_frames: u64,
    pub violations: Vec<String>,
    pub watchdog_fired: u32,
    pub inits_sent: u32,
    pub last_rx_at: Option<Instant>,
}

#[derive(Debug, Default, Clone, Copy)]
pub struct Inject {
    pub silent: bool,
    pub stim_error: Option<i8>,
    pub busy: bool,
}

pub struct Emulator {
    stats: Arc<Mutex<Stats>>,
    inject: Arc<Mutex<Inject>>,
    stop: Arc<AtomicBool>,
    handle: Option<thread::JoinHandle<()>>,
}

const T1: Duration = Duration::from_millis(25);

impl Emulator {
    pub fn start(master: OwnedFd) -> Self {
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

    pub fn stats(&self) -> Stats {
        self.stats.lock().expect("stats").clone()
    }

    pub fn inject(&self, f: impl FnOnce(&mut Inject)) {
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

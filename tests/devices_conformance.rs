//! One conformance suite over the `Stimulator` and `Goniometer` traits (issue 8): every driver
//! this build has — the simulated leg's devices, `rehastim2` against its emulator, and
//! `serial-line` on a pseudo-terminal — must pass the same checks:
//!
//! * a cyclic call never blocks (each poll returns within [`POLL_BOUND`], far below any
//!   blocking read or reply wait) and never allocates (counting allocator, per thread);
//! * keep-alives only from a healthy tick: an unhealthy loop with an unchanged (zero) target
//!   puts nothing on the wire;
//! * Stop is the last frame written by `stop`;
//! * after a latched fault every later poll reports the fault again (nothing is acted on).

#[path = "util/counting_alloc.rs"]
mod counting_alloc;
#[path = "util/sm2_emulator.rs"]
mod sm2_emulator;

#[global_allocator]
static ALLOC: counting_alloc::Counting = counting_alloc::Counting;

use std::io::Write;
use std::thread;
use std::time::{Duration, Instant};

use fesd::config::{Config, DEMO_TOML, GonioSignal};
use fesd::devices::codec::sm2::{Message, Packet};
use fesd::devices::rehastim2::{Rehastim2, Rehastim2Plan};
use fesd::devices::serial_line::LineSettings;
use fesd::devices::serial_line_gonio::SerialLineGoniometer;
use fesd::devices::{FrameDir, FrameLog, Goniometer, SampleBuf, Stimulator, sim};
use fesd::safety::ApprovedPw;
use fesd::session::SessionPlan;

/// A poll slower than this blocked (a reply wait or a blocking read takes milliseconds).
const POLL_BOUND: Duration = Duration::from_millis(20);

fn sim_pair() -> (sim::SimGoniometer, sim::SimStimulator) {
    let cfg = Config::from_text(DEMO_TOML, "demo", std::path::Path::new("config"), &[])
        .expect("demo configuration");
    let plan = SessionPlan::new(&cfg).expect("plan");
    sim::pair(&plan.devices.sim).expect("simulated leg")
}

fn tx_frames(f: &FrameLog) -> impl Iterator<Item = &[u8]> {
    f.as_slice()
        .iter()
        .filter(|f| f.dir == FrameDir::Tx)
        .map(|f| &f.bytes[..usize::from(f.len)])
}

/// The generic stimulator checks; `is_stop` recognises the driver's Stop frame (`None` for a
/// driver without a wire).
/// Recognises a driver's Stop frame.
type IsStop<'a> = &'a dyn Fn(&[u8]) -> bool;

fn conform_stimulator<S: Stimulator>(s: &mut S, is_stop: Option<IsStop<'_>>) {
    let t0 = Instant::now();
    let mut frames = FrameLog::default();
    let (mut worst, mut allocs) = (Duration::ZERO, 0);
    // Healthy ticks, then unhealthy ones (shorter than a device watchdog after the last
    // healthy keep-alive, which would rightly end the session: tested in devices_rehastim2).
    for (phase, healthy, dur) in [(0, true, 700), (1, false, 600)] {
        let start = t0.elapsed();
        let mut tick = 0u64;
        while t0.elapsed() - start < Duration::from_millis(dur) {
            frames.clear();
            let now = t0.elapsed().as_nanos() as u64;
            let a = Instant::now();
            let (n, r) = counting_alloc::allocations_during(|| {
                s.set_target(ApprovedPw::zero(tick));
                s.poll(now, healthy, &mut frames)
            });
            worst = worst.max(a.elapsed());
            allocs += n;
            assert!(r.is_ok(), "{}: {r:?}", s.name());
            if phase == 1 && t0.elapsed() - start > Duration::from_millis(200) {
                // Past the outstanding healthy keep-alive: nothing may be written.
                assert_eq!(
                    tx_frames(&frames).count(),
                    0,
                    "{}: keep-alive from an unhealthy tick",
                    s.name()
                );
            }
            tick += 1;
            thread::sleep(Duration::from_millis(1));
        }
    }
    assert_eq!(allocs, 0, "{}: allocations in cyclic calls", s.name());
    assert!(worst < POLL_BOUND, "{}: a poll took {worst:?}", s.name());
    frames.clear();
    s.stop(t0.elapsed().as_nanos() as u64, &mut frames)
        .expect("stop written");
    if let Some(is_stop) = is_stop {
        let last = tx_frames(&frames).last().expect("a Stop frame");
        assert!(is_stop(last), "{}: the last frame is not Stop", s.name());
    }
    eprintln!(
        "conformance {}: worst poll {worst:?}, 0 allocations",
        s.name()
    );
}

fn conform_goniometer<G: Goniometer>(g: &mut G, ms: u64) -> usize {
    assert!(g.sample_rate_hz().is_finite() && g.sample_rate_hz() > 0.0);
    let t0 = Instant::now();
    let mut out = SampleBuf::default();
    let (mut worst, mut allocs, mut samples) = (Duration::ZERO, 0, 0);
    while t0.elapsed() < Duration::from_millis(ms) {
        out.clear();
        let now = t0.elapsed().as_nanos() as u64;
        let a = Instant::now();
        let (n, r) = counting_alloc::allocations_during(|| g.poll(now, &mut out));
        worst = worst.max(a.elapsed());
        allocs += n;
        samples += r.expect("healthy adapter");
        thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(allocs, 0, "{}: allocations in poll", g.name());
    assert!(worst < POLL_BOUND, "{}: a poll took {worst:?}", g.name());
    eprintln!(
        "conformance {}: {samples} samples, worst poll {worst:?}",
        g.name()
    );
    samples
}

#[test]
fn the_simulated_devices_conform() {
    let (mut g, mut s) = sim_pair();
    conform_stimulator(&mut s, None);
    assert!(conform_goniometer(&mut g, 300) > 0);
}

#[test]
fn rehastim2_conforms() {
    let pty = nix::pty::openpty(None, None).expect("openpty");
    let emu = sm2_emulator::Emulator::start(pty.master);
    let mut s = Rehastim2::open_fd(
        pty.slave,
        Rehastim2Plan {
            channels: [1, 2, 0, 0],
            frequency_hz: 40.0,
        },
    )
    .expect("handshake");
    let is_stop = |f: &[u8]| matches!(Packet::decode(f), Ok((p, _)) if p.msg == Message::StopClm);
    conform_stimulator(&mut s, Some(&is_stop));
    thread::sleep(Duration::from_millis(30));
    let st = emu.stats();
    assert!(st.violations.is_empty(), "{:?}", st.violations);
    assert_eq!(st.invalid_frames, 0);
    assert_eq!(st.received.last(), Some(&Message::StopClm));
    assert_eq!(st.watchdog_fired, 0);
}

#[test]
fn rehastim2_reports_a_latched_fault_on_every_later_poll() {
    let pty = nix::pty::openpty(None, None).expect("openpty");
    let emu = sm2_emulator::Emulator::start(pty.master);
    let mut s = Rehastim2::open_fd(
        pty.slave,
        Rehastim2Plan {
            channels: [1, 0, 0, 0],
            frequency_hz: 40.0,
        },
    )
    .expect("handshake");
    emu.inject(|i| i.stim_error = Some(-2));
    let t0 = Instant::now();
    let mut frames = FrameLog::default();
    let mut first = None;
    let mut after = 0;
    while t0.elapsed() < Duration::from_millis(300) {
        frames.clear();
        let r = s.poll(t0.elapsed().as_nanos() as u64, true, &mut frames);
        if let Err(f) = r {
            first.get_or_insert(f);
            assert_eq!(Some(f), first, "the fault changed");
            assert_eq!(tx_frames(&frames).count(), 0, "a frame after the fault");
            after += 1;
        }
        thread::sleep(Duration::from_millis(1));
    }
    assert!(first.is_some() && after > 100);
}

#[test]
fn serial_line_conforms() {
    let pty = nix::pty::openpty(None, None).expect("openpty");
    let writer = thread::spawn(move || {
        let mut f = std::fs::File::from(pty.master);
        let t0 = Instant::now();
        for seq in 0..400u32 {
            let due = Duration::from_micros(5_000 * u64::from(seq));
            if let Some(w) = due.checked_sub(t0.elapsed()) {
                thread::sleep(w);
            }
            let line = format!("seq:{seq} t_us:{} adc0:{}\n", 5_000 * seq, 400 + seq % 7);
            if f.write_all(line.as_bytes()).is_err() {
                return;
            }
        }
        thread::sleep(Duration::from_millis(200));
    });
    let settings = LineSettings {
        signal: GonioSignal::Adc0,
        adc_bits: 10,
        adc_vref_v: 5.0,
        sample_rate_hz: Some(200.0),
    };
    let mut g = SerialLineGoniometer::open_fd(pty.slave, 115_200, settings).expect("opens");
    assert!(conform_goniometer(&mut g, 400) > 50);
    writer.join().expect("writer");
}

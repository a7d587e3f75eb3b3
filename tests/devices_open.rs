//! `devices::open` for real kinds: a RehaStim2 (emulated) and a serial-line goniometer, each
//! on a pseudo-terminal opened by path, exactly as `fesd run` opens them from the config.

#[path = "util/sm2_emulator.rs"]
mod sm2_emulator;

use std::io::Write;
use std::thread;
use std::time::{Duration, Instant};

use fesd::config::{Config, DEMO_TOML, GoniometerKind, StimulatorKind};
use fesd::devices::{DeviceOpenError, FrameLog, Goniometer, SampleBuf, Stimulator, open};
use fesd::session::SessionPlan;

fn plan(overrides: &[&str]) -> SessionPlan {
    let o: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
    let cfg = Config::from_text(DEMO_TOML, "demo", std::path::Path::new("config"), &o)
        .expect("configuration");
    SessionPlan::new(&cfg).expect("plan")
}

#[test]
fn serial_line_and_rehastim2_open_from_the_plan() {
    let stim = nix::pty::openpty(None, None).expect("openpty");
    let gonio = nix::pty::openpty(None, None).expect("openpty");
    let stim_path = nix::unistd::ttyname(&stim.slave).expect("ttyname");
    let gonio_path = nix::unistd::ttyname(&gonio.slave).expect("ttyname");
    let emu = sm2_emulator::Emulator::start(stim.master);
    let writer = thread::spawn(move || {
        let mut f = std::fs::File::from(gonio.master);
        let t0 = Instant::now();
        for seq in 0..600u32 {
            if let Some(w) = Duration::from_millis(5 * u64::from(seq)).checked_sub(t0.elapsed()) {
                thread::sleep(w);
            }
            let line = format!("seq:{seq} t_us:{} adc0:300\n", 5_000 * seq);
            if f.write_all(line.as_bytes()).is_err() {
                return;
            }
        }
    });
    let mut p = plan(&[]);
    p.devices.goniometer = GoniometerKind::SerialLine;
    p.devices.stimulator = StimulatorKind::Rehastim2;
    p.devices.hardware.stim_port = Some(stim_path);
    p.devices.hardware.gonio_port = Some(gonio_path);
    p.devices.hardware.gonio_line.sample_rate_hz = None;
    p.devices.hardware.frequency_hz = 40.0;
    let (mut g, mut s) = open(&p.devices).expect("both devices open");
    assert_eq!((g.name(), s.name()), ("serial-line", "rehastim2"));
    assert!(
        (g.sample_rate_hz() - 200.0).abs() < 1.0,
        "{}",
        g.sample_rate_hz()
    );
    let mut out = SampleBuf::default();
    thread::sleep(Duration::from_millis(20));
    assert!(g.poll(1, &mut out).expect("samples") > 0);
    assert!(s.last_resort_stop().is_some());
    // The stimulator is fed right after opening: its device watchdog has not fired.
    let mut frames = FrameLog::default();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(1500) {
        frames.clear();
        let now = t0.elapsed().as_nanos() as u64;
        s.set_target(fesd::safety::ApprovedPw::zero(0));
        assert!(s.poll(now, true, &mut frames).is_ok());
        thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(emu.stats().watchdog_fired, 0);
    s.stop(2, &mut frames).expect("stop");
    thread::sleep(Duration::from_millis(30));
    let st = emu.stats();
    assert!(st.violations.is_empty(), "{:?}", st.violations);
    assert_eq!(
        st.received.last(),
        Some(&fesd::devices::codec::sm2::Message::StopClm)
    );
    drop(g);
    writer.join().expect("writer");
}

#[test]
fn a_missing_port_or_an_unsupported_pair_is_one_line() {
    let mut p = plan(&[]);
    p.devices.goniometer = GoniometerKind::SerialLine;
    p.devices.stimulator = StimulatorKind::Rehastim2;
    p.devices.hardware.stim_port = None;
    p.devices.hardware.gonio_port = None;
    let e = open(&p.devices).err().expect("refused");
    assert!(matches!(e, DeviceOpenError::NoPort("goniometer")), "{e}");
    assert_eq!(e.to_string(), "goniometer.port is not set");
    p.devices.stimulator = StimulatorKind::Rehamove3;
    let e = open(&p.devices).err().expect("refused");
    assert!(e.to_string().contains("no driver"), "{e}");
    assert!(!e.to_string().contains('\n'));
}

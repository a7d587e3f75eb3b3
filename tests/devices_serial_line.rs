//! The `serial-line` goniometer on a pseudo-terminal: a writer thread plays the Arduino
//! (reset noise, then labelled lines at a fixed rate), the adapter opens, measures the rate,
//! and delivers samples; garbage latches, a vanished port is a fault.

use std::io::Write;
use std::os::fd::OwnedFd;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use fesd::config::GonioSignal;
use fesd::devices::serial_line::LineSettings;
use fesd::devices::serial_line_gonio::SerialLineGoniometer;
use fesd::devices::{GonioFault, Goniometer, SampleBuf, SampleStatus};

const SETTINGS: LineSettings = LineSettings {
    signal: GonioSignal::Adc0,
    adc_bits: 10,
    adc_vref_v: 5.0,
    sample_rate_hz: None,
};

/// 0 = lines, 1 = garbage, 2 = silence, 3 = hang up.
fn arduino(master: OwnedFd, mode: Arc<AtomicU8>) -> thread::JoinHandle<()> {
    thread::spawn(move || {
        let mut f = std::fs::File::from(master);
        let _ = f.write_all(b"\x00\xfe boot\r\n");
        let t0 = Instant::now();
        let mut seq = 0u32;
        loop {
            let due = Duration::from_micros(5_000 * u64::from(seq));
            if let Some(wait) = due.checked_sub(t0.elapsed()) {
                thread::sleep(wait);
            }
            let line = match mode.load(Ordering::Relaxed) {
                0 => format!(
                    "seq:{seq} t_us:{} adc0:{}\r\n",
                    1_000 + 5_000 * seq,
                    300 + seq % 50
                ),
                1 => "seq:?? garbage\n".to_string(),
                2 => String::new(),
                _ => return,
            };
            if f.write_all(line.as_bytes()).is_err() {
                return;
            }
            seq += 1;
        }
    })
}

#[test]
fn opens_measures_the_rate_and_delivers_every_sample() {
    let pty = nix::pty::openpty(None, None).expect("openpty");
    let mode = Arc::new(AtomicU8::new(0));
    let w = arduino(pty.master, Arc::clone(&mode));
    let mut g = SerialLineGoniometer::open_fd(pty.slave, 115_200, SETTINGS).expect("opens");
    assert!(
        (g.sample_rate_hz() - 200.0).abs() < 1.0,
        "{}",
        g.sample_rate_hz()
    );
    let t0 = Instant::now();
    let mut out = SampleBuf::default();
    let (mut ok, mut worst) = (0, Duration::ZERO);
    while t0.elapsed() < Duration::from_millis(500) {
        out.clear();
        let a = Instant::now();
        g.poll(t0.elapsed().as_nanos() as u64, &mut out)
            .expect("healthy");
        worst = worst.max(a.elapsed());
        ok += out
            .as_slice()
            .iter()
            .filter(|s| s.status == SampleStatus::Ok)
            .count();
        thread::sleep(Duration::from_millis(1));
    }
    assert!((90..=110).contains(&ok), "{ok} samples in 0.5 s at 200 Hz");
    assert_eq!(g.counters().parse_errors, 0);
    eprintln!("serial-line: {ok} samples in 0.5 s, worst poll {worst:?}");

    // Garbage latches after the configured number of bad lines.
    mode.store(1, Ordering::Relaxed);
    let mut fault = None;
    while t0.elapsed() < Duration::from_millis(1500) && fault.is_none() {
        out.clear();
        fault = g.poll(t0.elapsed().as_nanos() as u64, &mut out).err();
        thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(fault, Some(GonioFault::Garbage));

    // A vanished port.
    mode.store(3, Ordering::Relaxed);
    w.join().expect("writer");
    let mut fault = None;
    for _ in 0..100 {
        out.clear();
        if let Err(f) = g.poll(t0.elapsed().as_nanos() as u64, &mut out) {
            fault = Some(f);
            break;
        }
        thread::sleep(Duration::from_millis(2));
    }
    assert!(
        matches!(fault, Some(GonioFault::PortGone | GonioFault::Garbage)),
        "{fault:?}"
    );
}

#[test]
fn a_silent_port_fails_to_open_with_one_line() {
    let pty = nix::pty::openpty(None, None).expect("openpty");
    let t0 = Instant::now();
    let e = SerialLineGoniometer::open_fd(
        pty.slave,
        115_200,
        LineSettings {
            sample_rate_hz: Some(100.0),
            ..SETTINGS
        },
    )
    .err()
    .expect("no data");
    assert!(e.to_string().contains("no valid line"), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(5));
    drop(pty.master);
}

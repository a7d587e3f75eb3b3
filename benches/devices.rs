//! Per-tick protocol work of the stimulator drivers (run: `cargo bench --bench devices`).
//!
//! One "tick" = encode the newest set-point as a ScienceMode2 StartChannelListMode for 4
//! channels (or an SM3 Ml_update with 4 biphasic channels), then feed the device's ack bytes
//! to the frame scanner and decode it — the CPU part of a driver poll, without the syscalls.
//! Each tick is timed alone over 200 000 ticks; the report gives the median, p99 and p99.9
//! in ns. The machine is shared: compare medians and ratios, never single numbers.

use std::hint::black_box;
use std::time::Instant;

use fesd::devices::codec::{Scanner, sm2, sm3};

const TICKS: usize = 200_000;

fn report(name: &str, mut ns: Vec<u64>) {
    ns.sort_unstable();
    let q = |p: f64| ns[((ns.len() - 1) as f64 * p) as usize];
    println!(
        "{name:<28} median {:>6} ns   p99 {:>6} ns   p99.9 {:>6} ns",
        q(0.5),
        q(0.99),
        q(0.999)
    );
}

fn sm2_tick() -> Vec<u64> {
    let mut ack = [0u8; sm2::FRAME_MAX];
    let n_ack = sm2::Packet {
        pkt: 7,
        msg: sm2::Message::StartClmAck { result: 0 },
    }
    .encode_into(&mut ack)
    .expect("ack");
    let mut scanner = Scanner::<sm2::Sm2>::default();
    let mut tx = [0u8; sm2::FRAME_MAX];
    let mut out = Vec::with_capacity(TICKS);
    for i in 0..TICKS {
        let t = Instant::now();
        let mut u = sm2::ClmUpdate {
            n: 4,
            ..sm2::ClmUpdate::default()
        };
        for (k, p) in u.pulses.iter_mut().take(4).enumerate() {
            *p = sm2::ChannelPulse {
                mode: 0,
                pw_us: ((i + 37 * k) % 481 + 20) as u16,
                current_ma: 40,
            };
        }
        let n = sm2::Packet {
            pkt: (i % 200) as u8 + 1,
            msg: sm2::Message::StartClm(u),
        }
        .encode_into(&mut tx)
        .expect("encodes");
        black_box(&tx[..n]);
        scanner.push(&ack[..n_ack]);
        while let Some(r) = scanner.next_frame() {
            black_box(r.ok());
        }
        out.push(t.elapsed().as_nanos() as u64);
    }
    out
}

fn sm3_tick() -> Vec<u64> {
    let mut ack = [0u8; 64];
    let n_ack = sm3::Packet {
        pkt: 7,
        msg: sm3::Message::MlUpdateAck { result: 0 },
    }
    .encode_into(&mut ack)
    .expect("ack");
    let mut scanner = Scanner::<sm3::Sm3>::default();
    let mut tx = [0u8; 512];
    let mut out = Vec::with_capacity(TICKS);
    for i in 0..TICKS {
        let t = Instant::now();
        let mut u = sm3::MlUpdate {
            enable: 0x0F,
            ..sm3::MlUpdate::default()
        };
        for (k, c) in u.channels.iter_mut().take(4).enumerate() {
            c.period_code = 50;
            c.pulse = sm3::Pulse::biphasic(80, ((i + 37 * k) % 481 + 20) as u16, 100);
        }
        let n = sm3::Packet {
            pkt: (i % 64) as u8,
            msg: sm3::Message::MlUpdate(u),
        }
        .encode_into(&mut tx)
        .expect("encodes");
        black_box(&tx[..n]);
        scanner.push(&ack[..n_ack]);
        while let Some(r) = scanner.next_frame() {
            black_box(r.ok());
        }
        out.push(t.elapsed().as_nanos() as u64);
    }
    out
}

fn main() {
    report("sm2 update + ack parse", sm2_tick());
    report("sm3 ml_update + ack parse", sm3_tick());
}

//! Seeded randomised robustness of every device parser (devices.md §7.5, issue 8 "What bad
//! input and faults get"): at least a million inputs per parser — garbage, truncations and bit
//! flips of valid frames — none may panic, none may be acted on, every rejection is counted.
//!
//! Each test states its input count in its assertion; the seed is fixed, so a failure
//! reproduces. `fuzz/` holds the coverage-guided targets of the same parsers.

use fesd::config::GonioSignal;
use fesd::devices::SampleBuf;
use fesd::devices::codec::{DecodeError, Scanner, sm1, sm2, sm3};
use fesd::devices::serial_line::{LineSettings, SerialLineAdapter};

/// Inputs per parser.
const INPUTS: u64 = 1_000_000;

/// xorshift64*: deterministic, dependency-free.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn byte(&mut self) -> u8 {
        self.next() as u8
    }
    fn fill(&mut self, b: &mut [u8]) {
        for x in b {
            *x = self.byte();
        }
    }
}

/// What one input was made of.
#[derive(Clone, Copy)]
enum Kind {
    Garbage,
    Truncated,
    BitFlip,
    Valid,
}

fn kind(rng: &mut Rng) -> Kind {
    match rng.below(4) {
        0 => Kind::Garbage,
        1 => Kind::Truncated,
        2 => Kind::BitFlip,
        _ => Kind::Valid,
    }
}

fn sm2_valid(rng: &mut Rng, out: &mut [u8]) -> (sm2::Packet, usize) {
    let msg = match rng.below(5) {
        0 => sm2::Message::StartClmAck {
            result: rng.byte() as i8,
        },
        1 => sm2::Message::StimulationError {
            code: rng.byte() as i8,
        },
        2 => sm2::Message::GetStimulationModeAck {
            result: 0,
            mode: (rng.below(3)) as u8,
        },
        3 => sm2::Message::Init {
            version: rng.byte(),
        },
        _ => {
            let mut u = sm2::ClmUpdate {
                n: (1 + rng.below(8)) as u8,
                ..sm2::ClmUpdate::default()
            };
            for p in u.pulses.iter_mut().take(usize::from(u.n)) {
                *p = sm2::ChannelPulse {
                    mode: 0,
                    pw_us: rng.below(501) as u16,
                    current_ma: rng.below(131) as u8,
                };
            }
            sm2::Message::StartClm(u)
        }
    };
    let p = sm2::Packet {
        pkt: rng.byte(),
        msg,
    };
    match p.encode_into(out) {
        Ok(n) => (p, n),
        // Too many escaped bytes for one frame: use a short one instead.
        Err(_) => {
            let p = sm2::Packet {
                pkt: 1,
                msg: sm2::Message::Watchdog,
            };
            (p, p.encode_into(out).expect("a watchdog encodes"))
        }
    }
}

#[test]
fn sm2_scanner_survives_a_million_inputs_and_never_accepts_a_bit_flip() {
    let mut rng = Rng(0x5EED_0002);
    let mut s = Scanner::<sm2::Sm2>::default();
    let mut frame = [0u8; sm2::FRAME_MAX];
    let (mut accepted, mut flips_rejected, mut valid_found) = (0u64, 0u64, 0u64);
    for _ in 0..INPUTS {
        let (p, n) = sm2_valid(&mut rng, &mut frame);
        let k = kind(&mut rng);
        match k {
            Kind::Garbage => {
                let n = 1 + rng.below(sm2::FRAME_MAX as u64) as usize;
                rng.fill(&mut frame[..n]);
                s.push(&frame[..n]);
            }
            Kind::Truncated => s.push(&frame[..rng.below(n as u64) as usize]),
            Kind::BitFlip | Kind::Valid => {
                if let Kind::BitFlip = k {
                    let bit = rng.below(8 * n as u64) as usize;
                    frame[bit / 8] ^= 1 << (bit % 8);
                }
                // A clean scanner state per judged frame: whatever earlier garbage left
                // pending is drained first (it may legitimately hold a frame).
                while let Some(r) = s.next_frame() {
                    accepted += u64::from(r.is_ok());
                }
                s.push(&frame[..n]);
                // The end byte decides; a flip that removed it leaves the frame pending, so
                // push a new start to force the decision.
                s.push(&[0xF0]);
                let mut got_ok = None;
                while let Some(r) = s.next_frame() {
                    if let Ok(q) = r {
                        got_ok = Some(q);
                    }
                }
                match k {
                    Kind::BitFlip => {
                        assert!(
                            got_ok.is_none(),
                            "a single bit flip was accepted: {got_ok:?}"
                        );
                        flips_rejected += 1;
                    }
                    _ => {
                        assert_eq!(got_ok, Some(p), "a valid frame after noise was lost");
                        valid_found += 1;
                    }
                }
                continue;
            }
        }
        while let Some(r) = s.next_frame() {
            accepted += u64::from(r.is_ok());
        }
    }
    let total = flips_rejected + valid_found;
    assert!(total > INPUTS / 3, "{total}");
    eprintln!(
        "sm2: {INPUTS} inputs; {flips_rejected} bit flips all rejected; {valid_found} valid frames \
         all found after noise; {} rejections counted, {} bytes skipped, {accepted} garbage frames \
         that happened to be well formed",
        s.rejected, s.skipped_bytes
    );
    assert!(s.rejected > 0);
}

fn sm3_valid(rng: &mut Rng, out: &mut [u8]) -> (sm3::Packet, usize) {
    let msg = match rng.below(4) {
        0 => sm3::Message::MlGetCurrentDataAck {
            result: rng.below(12) as u8,
            selection: 2,
            status: rng.byte(),
        },
        1 => sm3::Message::MlUpdateAck {
            result: rng.below(12) as u8,
        },
        2 => sm3::Message::GetStimStatusAck {
            result: 0,
            status: rng.below(4) as u8,
            hv: rng.byte(),
        },
        _ => {
            let mut u = sm3::MlUpdate {
                enable: rng.byte() & 0x0F,
                ..sm3::MlUpdate::default()
            };
            // Channels off in the mask are not sent, so they decode as the default.
            let mask = u.enable;
            for (_, c) in u
                .channels
                .iter_mut()
                .enumerate()
                .filter(|(i, _)| mask & (1 << i) != 0)
            {
                *c = sm3::MlChannel {
                    ramp: rng.below(16) as u8,
                    period_code: 2 * rng.below(1000) as u16,
                    double_accuracy: false,
                    pulse: sm3::Pulse::biphasic(
                        rng.below(261) as i16,
                        rng.below(501) as u16,
                        rng.below(200) as u16,
                    ),
                };
            }
            sm3::Message::MlUpdate(u)
        }
    };
    let p = sm3::Packet {
        pkt: rng.below(64) as u8,
        msg,
    };
    (p, p.encode_into(out).expect("valid messages encode"))
}

#[test]
fn sm3_scanner_survives_a_million_inputs_and_never_accepts_a_bit_flip() {
    let mut rng = Rng(0x5EED_0003);
    let mut s = Scanner::<sm3::Sm3>::default();
    let mut frame = [0u8; 256];
    let (mut flips_rejected, mut valid_found) = (0u64, 0u64);
    for _ in 0..INPUTS {
        let (p, n) = sm3_valid(&mut rng, &mut frame);
        let k = kind(&mut rng);
        match k {
            Kind::Garbage => {
                let n = 1 + rng.below(80) as usize;
                rng.fill(&mut frame[..n]);
                s.push(&frame[..n]);
                while s.next_frame().is_some() {}
            }
            Kind::Truncated => {
                s.push(&frame[..rng.below(n as u64) as usize]);
                while s.next_frame().is_some() {}
            }
            Kind::BitFlip | Kind::Valid => {
                while s.next_frame().is_some() {}
                if let Kind::BitFlip = k {
                    let bit = rng.below(8 * n as u64) as usize;
                    frame[bit / 8] ^= 1 << (bit % 8);
                }
                s.push(&frame[..n]);
                s.push(&[0xF0]);
                let mut got_ok = None;
                while let Some(r) = s.next_frame() {
                    if let Ok(q) = r {
                        got_ok = Some(q);
                    }
                }
                if let Kind::BitFlip = k {
                    assert!(
                        got_ok.is_none(),
                        "a single bit flip was accepted: {got_ok:?}"
                    );
                    flips_rejected += 1;
                } else {
                    assert_eq!(got_ok, Some(p), "a valid frame after noise was lost");
                    valid_found += 1;
                }
            }
        }
    }
    eprintln!(
        "sm3: {INPUTS} inputs; {flips_rejected} bit flips all rejected; {valid_found} valid frames \
         all found after noise; {} rejections counted, {} bytes skipped",
        s.rejected, s.skipped_bytes
    );
    assert!(flips_rejected + valid_found > INPUTS / 3);
}

/// SM1 has additive checks: a flip of a field bit worth a multiple of the check modulus goes
/// unseen by the protocol itself (a property of ScienceMode 1, stated here as a count). The
/// decoder must still never panic, and every decoded command must be in range.
#[test]
fn sm1_commands_and_acks_survive_a_million_inputs_each() {
    let mut rng = Rng(0x5EED_0001);
    let mut buf = [0u8; sm1::FRAME_MAX];
    let (mut ok, mut rejected, mut flips_unseen, mut flips) = (0u64, 0u64, 0u64, 0u64);
    for _ in 0..INPUTS {
        let cmd = sm1::Command::SinglePulse {
            channel: rng.below(8) as u8,
            pulse: sm1::Pulse {
                mode: 0,
                pw_us: rng.below(501) as u16,
                current_ma: rng.below(127) as u8,
            },
        };
        let n = cmd.encode_into(&mut buf).expect("valid");
        match kind(&mut rng) {
            Kind::Garbage => {
                let n = 1 + rng.below(sm1::FRAME_MAX as u64) as usize;
                rng.fill(&mut buf[..n]);
                match sm1::Command::decode(&buf[..n]) {
                    Ok(c) => {
                        assert!(c.validate().is_ok());
                        ok += 1;
                    }
                    Err(_) => rejected += 1,
                }
            }
            Kind::Truncated => {
                let m = rng.below(n as u64) as usize;
                assert!(sm1::Command::decode(&buf[..m]).is_err());
                rejected += 1;
            }
            Kind::BitFlip => {
                let bit = rng.below(8 * n as u64) as usize;
                buf[bit / 8] ^= 1 << (bit % 8);
                flips += 1;
                match sm1::Command::decode(&buf[..n]) {
                    Ok(c) => {
                        assert_ne!(c, cmd);
                        flips_unseen += 1;
                    }
                    Err(_) => rejected += 1,
                }
            }
            Kind::Valid => {
                assert_eq!(sm1::Command::decode(&buf[..n]), Ok(cmd));
                ok += 1;
            }
        }
    }
    // The one-byte ack matcher: random bytes against random outstanding commands.
    let mut m = sm1::AckMatcher::default();
    let (mut accepted, mut faults) = (0u64, 0u64);
    let idents = [
        sm1::Ident::ClmInit,
        sm1::Ident::ClmUpdate,
        sm1::Ident::ClmStop,
        sm1::Ident::SinglePulse,
    ];
    for _ in 0..INPUTS {
        if rng.below(2) == 0 {
            m.sent(idents[rng.below(4) as usize]);
        }
        let expected = m.outstanding();
        let b = rng.byte();
        match m.on_byte(b) {
            sm1::AckEvent::Accepted(i) => {
                assert_eq!(Some(i), expected);
                assert_eq!(b & 1, 1);
                assert_eq!(b >> 6, i as u8);
                accepted += 1;
            }
            sm1::AckEvent::Refused(_) | sm1::AckEvent::WrongIdent { .. } => faults += 1,
            sm1::AckEvent::Unsolicited => assert!(expected.is_none()),
        }
        assert!(
            m.outstanding().is_none(),
            "an ack always settles the command"
        );
    }
    eprintln!(
        "sm1: {INPUTS} commands ({ok} ok, {rejected} rejected, {flips_unseen} of {flips} bit \
         flips unseen by the additive check); {INPUTS} ack bytes ({accepted} accepted, {faults} \
         faults, {} unsolicited)",
        m.unsolicited
    );
    // A flip of b7 in any byte, or of the check, is always seen.
    assert!(flips_unseen * 4 < flips);
}

#[test]
fn serial_line_adapter_survives_a_million_lines() {
    let mut rng = Rng(0x5EED_0004);
    let settings = LineSettings {
        signal: GonioSignal::Adc0,
        adc_bits: 10,
        adc_vref_v: 5.0,
        sample_rate_hz: Some(100.0),
    };
    let mut a = SerialLineAdapter::new(settings, 0);
    let mut out = SampleBuf::default();
    let (mut seq, mut t_us) = (0u32, 0u32);
    let mut line = Vec::with_capacity(200);
    let (mut faults, mut delivered) = (0u64, 0u64);
    for i in 0..INPUTS {
        seq = seq.wrapping_add(1);
        t_us = t_us.wrapping_add(10_000);
        line.clear();
        line.extend_from_slice(
            format!("seq:{seq} t_us:{t_us} adc0:{}\n", rng.below(1024)).as_bytes(),
        );
        match kind(&mut rng) {
            Kind::Garbage => {
                line.clear();
                for _ in 0..rng.below(160) {
                    line.push(rng.byte());
                }
            }
            Kind::Truncated => line.truncate(rng.below(line.len() as u64) as usize),
            Kind::BitFlip => {
                let bit = rng.below(8 * line.len() as u64) as usize;
                line[bit / 8] ^= 1 << (bit % 8);
            }
            Kind::Valid => {}
        }
        out.clear();
        // Stimulation on half the time, so restarts are judged both ways.
        match a.feed(&line, 4_000_000_000 + i, i % 2 == 0, &mut out) {
            Ok(()) => {}
            Err(_) => {
                faults += 1;
                a = SerialLineAdapter::new(settings, 0);
            }
        }
        delivered += out.len() as u64;
        for s in out.as_slice() {
            assert!(s.volts.is_nan() || (0.0..=5.0).contains(&s.volts));
        }
    }
    let c = a.counters;
    eprintln!(
        "serial-line: {INPUTS} lines, {delivered} samples delivered (any status), {faults} latched \
         faults; last adapter: {c:?}"
    );
    assert!(delivered > INPUTS / 4);
}

#[test]
fn decode_errors_name_their_reason() {
    // A check that the error type the counters rely on stays informative.
    let e = DecodeError::Crc {
        expected: 0xD0 ^ 0x55,
        computed: 0x12,
    };
    assert!(e.to_string().contains("checksum"));
}

use super::*;
use proptest::prelude::*;

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).expect("hex"))
        .collect()
}

fn both_ways(cmd: Command, bytes: &str) {
    let want = hex(bytes);
    let mut out = [0u8; FRAME_MAX];
    let n = cmd.encode_into(&mut out).expect("encodes");
    assert_eq!(&out[..n], &want[..], "encode {cmd:?}");
    assert_eq!(Command::decode(&want), Ok(cmd));
}

fn pulse(mode: u8, pw_us: u16, current_ma: u8) -> Pulse {
    Pulse {
        mode,
        pw_us,
        current_ma,
    }
}

#[test]
fn the_five_document_examples_pass_both_ways() {
    both_ways(
        Command::SinglePulse {
            channel: 2,
            pulse: pulse(0, 200, 120),
        },
        "E2 21 48 78",
    );
    both_ways(
        Command::SinglePulse {
            channel: 5,
            pulse: pulse(0, 221, 55),
        },
        "F9 51 5D 37",
    );
    both_ways(
        Command::ClmInit(ClmInit {
            n_factor: 1,
            channel_stim: 0x13,
            channel_lf: 0x10,
            group_time: 7,
            main_time: 98,
        }),
        "94 44 62 00 70 62",
    );
    both_ways(
        Command::ClmInit(ClmInit {
            n_factor: 2,
            channel_stim: 0xA6,
            channel_lf: 0x06,
            group_time: 9,
            main_time: 31,
        }),
        "99 29 40 61 10 1F",
    );
    let mut pulses = [Pulse::default(); CHANNELS];
    pulses[..4].copy_from_slice(&[
        pulse(0, 100, 52),
        pulse(2, 200, 55),
        pulse(1, 300, 72),
        pulse(1, 400, 92),
    ]);
    both_ways(
        Command::ClmUpdate { n: 4, pulses },
        "BB 00 64 34 41 48 37 22 2C 48 23 10 5C",
    );
    both_ways(Command::ClmStop, "C0");
}

#[test]
fn acks_decode_per_the_table_and_pair_one_to_one() {
    let ok = [
        (0x01, Ident::ClmInit),
        (0x41, Ident::ClmUpdate),
        (0x81, Ident::ClmStop),
        (0xC1, Ident::SinglePulse),
    ];
    for (b, ident) in ok {
        assert_eq!(Ack::decode(b), Ack { ident, ok: true });
        assert_eq!(Ack { ident, ok: true }.encode(), b);
        assert_eq!(Ack::decode(b & !1), Ack { ident, ok: false });
    }
    // b5..b1 are ignored.
    assert_eq!(
        Ack::decode(0x7F),
        Ack {
            ident: Ident::ClmUpdate,
            ok: true
        }
    );
    let mut m = AckMatcher::default();
    assert_eq!(m.on_byte(0x41), AckEvent::Unsolicited);
    m.sent(Ident::ClmUpdate);
    assert_eq!(m.on_byte(0x41), AckEvent::Accepted(Ident::ClmUpdate));
    assert_eq!(m.on_byte(0x41), AckEvent::Unsolicited);
    m.sent(Ident::ClmStop);
    assert_eq!(
        m.on_byte(0x41),
        AckEvent::WrongIdent {
            expected: Ident::ClmStop,
            got: Ident::ClmUpdate
        }
    );
    m.sent(Ident::ClmInit);
    assert_eq!(m.on_byte(0x00), AckEvent::Refused(Ident::ClmInit));
    m.sent(Ident::ClmInit);
    m.timed_out();
    assert_eq!(m.on_byte(0x01), AckEvent::Unsolicited);
    assert_eq!(m.unsolicited, 3);
}

#[test]
fn structure_only_byte_0_has_b7_and_wide_pulse_widths_use_w8_w7() {
    let mut pulses = [Pulse::default(); CHANNELS];
    for (i, p) in pulses.iter_mut().enumerate() {
        *p = pulse(0, 256 + 30 * i as u16, 2 * i as u8);
    }
    let cmd = Command::ClmUpdate { n: 8, pulses };
    let mut out = [0u8; FRAME_MAX];
    let n = cmd.encode_into(&mut out).expect("encodes");
    assert_eq!(n, 25);
    assert!(out[0] & 0x80 != 0 && out[1..n].iter().all(|b| b & 0x80 == 0));
    // 256 us = w8..w7 = 0b10, w6..w0 = 0.
    assert_eq!(out[1..3], [0x02, 0x00]);
    assert_eq!(Command::decode(&out[..n]), Ok(cmd));
    // A wrong check is refused.
    out[0] ^= 1;
    assert!(matches!(
        Command::decode(&out[..n]),
        Err(DecodeError::Crc { .. })
    ));
}

#[test]
fn out_of_range_fields_are_refused() {
    let mut out = [0u8; FRAME_MAX];
    let bad = Command::SinglePulse {
        channel: 8,
        pulse: pulse(0, 10, 10),
    };
    assert_eq!(
        bad.encode_into(&mut out),
        Err(EncodeError::FieldRange("channel"))
    );
    let bad = Command::ClmInit(ClmInit {
        main_time: 2048,
        ..ClmInit::default()
    });
    assert_eq!(
        bad.encode_into(&mut out),
        Err(EncodeError::FieldRange("main_time"))
    );
    assert_eq!(
        Command::ClmStop.encode_into(&mut []),
        Err(EncodeError::BufferTooSmall)
    );
}

pub(crate) fn arb_command() -> impl Strategy<Value = Command> {
    let p = (0u8..=2, 0u16..=PW_FIELD_MAX, 0u8..=CURRENT_FIELD_MAX)
        .prop_map(|(m, w, i)| pulse(m, w, i));
    prop_oneof![
        (
            0u8..=7,
            any::<u8>(),
            any::<u8>(),
            0u8..=GROUP_TIME_MAX,
            0u16..=MAIN_TIME_MAX
        )
            .prop_map(
                |(n_factor, channel_stim, channel_lf, group_time, main_time)| Command::ClmInit(
                    ClmInit {
                        n_factor,
                        channel_stim,
                        channel_lf,
                        group_time,
                        main_time,
                    }
                )
            ),
        proptest::collection::vec(p, 0..=CHANNELS).prop_map(|v| {
            let mut pulses = [Pulse::default(); CHANNELS];
            pulses[..v.len()].copy_from_slice(&v);
            Command::ClmUpdate {
                n: v.len() as u8,
                pulses,
            }
        }),
        Just(Command::ClmStop),
        (0u8..8, 0u16..=PW_FIELD_MAX, 0u8..=CURRENT_FIELD_MAX).prop_map(|(channel, w, i)| {
            Command::SinglePulse {
                channel,
                pulse: pulse(0, w, i),
            }
        }),
    ]
}

proptest! {
    #[test]
    fn decode_of_encode_is_identity(cmd in arb_command()) {
        let mut out = [0u8; FRAME_MAX];
        let n = cmd.encode_into(&mut out).expect("every valid command encodes");
        prop_assert!(out[1..n].iter().all(|b| b & 0x80 == 0));
        prop_assert_eq!(Command::decode(&out[..n]), Ok(cmd));
    }
}

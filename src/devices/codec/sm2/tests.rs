use super::*;
use crate::devices::codec::Scanner;
use crate::devices::codec::crc::tests::crc8_bitwise;
use proptest::prelude::*;

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).expect("hex"))
        .collect()
}

fn both_ways(pkt: u8, msg: Message, bytes: &str) {
    let want = hex(bytes);
    let mut out = [0u8; FRAME_MAX];
    let n = Packet { pkt, msg }.encode_into(&mut out).expect("encodes");
    assert_eq!(&out[..n], &want[..], "encode {msg:?}");
    let (p, used) = Packet::decode(&want).expect("decodes");
    assert_eq!(used, want.len());
    assert_eq!(p, Packet { pkt, msg });
}

#[test]
fn devices_md_vectors_pass_both_ways() {
    both_ways(
        0,
        Message::InitAck { result: 0 },
        "F0 81 7F 81 56 00 02 00 0F",
    );
    both_ways(1, Message::Watchdog, "F0 81 5C 81 57 01 04 0F");
    both_ways(
        3,
        Message::InitClm(ClmInit {
            low_freq_factor: 0,
            active: 0x01,
            active_low_freq: 0,
            inter_pulse_code: 13,
            main_interval_code: 48,
            execution: 0,
        }),
        "F0 81 35 81 5C 03 1E 00 01 00 0D 00 30 00 0F",
    );
    let mut u = ClmUpdate {
        n: 1,
        ..ClmUpdate::default()
    };
    u.pulses[0] = ChannelPulse {
        mode: 0,
        pw_us: 300,
        current_ma: 40,
    };
    both_ways(
        4,
        Message::StartClm(u),
        "F0 81 74 81 53 04 20 00 01 2C 28 0F",
    );
    both_ways(7, Message::StopClm, "F0 81 D0 81 57 07 22 0F");
}

#[test]
fn the_negative_vector_is_a_crc_error_and_never_a_packet() {
    let bad = hex("F0 81 D0 81 53 03 20 00 01 5E 05 0F");
    assert!(matches!(Packet::decode(&bad), Err(DecodeError::Crc { .. })));
    let mut s = Scanner::<Sm2>::default();
    s.push(&bad);
    assert!(matches!(s.next_frame(), Some(Err(DecodeError::Crc { .. }))));
    assert!(s.next_frame().is_none());
    assert_eq!(s.rejected, 1);
}

/// Data bytes that need stuffing (15 mA = `0F`, 129 mA = `81`, 240 µs = `00 F0`), checked by
/// the structure rules of devices.md §7.5 and a bitwise CRC.
#[test]
fn stuffed_frames_keep_the_markers_unique_and_recompute() {
    let mut u = ClmUpdate {
        n: 3,
        ..ClmUpdate::default()
    };
    u.pulses[0] = ChannelPulse {
        mode: 0,
        pw_us: 240,
        current_ma: 15,
    };
    u.pulses[1] = ChannelPulse {
        mode: 0,
        pw_us: 0x81,
        current_ma: 129,
    };
    u.pulses[2] = ChannelPulse {
        mode: 1,
        pw_us: 0x0F,
        current_ma: 0,
    };
    let mut out = [0u8; FRAME_MAX];
    let n = Packet {
        pkt: 9,
        msg: Message::StartClm(u),
    }
    .encode_into(&mut out)
    .expect("encodes");
    let f = &out[..n];
    // Hand check of the first pulse: mode 00, PW 00 F0 -> 00 81 A5, current 0F -> 81 5A.
    assert_eq!(
        &f[5..14],
        &[0x09, 0x20, 0x00, 0x00, 0x81, 0xA5, 0x81, 0x5A, 0x00]
    );
    assert_structure(f);
    let (p, _) = Packet::decode(f).expect("decodes");
    assert_eq!(p.msg, Message::StartClm(u));
}

fn assert_structure(f: &[u8]) {
    assert_eq!(f[0], 0xF0);
    assert_eq!(*f.last().expect("nonempty"), 0x0F);
    let payload = &f[5..f.len() - 1];
    assert!(!payload.contains(&0xF0) && !payload.contains(&0x0F));
    assert_eq!(usize::from(f[4] ^ 0x55), payload.len());
    assert_eq!(f[2] ^ 0x55, crc8_bitwise(payload));
}

#[test]
fn every_device_reply_round_trips() {
    let replies = [
        Message::Init { version: 1 },
        Message::UnknownCommand { cmd: 99 },
        Message::GetStimulationModeAck { result: 0, mode: 2 },
        Message::InitClmAck { result: -2 },
        Message::StartClmAck { result: -8 },
        Message::StopClmAck { result: 0 },
        Message::SinglePulseAck { result: -1 },
        Message::StimulationError { code: -1 },
        Message::StimulationError { code: -2 },
        Message::StimulationError { code: -3 },
    ];
    let mut out = [0u8; FRAME_MAX];
    for (i, msg) in replies.into_iter().enumerate() {
        let p = Packet { pkt: i as u8, msg };
        let n = p.encode_into(&mut out).expect("encodes");
        assert_structure(&out[..n]);
        assert_eq!(Packet::decode(&out[..n]), Ok((p, n)));
    }
}

#[test]
fn the_counter_never_yields_a_skipped_value() {
    let mut c = PacketCounter::default();
    let taken: Vec<u8> = (0..251 * 3).map(|_| c.take()).collect();
    assert!(taken.iter().all(|p| !SKIPPED_PKT.contains(p)));
    assert_eq!(&taken[..3], &[0, 1, 2]);
    assert_eq!(taken[10], 0x0B);
    // 251 usable values per lap, in order, every lap.
    assert_eq!(&taken[..251], &taken[251..502]);
}

#[test]
fn out_of_range_fields_are_refused_both_ways() {
    let mut out = [0u8; FRAME_MAX];
    let pulse = Message::SinglePulse {
        channel: 0,
        pw_us: 501,
        current_ma: 0,
    };
    assert_eq!(
        Packet { pkt: 1, msg: pulse }.encode_into(&mut out),
        Err(EncodeError::FieldRange("pulse width"))
    );
    // The same frame built by hand (PW 01 F5) is refused by the decoder.
    let payload = [0x01, cmd::SINGLE_PULSE, 0x00, 0x01, 0xF5, 0x00];
    let f = [
        &[0xF0, 0x81, crc8_bitwise(&payload) ^ 0x55, 0x81, 6 ^ 0x55][..],
        &payload,
        &[0x0F],
    ]
    .concat();
    assert_eq!(
        Packet::decode(&f),
        Err(DecodeError::FieldRange("pulse width"))
    );
    assert_eq!(
        Packet {
            pkt: 1,
            msg: Message::Watchdog
        }
        .encode_into(&mut out[..7]),
        Err(EncodeError::BufferTooSmall)
    );
}

pub(crate) fn arb_message() -> impl Strategy<Value = Message> {
    let pulse =
        (0u8..=2, 0u16..=PW_MAX_US, 0u8..=CURRENT_MAX_MA).prop_map(|(mode, pw_us, current_ma)| {
            ChannelPulse {
                mode,
                pw_us,
                current_ma,
            }
        });
    prop_oneof![
        any::<u8>().prop_map(|version| Message::Init { version }),
        any::<i8>().prop_map(|result| Message::InitAck { result }),
        any::<u8>().prop_map(|cmd| Message::UnknownCommand { cmd }),
        Just(Message::Watchdog),
        Just(Message::GetStimulationMode),
        (any::<i8>(), 0u8..=2)
            .prop_map(|(result, mode)| Message::GetStimulationModeAck { result, mode }),
        (
            0u8..=7,
            any::<u8>(),
            any::<u8>(),
            any::<u8>(),
            0u16..=MAIN_INTERVAL_CODE_MAX,
            0u8..=1
        )
            .prop_map(|(a, b, c, d, e, f)| Message::InitClm(ClmInit {
                low_freq_factor: a,
                active: b,
                active_low_freq: c,
                inter_pulse_code: d,
                main_interval_code: e,
                execution: f,
            })),
        any::<i8>().prop_map(|result| Message::InitClmAck { result }),
        proptest::collection::vec(pulse, 0..=CHANNELS).prop_map(|v| {
            let mut u = ClmUpdate {
                n: v.len() as u8,
                ..ClmUpdate::default()
            };
            u.pulses[..v.len()].copy_from_slice(&v);
            Message::StartClm(u)
        }),
        any::<i8>().prop_map(|result| Message::StartClmAck { result }),
        Just(Message::StopClm),
        any::<i8>().prop_map(|result| Message::StopClmAck { result }),
        (0u8..8, 0u16..=PW_MAX_US, 0u8..=CURRENT_MAX_MA).prop_map(
            |(channel, pw_us, current_ma)| {
                Message::SinglePulse {
                    channel,
                    pw_us,
                    current_ma,
                }
            }
        ),
        any::<i8>().prop_map(|result| Message::SinglePulseAck { result }),
        any::<i8>().prop_map(|code| Message::StimulationError { code }),
    ]
}

proptest! {
    #[test]
    fn decode_of_encode_is_identity(pkt in any::<u8>(), msg in arb_message()) {
        let mut out = [0u8; FRAME_MAX];
        match (Packet { pkt, msg }).encode_into(&mut out) {
            Ok(n) => {
                assert_structure(&out[..n]);
                prop_assert_eq!(Packet::decode(&out[..n]), Ok((Packet { pkt, msg }, n)));
            }
            // Eight pulses full of escaped bytes exceed the DATA limit: refused, never cut.
            Err(e) => prop_assert_eq!(e, EncodeError::TooLong),
        }
    }
}

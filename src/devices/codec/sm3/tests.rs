use super::*;
use crate::devices::codec::crc::tests::crc16_bitwise;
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
    assert_eq!(Packet::decode(&want), Ok((Packet { pkt, msg }, want.len())));
    assert_structure(&want);
}

pub(crate) fn assert_structure(f: &[u8]) {
    assert_eq!(f[0], 0xF0);
    assert_eq!(*f.last().expect("nonempty"), 0x0F);
    let body = &f[9..f.len() - 1];
    assert!(!body.contains(&0xF0) && !body.contains(&0x0F));
    let len = u16::from_be_bytes([f[2] ^ 0x55, f[4] ^ 0x55]);
    assert_eq!(usize::from(len), f.len());
    let crc = u16::from_be_bytes([f[6] ^ 0x55, f[8] ^ 0x55]);
    assert_eq!(crc, crc16_bitwise(body));
}

fn pt(duration_us: u16, ma: i16) -> Point {
    Point {
        duration_us,
        current_half_ma: 2 * ma,
        interp: 0,
    }
}

fn pulse(points: &[Point]) -> Pulse {
    let mut p = Pulse {
        n_points: points.len() as u8,
        ..Pulse::default()
    };
    p.points[..points.len()].copy_from_slice(points);
    p
}

#[test]
fn the_seven_document_examples_pass_both_ways() {
    both_ways(
        0,
        Message::LlInit { hv: 0 },
        "F0 81 55 81 58 81 55 81 55 00 00 00 0F",
    );
    both_ways(
        1,
        Message::LlChannelConfig(LlChannelConfig {
            enable: true,
            channel: 0,
            connector: 0,
            pulse: pulse(&[pt(250, 20), pt(100, 0), pt(250, -20)]),
        }),
        "F0 81 55 81 4E 81 D3 81 AF 04 02 82 81 5A A5 50 00 06 44 B0 00 81 5A A4 10 00 0F",
    );
    both_ways(2, Message::LlStop, "F0 81 55 81 59 81 9C 81 78 08 04 0F");
    both_ways(
        0,
        Message::MlInit {
            stop_all_on_error: 0,
        },
        "F0 81 55 81 58 81 75 81 29 00 1E 00 0F",
    );
    let mut u = MlUpdate {
        enable: 0x03,
        ..MlUpdate::default()
    };
    u.channels[0] = MlChannel {
        ramp: 3,
        period_code: 40,
        double_accuracy: false,
        pulse: pulse(&[pt(200, 20), pt(100, 0), pt(200, -20)]),
    };
    u.channels[1] = MlChannel {
        ramp: 3,
        period_code: 20,
        double_accuracy: false,
        pulse: pulse(&[pt(100, 10), pt(100, 0), pt(100, -10)]),
    };
    both_ways(
        1,
        Message::MlUpdate(u),
        "F0 81 55 81 7E 81 5D 81 42 04 20 03 23 00 50 0C 85 50 00 06 44 \
         B0 00 0C 84 10 00 23 00 28 06 45 00 00 06 44 B0 00 06 44 60 00 0F",
    );
    both_ways(
        2,
        Message::MlGetCurrentData { selection: 2 },
        "F0 81 55 81 58 81 16 81 94 08 24 02 0F",
    );
    both_ways(3, Message::MlStop, "F0 81 55 81 59 81 14 81 18 0C 22 0F");
}

#[test]
fn biphasic_pulses_balance_and_unbalanced_ones_are_refused() {
    let p = Pulse::biphasic(2 * 40, 300, 100);
    assert_eq!(p.n_points, 3);
    assert_eq!(p.net_charge(), 0);
    assert_eq!(Pulse::biphasic(31, 250, 0).n_points, 2);
    let mut u = MlUpdate {
        enable: 1,
        ..MlUpdate::default()
    };
    u.channels[0] = MlChannel {
        ramp: 0,
        period_code: 50,
        double_accuracy: false,
        pulse: pulse(&[pt(200, 20), pt(199, -20)]),
    };
    let mut out = [0u8; FRAME_MAX];
    assert_eq!(
        Packet {
            pkt: 0,
            msg: Message::MlUpdate(u)
        }
        .encode_into(&mut out),
        Err(EncodeError::FieldRange("charge balance"))
    );
}

/// Stuffing in the body and header: 240 µs and 15 mA points, a packet number whose first
/// body byte is `F0` (pkt 60, cmd 0 → `F0`), a CRC or LEN byte that needs no special case.
#[test]
fn stuffed_bodies_keep_the_markers_unique() {
    let mut u = MlUpdate {
        enable: 0x05,
        ..MlUpdate::default()
    };
    for ch in [0, 2] {
        u.channels[ch] = MlChannel {
            ramp: 15,
            period_code: 0x0F << 1,
            double_accuracy: false,
            pulse: Pulse::biphasic(2 * 15, 240, 0x81),
        };
    }
    let mut out = [0u8; FRAME_MAX];
    for pkt in [0, 60, 63] {
        for msg in [Message::MlUpdate(u), Message::LlInit { hv: 0 }] {
            let n = Packet { pkt, msg }.encode_into(&mut out).expect("encodes");
            assert_structure(&out[..n]);
            assert_eq!(Packet::decode(&out[..n]), Ok((Packet { pkt, msg }, n)));
        }
    }
    let n = Packet {
        pkt: 60,
        msg: Message::LlInit { hv: 0 },
    }
    .encode_into(&mut out)
    .expect("encodes");
    assert_eq!(&out[9..11], &[0x81, 0xA5], "F0 body byte stuffed");
    assert_eq!(n, 14);
}

#[test]
fn every_device_reply_round_trips_and_acks_parse_by_prefix() {
    let replies = [
        Message::LlInitAck { result: 0 },
        Message::LlChannelConfigAck {
            result: 10,
            channel: 3,
        },
        Message::LlStopAck { result: 0 },
        Message::MlInitAck { result: 7 },
        Message::MlUpdateAck { result: 2 },
        Message::MlStopAck { result: 0 },
        Message::MlGetCurrentDataAck {
            result: 0,
            selection: 2,
            status: STATUS_RUNNING | 0x2,
        },
        Message::GetStimStatusAck {
            result: 0,
            status: 3,
            hv: 5,
        },
        Message::GeneralError { code: 4 },
        Message::UnknownCmd { code: 11 },
    ];
    let mut out = [0u8; FRAME_MAX];
    for (i, msg) in replies.into_iter().enumerate() {
        let p = Packet { pkt: i as u8, msg };
        let n = p.encode_into(&mut out).expect("encodes");
        assert_structure(&out[..n]);
        assert_eq!(Packet::decode(&out[..n]), Ok((p, n)));
    }
    // An SM4 Ml_get_current_data_ack with a second status byte: the prefix is what counts.
    let body = [0x08, 0x25, 0x00, 0x03, 0x10, 0x01];
    let f = frame_by_hand(&body);
    assert_eq!(
        Packet::decode(&f).map(|(p, _)| p.msg),
        Ok(Message::MlGetCurrentDataAck {
            result: 0,
            selection: 3,
            status: 0x10
        })
    );
}

/// A frame assembled from an unstuffed body without the encoder (body bytes must need no
/// stuffing).
fn frame_by_hand(body: &[u8]) -> Vec<u8> {
    let len = (body.len() + 10) as u16;
    let crc = crc16_bitwise(body);
    let mut f = vec![0xF0];
    for b in [len.to_be_bytes(), crc.to_be_bytes()].concat() {
        f.extend([0x81, b ^ 0x55]);
    }
    f.extend_from_slice(body);
    f.push(0x0F);
    f
}

#[test]
fn the_packet_counter_wraps_at_six_bits() {
    let mut c = PacketCounter::default();
    let v: Vec<u8> = (0..130).map(|_| c.take()).collect();
    assert_eq!(v[63], 63);
    assert_eq!(v[64], 0);
    assert!(v.iter().all(|&p| p <= PKT_MAX));
    let mut out = [0u8; FRAME_MAX];
    assert_eq!(
        Packet {
            pkt: 64,
            msg: Message::MlStop
        }
        .encode_into(&mut out),
        Err(EncodeError::FieldRange("packet number"))
    );
}

fn arb_pulse() -> impl Strategy<Value = Pulse> {
    // Balanced by construction: a biphasic pulse with an optional gap, or pairs of
    // opposite points.
    prop_oneof![
        (
            -POINT_CURRENT_MAX_HALF_MA..=POINT_CURRENT_MAX_HALF_MA,
            0u16..=POINT_DURATION_MAX_US,
            0u16..=POINT_DURATION_MAX_US
        )
            .prop_map(|(c, pw, gap)| Pulse::biphasic(c, pw, gap)),
        proptest::collection::vec(
            (
                -POINT_CURRENT_MAX_HALF_MA..=POINT_CURRENT_MAX_HALF_MA,
                0u16..=POINT_DURATION_MAX_US
            ),
            1..=8
        )
        .prop_map(|v| {
            let mut pts = Vec::new();
            for (c, t) in &v {
                pts.push(Point {
                    duration_us: *t,
                    current_half_ma: *c,
                    interp: 0,
                });
            }
            for (c, t) in &v {
                pts.push(Point {
                    duration_us: *t,
                    current_half_ma: -*c,
                    interp: 0,
                });
            }
            pulse(&pts)
        }),
    ]
}

fn arb_message() -> impl Strategy<Value = Message> {
    let ch = (0u8..=15, 0u16..=PERIOD_CODE_MAX, any::<bool>(), arb_pulse()).prop_map(
        |(ramp, period_code, double_accuracy, pulse)| MlChannel {
            ramp,
            period_code,
            double_accuracy,
            pulse,
        },
    );
    prop_oneof![
        (0u8..=6).prop_map(|hv| Message::LlInit { hv }),
        (any::<bool>(), 0u8..=3, 0u8..=1, arb_pulse()).prop_map(
            |(enable, channel, connector, p)| {
                let pulse = if enable {
                    p
                } else {
                    Pulse {
                        n_points: p.n_points,
                        ..Pulse::default()
                    }
                };
                Message::LlChannelConfig(LlChannelConfig {
                    enable,
                    channel,
                    connector,
                    pulse,
                })
            }
        ),
        (any::<u8>(), proptest::collection::vec(ch, CHANNELS)).prop_map(|(enable, v)| {
            let mut u = MlUpdate {
                enable,
                ..MlUpdate::default()
            };
            for (i, c) in v.into_iter().enumerate() {
                if enable & (1 << i) != 0 {
                    u.channels[i] = c;
                }
            }
            Message::MlUpdate(u)
        }),
        Just(Message::MlStop),
        Just(Message::LlStop),
        Just(Message::GetStimStatus),
        any::<u8>().prop_map(|stop_all_on_error| Message::MlInit { stop_all_on_error }),
        any::<u8>().prop_map(|selection| Message::MlGetCurrentData { selection }),
        any::<u8>().prop_map(|result| Message::MlUpdateAck { result }),
        (any::<u8>(), any::<u8>(), any::<u8>()).prop_map(|(result, selection, status)| {
            Message::MlGetCurrentDataAck {
                result,
                selection,
                status,
            }
        }),
    ]
}

proptest! {
    #[test]
    fn decode_of_encode_is_identity(pkt in 0u8..=PKT_MAX, msg in arb_message()) {
        let mut out = [0u8; FRAME_MAX];
        let n = (Packet { pkt, msg }).encode_into(&mut out).expect("valid messages encode");
        assert_structure(&out[..n]);
        prop_assert_eq!(Packet::decode(&out[..n]), Ok((Packet { pkt, msg }, n)));
    }
}

//! ScienceMode 1: any bytes as a command (the rig's side) and as acks (the driver's side).
#![no_main]
use fesd::devices::codec::sm1;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(cmd) = sm1::Command::decode(data) {
        // Whatever decodes re-encodes to the same bytes.
        let mut out = [0u8; sm1::FRAME_MAX];
        let n = cmd
            .encode_into(&mut out)
            .expect("a decoded command is in range");
        assert_eq!(&out[..n], data);
    }
    let mut m = sm1::AckMatcher::default();
    for &b in data {
        if b & 0x20 != 0 {
            m.sent(sm1::Ack::decode(b).ident);
        }
        let _ = m.on_byte(b);
    }
});

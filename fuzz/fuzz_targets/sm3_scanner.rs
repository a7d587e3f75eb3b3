//! ScienceMode3: any byte stream through the frame scanner; accepted frames re-encode.
#![no_main]
use fesd::devices::codec::{Scanner, sm3};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut s = Scanner::<sm3::Sm3>::default();
    for chunk in data.chunks(11) {
        s.push(chunk);
        while let Some(r) = s.next_frame() {
            if let Ok(p) = r {
                let mut out = [0u8; sm3::FRAME_MAX];
                let n = p
                    .encode_into(&mut out)
                    .expect("a decoded packet is in range");
                assert_eq!(sm3::Packet::decode(&out[..n]).map(|(q, _)| q), Ok(p));
            }
        }
    }
});

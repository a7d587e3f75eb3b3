//! ScienceMode2: any byte stream through the frame scanner; accepted frames re-encode.
#![no_main]
use fesd::devices::codec::{Scanner, sm2};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut s = Scanner::<sm2::Sm2>::default();
    for chunk in data.chunks(7) {
        s.push(chunk);
        while let Some(r) = s.next_frame() {
            if let Ok(p) = r {
                let mut out = [0u8; sm2::FRAME_MAX];
                // ActualValues is parsed but never encoded by fesd.
                if p.msg != sm2::Message::ActualValues {
                    let n = p
                        .encode_into(&mut out)
                        .expect("a decoded packet is in range");
                    assert_eq!(sm2::Packet::decode(&out[..n]), Ok((p, n)));
                }
            }
        }
    }
});

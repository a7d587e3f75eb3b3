//! serial-line: any byte stream through the adapter, idle and stimulating.
#![no_main]
use fesd::config::GonioSignal;
use fesd::devices::SampleBuf;
use fesd::devices::serial_line::{LineSettings, SerialLineAdapter};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let settings = LineSettings {
        signal: GonioSignal::Adc0,
        adc_bits: 10,
        adc_vref_v: 5.0,
        sample_rate_hz: if data.first().is_some_and(|b| b & 1 == 1) {
            Some(100.0)
        } else {
            None
        },
    };
    let mut a = SerialLineAdapter::new(settings, 0);
    let mut out = SampleBuf::default();
    for (i, chunk) in data.chunks(13).enumerate() {
        out.clear();
        if a.feed(chunk, 4_000_000_000 + i as u64, i % 2 == 0, &mut out)
            .is_err()
        {
            a = SerialLineAdapter::new(settings, 0);
        }
    }
});

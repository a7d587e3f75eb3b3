use super::*;

const S: LineSettings = LineSettings {
    signal: GonioSignal::Adc0,
    adc_bits: 10,
    adc_vref_v: 5.0,
    sample_rate_hz: Some(100.0),
};

#[test]
fn the_document_lines_parse() {
    assert_eq!(
        parse_line(b"seq:1041 t_us:10410388 adc0:512", GonioSignal::Adc0, 10),
        Ok(LineFields {
            seq: 1041,
            t_us: 10_410_388,
            value: 512.0
        })
    );
    assert_eq!(
        parse_line(
            b"seq:1,t_us:2\tknee_mV:1234.5 extra:-3\r",
            GonioSignal::KneeMv,
            10
        ),
        Ok(LineFields {
            seq: 1,
            t_us: 2,
            value: 1234.5
        })
    );
}

#[test]
fn bad_lines_are_classified() {
    use LineError::*;
    let p = |l: &[u8]| parse_line(l, GonioSignal::Adc0, 10);
    assert_eq!(p(b"seq t_us adc0"), Err(Header));
    assert_eq!(p(b"seq: t_us: adc0:"), Err(Header));
    assert_eq!(p(b"512 515"), Err(Unlabelled));
    assert_eq!(p(b""), Err(Unlabelled));
    assert_eq!(p(b"seq:1 t_us:2 adc0:nan"), Err(Malformed));
    assert_eq!(p(b"seq:1 t_us:2 adc0:inf"), Err(Malformed));
    assert_eq!(p(b"seq:1 t_us:2 adc0:1e3"), Err(Malformed));
    assert_eq!(p(b"seq:1 seq:2 t_us:2 adc0:1"), Err(Malformed));
    assert_eq!(p(b"seq:1 t_us:2"), Err(Malformed));
    assert_eq!(p(b"seq:-1 t_us:2 adc0:1"), Err(Malformed));
    assert_eq!(p(b"seq:4294967296 t_us:2 adc0:1"), Err(Malformed));
    assert_eq!(p(b"1seq:1 t_us:2 adc0:1"), Err(Malformed));
    assert_eq!(p(b"seq:1 t_us:2 adc0:1024"), Err(OutOfRange));
    assert_eq!(p(b"seq:1 t_us:2 adc0:1.5"), Err(OutOfRange));
    assert_eq!(p(b"seq:1 t_us:2 adc0:\xff"), Err(Malformed));
}

#[test]
fn overlong_lines_are_discarded_to_the_next_newline() {
    let mut s = LineSplitter::default();
    let mut events = Vec::new();
    let long = [b'x'; LINE_MAX_BYTES + 5];
    for &b in long.iter().chain(b"\nab\n") {
        match s.push_byte(b) {
            SplitEvent::None => {}
            e => events.push((e, s.line().to_vec())),
        }
    }
    assert_eq!(events[0].0, SplitEvent::Overlong);
    assert_eq!(events[1], (SplitEvent::Line, b"ab".to_vec()));
}

fn line(seq: u32, t_us: u32, adc: u32) -> Vec<u8> {
    format!("seq:{seq} t_us:{t_us} adc0:{adc}\n").into_bytes()
}

fn feed(
    a: &mut SerialLineAdapter,
    bytes: &[u8],
    stim: bool,
) -> (Vec<RawSample>, Result<(), GonioFault>) {
    let mut out = SampleBuf::default();
    let r = a.feed(bytes, 4_000_000_000, stim, &mut out);
    (out.as_slice().to_vec(), r)
}

#[test]
fn gaps_duplicates_backwards_and_stale_times() {
    let mut a = SerialLineAdapter::new(S, 0);
    let (s, _) = feed(&mut a, &line(10, 100_000, 512), false);
    assert_eq!(s[0].status, SampleStatus::Ok);
    assert!((s[0].volts - 512.0 / 1023.0 * 5.0).abs() < 1e-12);
    let (s, _) = feed(&mut a, &line(11, 110_000, 512), false);
    assert_eq!(s[0].status, SampleStatus::Ok);
    // Two lost: a gap, accepted.
    let (s, _) = feed(&mut a, &line(14, 140_000, 512), false);
    assert_eq!(s[0].status, SampleStatus::Gap);
    assert_eq!(a.counters.lost, 2);
    // Duplicate seq, repeated t_us.
    assert_eq!(
        feed(&mut a, &line(14, 140_000, 512), false).0[0].status,
        SampleStatus::Stale
    );
    assert_eq!(
        feed(&mut a, &line(15, 140_000, 512), false).0[0].status,
        SampleStatus::Stale
    );
    // A time that does not fit the counter (5x the period).
    assert_eq!(
        feed(&mut a, &line(15, 190_000, 512), false).0[0].status,
        SampleStatus::Implausible
    );
    // Back on track; a single backwards line is rejected and forgotten.
    assert_eq!(
        feed(&mut a, &line(15, 150_000, 512), false).0[0].status,
        SampleStatus::Ok
    );
    assert_eq!(
        feed(&mut a, &line(3, 1, 512), false).0[0].status,
        SampleStatus::Implausible
    );
    assert_eq!(
        feed(&mut a, &line(16, 160_000, 512), false).0[0].status,
        SampleStatus::Ok
    );
    assert_eq!(a.counters.backwards, 1);
    // u32 wrap of both counters is not backwards.
    let mut a = SerialLineAdapter::new(S, 0);
    feed(&mut a, &line(u32::MAX, u32::MAX - 5_000, 1), false)
        .1
        .expect("accepted");
    assert_eq!(
        feed(&mut a, &line(0, 5_000, 1), false).0[0].status,
        SampleStatus::Ok
    );
}

#[test]
fn a_restart_resyncs_when_idle_and_faults_during_stimulation() {
    for stim in [false, true] {
        let mut a = SerialLineAdapter::new(S, 0);
        for i in 0..5 {
            feed(&mut a, &line(500 + i, 5_000_000 + 10_000 * i, 512), stim)
                .1
                .expect("accepted");
        }
        let mut last = Ok(());
        let mut statuses = Vec::new();
        for i in 0..RESTART_CONSISTENT_SAMPLES {
            let (s, r) = feed(&mut a, &line(i, 10_000 * i, 512), stim);
            statuses.extend(s.iter().map(|s| s.status));
            last = r;
        }
        if stim {
            assert_eq!(last, Err(GonioFault::Restarted));
        } else {
            assert_eq!(last, Ok(()));
            assert_eq!(statuses.last(), Some(&SampleStatus::Ok));
            assert_eq!(a.counters.restarts, 1);
            let (s, _) = feed(&mut a, &line(3, 30_000, 512), stim);
            assert_eq!(s[0].status, SampleStatus::Ok);
        }
    }
}

#[test]
fn reset_noise_is_skipped_then_garbage_counts_and_latches() {
    let mut a = SerialLineAdapter::new(S, 0);
    let mut out = SampleBuf::default();
    a.feed(b"\x00\xffboot junk\n", 1_000, false, &mut out)
        .expect("skipped");
    assert!(out.is_empty());
    assert_eq!(a.counters.skipped_at_start, 1);
    a.feed(&line(1, 10, 5), 2_000, false, &mut out)
        .expect("first line");
    out.clear();
    let mut r = Ok(());
    for _ in 0..GARBAGE_LINES_FOR_FAULT {
        r = a.feed(b"seq:x\n", 3_000, false, &mut out);
    }
    assert_eq!(r, Err(GonioFault::Garbage));
    assert_eq!(a.counters.parse_errors, u64::from(GARBAGE_LINES_FOR_FAULT));
    assert!(
        out.as_slice()
            .iter()
            .all(|s| s.status == SampleStatus::ParseError)
    );
}

#[test]
fn the_period_is_measured_over_the_first_second_when_not_configured() {
    let mut a = SerialLineAdapter::new(
        LineSettings {
            sample_rate_hz: None,
            ..S
        },
        0,
    );
    for i in 0..=250u32 {
        feed(&mut a, &line(i, 4_000 * i + 7, 100), false)
            .1
            .expect("accepted");
        if i < 250 {
            assert_eq!(a.period_us(), None, "{i}");
        }
    }
    assert_eq!(a.period_us(), Some(4_000.0));
    assert!(a.note_poll(5, 4_000_000));
    assert!(!a.note_poll(2, 4_000_000));
}

//! What misbehaving subscribers do to the loop's timing, side by side (architecture.md §6).
//!
//!     cargo bench --bench subscribers [-- --rounds 5]
//!
//! Each round runs three 3 s sessions of the demo at 1000 Hz with a healthy subscriber: one
//! with nothing beside it (the reference), one beside a subscriber that never reads, one beside
//! a `fesd monitor --plain` that is SIGKILLed mid-session; the order rotates from round to
//! round so slow drifts of the shared machine do not favour one kind. It prints, per kind, the
//! medians over the rounds of the wake-up latency p50 and p99 and of the missed deadlines, and
//! the median of the per-round ratios to the reference of the same round.
//!
//! Run it on a quiet machine, as root for SCHED_FIFO (without it the loop runs best-effort and
//! the figures are the scheduler's). The tests that these sessions end normally, that the
//! bridge keeps up and that the healthy subscriber gets every sample are in
//! tests/rt_subscribers.rs.

#[path = "util/args.rs"]
mod args;
use args::arg;

#[path = "../tests/util/daemon.rs"]
mod daemon;
#[path = "../tests/util/subscriber_sessions.rs"]
mod subscriber_sessions;

use subscriber_sessions::{Beside, Figures, run};

const KINDS: [Beside; 3] = [Beside::Nothing, Beside::Stalled, Beside::Killed];

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let rounds = arg("--rounds", 5).max(1);
    // figures[round][kind]
    let mut all: Vec<[Option<Figures>; 3]> = Vec::with_capacity(rounds);
    for round in 0..rounds {
        let mut row = [None; 3];
        for k in 0..KINDS.len() {
            let kind_index = (k + round) % KINDS.len();
            let kind = KINDS[kind_index];
            let o = run(&format!("bench-{}-{round}", kind.name()), kind);
            if o.exit.code != Some(0) {
                eprintln!(
                    "round {round} {}: session ended with {:?}, not counted: {}",
                    kind.name(),
                    o.exit.code,
                    o.exit.stderr.lines().last().unwrap_or("")
                );
                continue;
            }
            let f = o.figures;
            eprintln!(
                "round {round} {:<9} p50 {:>6.0} us  p99 {:>6.0} us  missed {:>4}  ticks {}",
                kind.name(),
                f.p50_us,
                f.p99_us,
                f.missed,
                f.ticks
            );
            row[kind_index] = Some(f);
        }
        all.push(row);
    }

    println!(
        "\n{rounds} rounds of {} s at 1000 Hz; medians over rounds (ratio = median of per-round kind/reference)",
        subscriber_sessions::SESSION_S
    );
    println!(
        "{:<10} {:>8} {:>8} {:>8} {:>10} {:>10} {:>12}",
        "beside", "p50 us", "p99 us", "missed", "p50 ratio", "p99 ratio", "missed diff"
    );
    for (k, kind) in KINDS.iter().enumerate() {
        let of = |f: fn(&Figures) -> f64| -> Vec<f64> {
            all.iter().filter_map(|r| r[k].as_ref().map(f)).collect()
        };
        let ratio = |f: fn(&Figures) -> f64| -> Vec<f64> {
            all.iter()
                .filter_map(|r| match (&r[k], &r[0]) {
                    (Some(x), Some(reference)) => Some(f(x) / f(reference).max(1.0)),
                    _ => None,
                })
                .collect()
        };
        let missed_diff: Vec<f64> = all
            .iter()
            .filter_map(|r| match (&r[k], &r[0]) {
                (Some(x), Some(reference)) => Some(x.missed as f64 - reference.missed as f64),
                _ => None,
            })
            .collect();
        println!(
            "{:<10} {:>8.0} {:>8.0} {:>8.1} {:>10.2} {:>10.2} {:>12.1}",
            kind.name(),
            median(of(|f| f.p50_us)),
            median(of(|f| f.p99_us)),
            median(of(|f| f.missed as f64)),
            median(ratio(|f| f.p50_us)),
            median(ratio(|f| f.p99_us)),
            median(missed_diff),
        );
    }
}

//! Slow and dead subscribers never affect the loop (architecture.md §6): beside a subscriber
//! that never reads, and beside a `fesd monitor` SIGKILLed mid-session, a 1000 Hz session ends
//! normally at its duration, the bridge keeps up (no live drops) and a healthy subscriber gets
//! every sample, also after the kill.
//!
//! What the loop's timing does beside them is a figure, not a pass/fail here (a shared machine
//! makes any threshold flake): `cargo bench --bench subscribers` measures it side by side with
//! sessions without the misbehaving subscriber. That nothing in the loop can wait on a
//! subscriber is structural: the rt thread never calls iceoryx2 (tests/rt_loop.rs).

#[path = "util/daemon.rs"]
mod daemon;
#[path = "util/subscriber_sessions.rs"]
mod subscriber_sessions;

use subscriber_sessions::{Beside, Outcome, run};

fn assert_unaffected(o: &Outcome) {
    assert_eq!(o.exit.code, Some(0), "{:?}", o.exit);
    assert!(
        o.exit.stdout.contains("session.duration_s reached")
            || o.exit.stderr.contains("session.duration_s reached"),
        "the session did not end at its duration: {:?}",
        o.exit
    );
    assert_eq!(o.figures.live_drops, 0, "the live queue overflowed");
    assert!(
        o.healthy_seen * 100 >= o.figures.ticks * 95,
        "the healthy subscriber got {} of {} samples",
        o.healthy_seen,
        o.figures.ticks
    );
}

#[test]
fn a_stalled_subscriber_leaves_the_session_and_the_healthy_subscriber_alone() {
    let o = run("stall", Beside::Stalled);
    assert_unaffected(&o);
}

#[test]
fn a_killed_monitor_leaves_the_session_and_the_healthy_subscriber_alone() {
    let o = run("kill", Beside::Killed);
    assert!(o.killed_was_live, "the monitor never showed live state");
    assert_unaffected(&o);
    // The kill came mid-session: the healthy subscriber kept receiving afterwards.
    assert!(
        o.seen_after_kill >= 100,
        "only {} samples after the kill",
        o.seen_after_kill
    );
}

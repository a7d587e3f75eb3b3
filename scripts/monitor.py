#!/usr/bin/env python3
"""fesd's live state from Python: a line per interval (or a live plot) of a running session.

Reads fesd/<instance>/state with the `iceoryx2` package from PyPI and the ctypes mirrors of
scripts/fesd_live.py (the same struct the Rust side publishes, checked against it by tests).
Like `fesd monitor --plain`, it outlives the daemon: when samples stop it says it waits for
fesd/<instance>/state, lets go of the old subscription, and picks up a restarted daemon (a new
session_start_unix_ns) as a new session.

Usage:
  monitor.py [--service NAME] [--interval S] [--count N] [--duration S] [--timeout S]
             [--json] [--until-end] [--plot [--window S]]
  monitor.py [--service NAME] --stop | --emergency [--timeout S]

  --count N      exit after N status lines      --duration S   exit after S seconds
  --timeout S    exit 1 if no sample arrives within S seconds of starting (default 10; 0 = wait)
  --until-end    exit 0 after the session's final sample
  --json         one JSON object per interval: the newest sample plus "link", "received"
                 (samples in the interval) and "monitor_missed" (tick gaps)
  --plot         also plot knee angle and reference (needs matplotlib; without it, lines only)
  --stop         send STOP (ramp down, then stop); --emergency: EMERGENCY_STOP (zero at once)

Exit codes: 0 ok (or the command was accepted); 1 no publisher within --timeout, or the
command was not accepted; 2 usage.
Angles: knee flexion in degrees, 0 = full extension, about 90 = hanging, positive = flexion.
"""

import argparse
import json
import math
import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fesd_live as live  # noqa: E402  (the ctypes mirrors live next to this script)

# The same timing rules as the Rust monitor (src/monitor/view.rs, src/monitor/source.rs).
STALE_AFTER_S = 1.0  # >= 10 missing ticks at the slowest loop rate (10 Hz)
RELEASE_AFTER_S = 2.0  # let go of a quiet subscription so a new daemon is not blocked
RETRY_EVERY_S = 0.5  # between attempts to open the service
POLL_S = 0.05  # drain often enough that a 1000 Hz session never fills the 1024-sample buffer


def _num(v, decimals):
    return f"{v:.{decimals}f}" if isinstance(v, float) and math.isfinite(v) else "-"


class StateFollower:
    """A subscriber to fesd/<instance>/state that is reopened whenever there is none."""

    def __init__(self, instance: str):
        self.iox2 = live._iox2()
        self.node = live._node(self.iox2)
        self.instance = instance
        self.name = self.iox2.ServiceName.new(f"fesd/{instance}/state")
        self.service = None
        self.sub = None
        self.opened_at = 0.0
        self.next_attempt = 0.0
        self.why = "not subscribed yet"

    def _open(self, now):
        self.next_attempt = now + RETRY_EVERY_S
        try:
            svc = self.node.service_builder(self.name).publish_subscribe(live.StateSample).open()
        except Exception as e:  # iceoryx2 raises its own error types; the name is the reason
            reason = str(e)
            if reason == "DoesNotExist":
                self.why = "no fesd session publishes it"
            elif reason == "IncompatibleTypes":
                self.why = (
                    f"the session publishes another payload than {live.StateSample.type_name()}; "
                    "use the scripts of the running fesd version"
                )
            else:
                self.why = f"cannot open it yet ({reason})"
            return
        try:
            self.sub = svc.subscriber_builder().buffer_size(1024).create()
        except Exception as e:
            self.why = f"cannot subscribe ({e})"
            return
        self.service = svc
        self.opened_at = now
        self.why = ""

    def release(self, now):
        self.sub = None
        self.service = None
        self.next_attempt = now + RETRY_EVERY_S

    def poll(self, now):
        """Every sample that has arrived, oldest first (copies)."""
        if self.sub is None and now >= self.next_attempt:
            self._open(now)
        out = []
        if self.sub is None:
            return out
        try:
            while True:
                sample = self.sub.receive()
                if sample is None:
                    break
                out.append(live.copy_sample(sample))
        except Exception as e:
            self.release(now)
            self.why = f"receiving failed ({e}); subscribing again"
            return out
        if not out and self.service.dynamic_config.number_of_publishers == 0:
            self.release(now)
            self.why = "the session's publisher has gone"
        return out


class View:
    """What the monitor knows: the newest sample, its session, liveness, gaps."""

    def __init__(self, instance, keep_plot=False):
        self.instance = instance
        self.keep_plot = keep_plot
        self.latest = None
        self.start_ns = None
        self.last_at = None
        self.ended = False
        self.missed = 0
        self.received = 0
        self.t = []  # plot buffer: (t_s, angle, reference)

    def ingest(self, s, now):
        """'new', 'next', 'dup' or 'layout'."""
        if s.layout_version != live.STATE_LAYOUT_VERSION:
            return "layout"
        verdict = "next"
        if self.latest is not None and s.session_start_unix_ns == self.start_ns:
            if s.tick <= self.latest.tick:
                return "dup"
            self.missed += s.tick - self.latest.tick - 1
        else:
            self.start_ns = s.session_start_unix_ns
            self.ended = False
            self.missed = 0
            self.t = []
            verdict = "new"
        self.latest = s
        self.last_at = now
        self.ended = self.ended or bool(s.final_sample)
        self.received += 1
        if self.keep_plot:
            self.t.append((s.t_ns * 1e-9, s.knee_angle_deg, s.reference_deg))
        return verdict

    def link(self, now):
        if self.latest is None:
            return "waiting"
        if self.ended:
            return "ended"
        return "stale" if now - self.last_at > STALE_AFTER_S else "live"

    def release_due(self, opened_at, now):
        if self.ended and self.last_at is not None and self.last_at >= opened_at:
            return True
        since = opened_at if self.last_at is None else max(self.last_at, opened_at)
        return now - since >= RELEASE_AFTER_S


def link_text(view, follower, now):
    service = f"fesd/{view.instance}/state"
    why = f" ({follower.why})" if follower.why else ""
    link = view.link(now)
    if link == "waiting":
        return f"waiting for {service}{why}"
    if link == "stale":
        return f"stale: no sample for {now - view.last_at:.1f} s; waiting for {service}{why}"
    if link == "ended":
        state = live.supervisor_state_name(view.latest.supervisor_state)
        return f"session ended ({state}); waiting for {service}"
    return "live"


def sample_fields(s, missed):
    slots = max(1, min(4, s.channels))
    pw = ", ".join(f"{_num(s.pw_us[c], 0)}/{_num(s.pw_cmd_us[c], 0)}" for c in range(slots))
    faults = live.fault_names(s.fault_flags)
    cycle = (
        f"cycle {s.cycle}: ext {_num(s.cycle_max_extension_deg, 1)} deg "
        f"err {_num(s.cycle_error_deg, 1)} deg"
        if s.cycle
        else "cycle -"
    )
    return " | ".join(
        [
            f"t {s.t_ns * 1e-9:.2f} s",
            f"tick {s.tick}",
            f"{s.rate_hz} Hz",
            f"knee {_num(s.knee_angle_deg, 1)} deg",
            f"vel {_num(s.knee_velocity_dps, 0)} deg/s",
            f"ref {_num(s.reference_deg, 1)} deg",
            f"pw {pw} us",
            f"phase {live.controller_phase_name(s.controller_phase)}",
            cycle,
            f"supervisor {live.supervisor_state_name(s.supervisor_state)}",
            ("FAULT: " + "; ".join(faults)) if faults else "no fault",
            f"latency {_num(s.wake_latency_us, 0)}/{_num(s.latency_p99_us, 0)}/"
            f"{_num(s.latency_max_us, 0)} us",
            f"overruns {s.overruns}",
            f"missed deadlines {s.missed_deadlines}",
            f"dropped {s.dropped_records} rec, {s.live_drops} live",
            f"monitor missed {missed}",
        ]
    )


class Plot:
    """Knee angle and reference over the last `window_s` seconds, redrawn each interval."""

    def __init__(self, window_s):
        import matplotlib.pyplot as plt  # optional; the caller handles ImportError

        self.plt = plt
        self.window_s = window_s
        plt.ion()
        self.fig, self.ax = plt.subplots()
        (self.angle,) = self.ax.plot([], [], label="knee angle")
        (self.ref,) = self.ax.plot([], [], "--", label="reference / target")
        self.ax.set_xlabel("time since session start [s]")
        self.ax.set_ylabel("knee flexion [deg] (0 = extended)")
        self.ax.legend(loc="upper right")

    def update(self, view, title):
        pts = [p for p in view.t if p[0] >= (view.t[-1][0] - self.window_s)] if view.t else []
        view.t = pts  # keep only the window
        t = [p[0] for p in pts]
        self.angle.set_data(t, [p[1] for p in pts])
        self.ref.set_data(t, [p[2] for p in pts])
        if t:
            self.ax.set_xlim(max(0.0, t[-1] - self.window_s), max(self.window_s, t[-1]))
            ys = [v for p in pts for v in p[1:] if math.isfinite(v)]
            if ys:
                self.ax.set_ylim(min(ys) - 5.0, max(ys) + 5.0)
        self.ax.set_title(title)
        self.fig.canvas.draw_idle()
        self.plt.pause(0.001)


def send(instance, emergency, timeout_s):
    code = live.COMMAND_EMERGENCY_STOP if emergency else live.COMMAND_STOP
    what = "EMERGENCY_STOP" if emergency else "STOP"
    try:
        r = live.send_command(instance, code, timeout_s)
    except SystemExit as e:  # fesd_live reports "not running" / "no answer" this way
        print(e, file=sys.stderr)
        return 1
    if r.status == live.REPLY_ACCEPTED:
        print(f"fesd/{instance}: {what} accepted after tick {r.tick}")
        return 0
    why = "the session has already ended" if r.status == live.REPLY_SESSION_ENDED else f"status {r.status}"
    print(f"fesd/{instance}: {what} not accepted ({why})", file=sys.stderr)
    return 1


def positive(text):
    v = float(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{text}: give a number > 0")
    return v


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--service", default="default", help="instance (telemetry.instance)")
    ap.add_argument("--interval", type=positive, default=1.0, help="seconds between lines")
    ap.add_argument("--count", type=int, default=0, help="exit after N lines (0: no limit)")
    ap.add_argument("--duration", type=positive, default=None, help="exit after S seconds")
    ap.add_argument("--timeout", type=float, default=10.0, help="first sample within S s, else exit 1")
    ap.add_argument("--json", action="store_true", help="one JSON object per line")
    ap.add_argument("--until-end", action="store_true", help="exit after the final sample")
    ap.add_argument("--plot", action="store_true", help="live plot (needs matplotlib)")
    ap.add_argument("--window", type=positive, default=10.0, help="plot window [s]")
    cmd = ap.add_mutually_exclusive_group()
    cmd.add_argument("--stop", action="store_true", help="send STOP and exit")
    cmd.add_argument("--emergency", action="store_true", help="send EMERGENCY_STOP and exit")
    a = ap.parse_args()
    if a.count < 0 or a.timeout < 0:
        ap.error("--count and --timeout must be >= 0")
    instance = a.service.removeprefix("fesd/").removesuffix("/state").strip("/")
    if not instance:
        ap.error("--service needs an instance name, e.g. --service default")

    if a.stop or a.emergency:
        return send(instance, a.emergency, a.timeout if a.timeout > 0 else 2.0)

    plot = None
    if a.plot:
        try:
            plot = Plot(a.window)
        except ImportError:
            print("monitor.py: --plot needs matplotlib (pip install matplotlib); printing lines only",
                  file=sys.stderr)

    quit_now = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: quit_now.append(True))

    follower = StateFollower(instance)
    view = View(instance, keep_plot=plot is not None)
    start = time.monotonic()
    next_line = start + a.interval
    lines = 0
    while not quit_now:
        now = time.monotonic()
        for s in follower.poll(now):
            verdict = view.ingest(s, now)
            if verdict == "layout":
                follower.release(now)
                follower.why = (
                    f"the session publishes state layout version {s.layout_version}, "
                    f"this script reads {live.STATE_LAYOUT_VERSION}"
                )
                break
            if verdict == "new" and not a.json:
                print(
                    f"fesd/{instance}: session started, session_start_unix_ns "
                    f"{s.session_start_unix_ns}, {s.rate_hz} Hz, {s.channels} channel(s)",
                    flush=True,
                )
            if verdict in ("new", "next") and s.final_sample and not a.json:
                print(
                    f"fesd/{instance}: session ended "
                    f"({live.supervisor_state_name(s.supervisor_state)}) at tick {s.tick}",
                    flush=True,
                )
        if follower.sub is not None and view.release_due(follower.opened_at, now):
            follower.release(now)
        if view.latest is None and a.timeout > 0 and now - start > a.timeout:
            print(
                f"monitor.py: no sample on fesd/{instance}/state within {a.timeout} s "
                f"({follower.why or 'subscribed, nothing published'})",
                file=sys.stderr,
            )
            return 1
        if now >= next_line:
            link = view.link(now)
            if a.json:
                obj = {"link": link, "received": view.received, "monitor_missed": view.missed}
                if view.latest is not None:
                    obj.update(view.latest.as_dict())
                print(json.dumps(obj), flush=True)
            else:
                head = f"fesd/{instance} {link_text(view, follower, now)}"
                if view.latest is not None and link != "waiting":
                    sep = " | " if link == "live" else " | last: "
                    head += sep + sample_fields(view.latest, view.missed)
                print(head, flush=True)
            if plot is not None:
                plot.update(view, f"fesd/{instance}: {link_text(view, follower, now)}")
            view.received = 0
            lines += 1
            while next_line <= now:
                next_line += a.interval
        if a.count and lines >= a.count:
            return 0
        if a.duration is not None and now - start >= a.duration:
            return 0
        if a.until_end and view.ended:
            return 0
        time.sleep(max(0.0, min(POLL_S, next_line - time.monotonic())))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BrokenPipeError:  # e.g. `monitor.py | head`
        sys.exit(0)

#!/usr/bin/env python3
"""fesd's live interface from Python: ctypes mirrors of the iceoryx2 payloads and a small CLI.

The structs below must match src/telemetry/live.rs field for field (same order, same types);
the iceoryx2 type names carry the layout version, so a mismatched version fails to open the
service instead of misreading it. tests/rt_python_live.rs checks sizes and offsets against Rust.

Services (architecture.md §6), <instance> = telemetry.instance (NAME of fesd@NAME):
  fesd/<instance>/state    publish-subscribe, StateSample, one per tick, history 1
  fesd/<instance>/events   event ids (EVENT_*)
  fesd/<instance>/command  request-response, CommandRequest -> CommandReply

Usage:
  fesd_live.py state [--service NAME] [--count N] [--timeout S] [--json]
  fesd_live.py stop  [--service NAME] [--emergency] [--timeout S]
  fesd_live.py layout            # sizes and offsets as JSON (for the layout test)
  fesd_live.py names             # fault, state and phase names as JSON (for the names test)

Needs the `iceoryx2` package from PyPI (scripts/requirements-test.txt pins it).
Angles: knee flexion in degrees, 0 = full extension, about 90 = hanging, positive = flexion.
"""

import argparse
import ctypes
import json
import math
import os
import sys
import time

STATE_LAYOUT_VERSION = 1

COMMAND_STOP = 1
COMMAND_EMERGENCY_STOP = 2

REPLY_ACCEPTED = 0
REPLY_REFUSED_UNKNOWN = 1
REPLY_SESSION_ENDED = 2

EVENT_SESSION_START = 1
EVENT_STATE_CHANGED = 2
EVENT_FAULT = 3
EVENT_CYCLE = 4
EVENT_COMMAND_ACCEPTED = 5
EVENT_COMMAND_REFUSED = 6
EVENT_DROPS = 7
EVENT_SESSION_END = 8

SUPERVISOR_STATES = ["running", "ramping-down", "stopped", "faulted", "emergency-stopped"]
CONTROLLER_PHASES = ["idle", "flexion", "extension", "tracking", "pattern", "done"]

# Latched fault bits (FaultFlags in src/safety/flags.rs), named as fesd::safety::fault_message
# names them; tests/monitor_python.rs checks this table against Rust.
FAULT_NAMES = {
    1 << 0: "sensor stale (no valid sample within safety.sensor_timeout_ms)",
    1 << 1: "sensor fault (rail, implausible angle or spikes)",
    1 << 2: "knee outside [safety.angle_min_deg, safety.angle_max_deg] while stimulating",
    1 << 3: "continuous stimulation longer than safety.max_burst_s",
    1 << 4: "stimulator error or not answering",
    1 << 5: "loop stalled (no tick completed within rt.stall_fault_ms)",
    1 << 6: "rt heartbeat stalled",
    1 << 7: "recording could not be written",
    1 << 8: "deadman (no fresh sample or no device answer for safety.deadman_ms)",
    1 << 9: "emergency stop",
    1 << 10: "controller output not a number (NaN or infinite pulse width)",
    1 << 11: "goniometer adapter failed (port gone, garbage or restart)",
}


def fault_names(flags: int) -> list:
    """Each latched fault of `flags` in words, in bit order (unknown bits by number)."""
    return [
        FAULT_NAMES.get(1 << bit, f"unknown fault bit {bit}")
        for bit in range(32)
        if flags & (1 << bit)
    ]


def supervisor_state_name(v: int) -> str:
    return SUPERVISOR_STATES[v] if v < len(SUPERVISOR_STATES) else f"unknown state {v}"


def controller_phase_name(v: int) -> str:
    return CONTROLLER_PHASES[v] if v < len(CONTROLLER_PHASES) else f"unknown phase {v}"


class StateSample(ctypes.Structure):
    """fesd::StateSample::v1 (src/telemetry/live.rs)."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("t_ns", ctypes.c_uint64),
        ("session_start_unix_ns", ctypes.c_uint64),
        ("knee_angle_deg", ctypes.c_double),
        ("knee_velocity_dps", ctypes.c_double),
        ("raw_angle_deg", ctypes.c_double),
        ("reference_deg", ctypes.c_double),
        ("active_moment_nm", ctypes.c_double),
        ("true_angle_deg", ctypes.c_double),
        ("cycle_max_flexion_deg", ctypes.c_double),
        ("cycle_max_extension_deg", ctypes.c_double),
        ("cycle_error_deg", ctypes.c_double),
        ("cycle_burst_s", ctypes.c_double),
        ("pw_us", ctypes.c_float * 4),
        ("pw_cmd_us", ctypes.c_float * 4),
        ("current_ma", ctypes.c_float * 4),
        ("frequency_hz", ctypes.c_float),
        ("wake_latency_us", ctypes.c_float),
        ("exec_us", ctypes.c_float),
        ("latency_p99_us", ctypes.c_float),
        ("latency_max_us", ctypes.c_float),
        ("sensor_age_ms", ctypes.c_float),
        ("fault_flags", ctypes.c_uint32),
        ("safety_events", ctypes.c_uint32),
        ("controller_flags", ctypes.c_uint32),
        ("overruns", ctypes.c_uint32),
        ("missed_deadlines", ctypes.c_uint32),
        ("dropped_records", ctypes.c_uint32),
        ("live_drops", ctypes.c_uint32),
        ("cycle", ctypes.c_uint32),
        ("rate_hz", ctypes.c_uint32),
        ("layout_version", ctypes.c_uint32),
        ("controller_phase", ctypes.c_uint8),
        ("supervisor_state", ctypes.c_uint8),
        ("operator", ctypes.c_uint8),
        ("channels", ctypes.c_uint8),
        ("final_sample", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 3),
    ]

    @staticmethod
    def type_name() -> str:
        return "fesd::StateSample::v1"

    def as_dict(self) -> dict:
        out = {}
        for name, _ in self._fields_:
            if name.startswith("_"):
                continue
            v = getattr(self, name)
            if isinstance(v, ctypes.Array):
                v = list(v)
            if isinstance(v, float) and not math.isfinite(v):
                v = None  # JSON has no NaN/inf
            out[name] = v
        return out


class CommandRequest(ctypes.Structure):
    """fesd::CommandRequest::v1."""

    _fields_ = [("code", ctypes.c_uint32), ("sender_pid", ctypes.c_uint32)]

    @staticmethod
    def type_name() -> str:
        return "fesd::CommandRequest::v1"


class CommandReply(ctypes.Structure):
    """fesd::CommandReply::v1."""

    _fields_ = [("code", ctypes.c_uint32), ("status", ctypes.c_uint32), ("tick", ctypes.c_uint64)]

    @staticmethod
    def type_name() -> str:
        return "fesd::CommandReply::v1"


def _iox2():
    import iceoryx2 as iox2  # imported here so `layout` works without the package

    iox2.set_log_level(iox2.LogLevel.Fatal)
    return iox2


def _node(iox2):
    return (
        iox2.NodeBuilder.new()
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )


def open_state(instance: str, timeout_s: float, buffer_size: int = 1024):
    """A subscriber to fesd/<instance>/state, waiting up to timeout_s for the daemon."""
    iox2 = _iox2()
    node = _node(iox2)
    name = iox2.ServiceName.new(f"fesd/{instance}/state")
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            service = node.service_builder(name).publish_subscribe(StateSample).open()
            break
        except Exception as e:  # the daemon has not created it yet
            if time.monotonic() >= deadline:
                raise SystemExit(f"fesd_live: no state service fesd/{instance}/state ({e})")
            time.sleep(0.02)
    sub = service.subscriber_builder().buffer_size(buffer_size).create()
    return node, service, sub


def send_command(instance: str, code: int, timeout_s: float) -> CommandReply:
    """Send a command to fesd/<instance>/command and wait for the reply."""
    iox2 = _iox2()
    node = _node(iox2)
    name = iox2.ServiceName.new(f"fesd/{instance}/command")
    try:
        service = node.service_builder(name).request_response(CommandRequest, CommandReply).open()
    except Exception as e:
        raise SystemExit(f"fesd_live: no fesd session is running as fesd/{instance}/command ({e})")
    client = service.client_builder().create()
    pending = client.send_copy(CommandRequest(code=code, sender_pid=os.getpid()))
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        response = pending.receive()
        if response is not None:
            r = response.payload().contents
            return CommandReply(code=r.code, status=r.status, tick=r.tick)
        time.sleep(0.001)
    raise SystemExit(f"fesd_live: fesd/{instance}/command did not answer within {timeout_s} s")


def copy_sample(sample) -> "StateSample":
    """A copy of a received iceoryx2 sample's payload; the sample is released at once (a
    subscriber may only hold a few, and the shared memory is reused after release)."""
    s = StateSample.from_buffer_copy(sample.payload().contents)
    sample.delete()
    return s


def layout() -> dict:
    out = {}
    for cls in (StateSample, CommandRequest, CommandReply):
        out[cls.type_name()] = {
            "size": ctypes.sizeof(cls),
            "align": ctypes.alignment(cls),
            "offsets": {n: getattr(cls, n).offset for n, _ in cls._fields_},
        }
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    st = sub.add_parser("state", help="print state samples")
    st.add_argument("--service", default="default")
    st.add_argument("--count", type=int, default=0, help="stop after N samples (0: until the session ends)")
    st.add_argument("--timeout", type=float, default=10.0)
    st.add_argument("--json", action="store_true", help="one JSON object per line")
    sp = sub.add_parser("stop", help="send STOP or EMERGENCY_STOP")
    sp.add_argument("--service", default="default")
    sp.add_argument("--emergency", action="store_true")
    sp.add_argument("--timeout", type=float, default=2.0)
    sub.add_parser("layout", help="struct sizes and offsets as JSON")
    sub.add_parser("names", help="fault, supervisor-state and phase names as JSON")
    a = ap.parse_args()

    if a.cmd == "layout":
        print(json.dumps(layout()))
        return 0
    if a.cmd == "names":
        print(
            json.dumps(
                {
                    "faults": {str(bit.bit_length() - 1): n for bit, n in FAULT_NAMES.items()},
                    "supervisor_states": SUPERVISOR_STATES,
                    "controller_phases": CONTROLLER_PHASES,
                }
            )
        )
        return 0
    if a.cmd == "stop":
        code = COMMAND_EMERGENCY_STOP if a.emergency else COMMAND_STOP
        r = send_command(a.service, code, a.timeout)
        what = "EMERGENCY_STOP" if a.emergency else "STOP"
        if r.status == REPLY_ACCEPTED:
            print(f"fesd/{a.service}: {what} accepted after tick {r.tick}")
            return 0
        print(f"fesd/{a.service}: {what} not accepted (status {r.status})", file=sys.stderr)
        return 1

    _node_keep, _service_keep, subscriber = open_state(a.service, a.timeout)
    seen = 0
    last = time.monotonic()
    while True:
        sample = subscriber.receive()
        if sample is None:
            if time.monotonic() - last > a.timeout:
                print(f"fesd_live: no sample for {a.timeout} s", file=sys.stderr)
                return 1
            time.sleep(0.002)
            continue
        last = time.monotonic()
        s = sample.payload().contents
        if a.json:
            print(json.dumps(s.as_dict()), flush=True)
        else:
            state = SUPERVISOR_STATES[s.supervisor_state] if s.supervisor_state < 5 else "?"
            print(
                f"tick {s.tick:8d}  t {s.t_ns * 1e-9:9.3f} s  knee {s.knee_angle_deg:6.1f} deg  "
                f"pw {s.pw_us[0]:5.0f} us  {state}  lat {s.wake_latency_us:6.1f} us  "
                f"faults {s.fault_flags:#06x}",
                flush=True,
            )
        seen += 1
        if s.final_sample or (a.count and seen >= a.count):
            return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Check a fesd recording with the official MCAP readers (independent of fesd's own code).

    check_mcap.py RECORDING [--expect-events] [--expect-stim]
    check_mcap.py RECORDING --truncation [--cuts N]
    check_mcap.py RECORDING --partial

Default mode: reads RECORDING with `mcap` (seeking reader, CRCs validated) and decodes EVERY
message of every channel: `cdr` through `mcap-ros2-support`'s decoder factory, `json` events
through json.loads. Checks:

  * the five channel groups of architecture.md section 5 exist (six topics), each with the
    expected message and schema encodings, even when empty;
  * the fixed fields of /fesd/state and /fesd/cycle exist with their declared ROS types and
    decode to values of that kind (architecture.md section 8);
  * log_time never decreases per topic, publish_time == log_time, and for /fesd/state
    log_time == fesd.session start_time_unix_ns + t_ns;
  * the fesd.session and fesd.summary metadata records exist with the keys fesd writes, and the
    summary's message counts match what was read.
--expect-events: at least one fault or safety event; --expect-stim: some pw_us > 0.

Truncation mode: for N cut points spread over the data section, the file's first bytes up to the
cut are read with the non-seeking (streaming) reader, which must yield every message of every
chunk that lies completely before the cut and then stop with an end-of-file error; messages are
decoded too.

Partial mode: RECORDING may be cut short (a crashed session). It is read the way such a file
must be read: linearly with the non-seeking reader, in file order (no log-time sorting, which
would need the whole file first), decoding every message, until the reader stops at the cut with
an end-of-file error. Reports the messages per topic; fails when no state message decodes.

Prints one JSON report on stdout; exit 0 when every check passed, 1 when one failed, 2 on usage.
"""

import argparse
import collections
import io
import json
import sys

from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

TOPICS = {
    "/fesd/state": ("cdr", "ros2msg"),
    "/fesd/cycle": ("cdr", "ros2msg"),
    "/fesd/stim/tx": ("cdr", "ros2msg"),
    "/fesd/stim/rx": ("cdr", "ros2msg"),
    "/fesd/sensor/raw": ("cdr", "ros2msg"),
    "/fesd/event": ("json", "jsonschema"),
}

FIXED_FIELDS = {
    "/fesd/state": {
        "tick": "uint64",
        "t_ns": "uint64",
        "knee_angle_deg": "float64",
        "knee_velocity_dps": "float64",
        "pw_us": "float32[4]",
        "current_ma": "float32[4]",
        "reference_deg": "float64",
        "active_moment_nm": "float64",
        "wake_latency_us": "float32",
        "fault_flags": "uint32",
    },
    "/fesd/cycle": {
        "cycle": "uint32",
        "max_flexion_deg": "float64",
        "max_extension_deg": "float64",
        "error_deg": "float64",
        "burst_s": "float64",
    },
}

EVENT_FIELDS = ("t_ns", "tick", "kind", "severity", "message", "count", "total", "flags")

SESSION_KEYS = (
    "format",
    "fesd_version",
    "mode",
    "config_name",
    "config_toml",
    "effective_toml",
    "overrides",
    "subject_id",
    "start_time_unix_ns",
    "start_time_utc",
    "loop_rate_hz",
    "goniometer_kind",
    "stimulator_kind",
    "controller_kind",
    "leg_plant",
    "leg_seed",
    "clock",
)


class JsonDecoderFactory(McapDecoderFactory):
    """Decodes `json` messages (the /fesd/event channel)."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding == "json":
            return lambda data: json.loads(data)
        return None


def decoders():
    return [Ros2DecoderFactory(), JsonDecoderFactory()]


def schema_fields(schema_text):
    """Field name -> ROS type of a ros2msg definition (constants and comments skipped)."""
    fields = {}
    for line in schema_text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or line.startswith("==="):
            continue
        parts = line.split()
        if len(parts) < 2 or "=" in parts[1]:
            continue  # a constant: TYPE NAME=VALUE
        fields[parts[1]] = parts[0]
    return fields


def value_matches(ros_type, value):
    """True when a decoded value is of the kind its ROS type says."""
    if ros_type.endswith("]"):
        base, _, size = ros_type[:-1].partition("[")
        seq = list(value) if not isinstance(value, (bytes, bytearray)) else list(value)
        if size and len(seq) != int(size):
            return False
        return all(value_matches(base, v) for v in seq)
    if ros_type.startswith(("uint", "int")):
        return isinstance(value, int) and not isinstance(value, bool)
    if ros_type.startswith("float"):
        return isinstance(value, float)
    if ros_type == "bool":
        return isinstance(value, bool)
    if ros_type == "string":
        return isinstance(value, str)
    return True


def check_file(path, expect_events, expect_stim):
    failures = []
    report = {"file": path, "mode": "full"}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=decoders())
        summary = reader.get_summary()
        if summary is None:
            failures.append("the file has no summary section (not closed properly)")
            report["failures"] = failures
            return report, failures
        channels = {}
        by_topic = {}
        for ch in summary.channels.values():
            schema = summary.schemas.get(ch.schema_id)
            by_topic[ch.topic] = (ch, schema)
        for topic, (enc, schema_enc) in TOPICS.items():
            if topic not in by_topic:
                failures.append(f"channel {topic} is not registered")
                continue
            ch, schema = by_topic[topic]
            info = {
                "message_encoding": ch.message_encoding,
                "schema": schema.name if schema else None,
                "schema_encoding": schema.encoding if schema else None,
                "messages": 0,
            }
            if ch.message_encoding != enc:
                failures.append(f"{topic}: message encoding {ch.message_encoding!r}, want {enc!r}")
            if schema is None or schema.encoding != schema_enc:
                failures.append(f"{topic}: schema encoding not {schema_enc!r}")
            channels[topic] = info
        report["channels"] = channels

        fixed = {}
        for topic, want in FIXED_FIELDS.items():
            if topic not in by_topic:
                continue
            declared = schema_fields(by_topic[topic][1].data.decode())
            missing = [
                f"{name} ({ty})" for name, ty in want.items() if declared.get(name) != ty
            ]
            fixed[topic] = {"declared_fields": len(declared), "missing_or_mistyped": missing}
            if missing:
                failures.append(f"{topic}: fixed fields missing or mistyped: {missing}")
        report["fixed_fields"] = fixed

        metadata = {}
        for md in reader.iter_metadata():
            metadata[md.name] = dict(md.metadata)
        session = metadata.get("fesd.session")
        if session is None:
            failures.append("no fesd.session metadata")
            session = {}
        missing = [k for k in SESSION_KEYS if k not in session]
        if missing:
            failures.append(f"fesd.session lacks {missing}")
        if not session.get("config_toml", "").strip():
            failures.append("fesd.session config_toml is empty")
        start_ns = int(session.get("start_time_unix_ns", "0"))
        report["metadata"] = {
            name: {k: (v if len(v) <= 80 else f"<{len(v)} characters>") for k, v in m.items()}
            for name, m in metadata.items()
        }
        fesd_summary = metadata.get("fesd.summary")
        if fesd_summary is None:
            failures.append("no fesd.summary metadata")

        counts = collections.Counter()
        last_log = {}
        non_monotonic = collections.Counter()
        publish_mismatch = 0
        time_axis_errors = 0
        mistyped = collections.Counter()
        events = collections.Counter()
        severities = collections.Counter()
        pw_max = 0.0
        file_order_decreases = 0
        prev_any = None
        for schema, ch, msg, decoded in reader.iter_decoded_messages(log_time_order=False):
            topic = ch.topic
            counts[topic] += 1
            if topic in last_log and msg.log_time < last_log[topic]:
                non_monotonic[topic] += 1
            last_log[topic] = msg.log_time
            if prev_any is not None and msg.log_time < prev_any:
                file_order_decreases += 1
            prev_any = msg.log_time
            if msg.publish_time != msg.log_time:
                publish_mismatch += 1
            if topic == "/fesd/event":
                absent = [k for k in EVENT_FIELDS if k not in decoded]
                if absent:
                    mistyped[f"/fesd/event.{absent[0]}"] += 1
                events[decoded.get("kind", "?")] += 1
                severities[decoded.get("severity", "?")] += 1
                continue
            for name, ty in FIXED_FIELDS.get(topic, {}).items():
                if not value_matches(ty, getattr(decoded, name, None)):
                    mistyped[f"{topic}.{name}"] += 1
            if topic == "/fesd/state":
                if msg.log_time != start_ns + decoded.t_ns:
                    time_axis_errors += 1
                pw_max = max(pw_max, max(decoded.pw_us))

        for topic, n in counts.items():
            if topic in channels:
                channels[topic]["messages"] = n
        report["events"] = dict(events)
        report["event_severities"] = dict(severities)
        report["pw_max_us"] = pw_max
        report["log_time"] = {
            "non_monotonic_per_topic": dict(non_monotonic),
            "publish_time_differs": publish_mismatch,
            "state_log_time_not_start_plus_t_ns": time_axis_errors,
            "file_order_decreases": file_order_decreases,
        }
        if non_monotonic:
            failures.append(f"log_time decreases within a topic: {dict(non_monotonic)}")
        if publish_mismatch:
            failures.append(f"{publish_mismatch} messages with publish_time != log_time")
        if time_axis_errors:
            failures.append(f"{time_axis_errors} state messages with log_time != start + t_ns")
        if mistyped:
            failures.append(f"decoded values of the wrong kind: {dict(mistyped)}")
        if counts["/fesd/state"] == 0:
            failures.append("no /fesd/state messages")
        stats = summary.statistics
        if stats is not None:
            for cid, n in stats.channel_message_counts.items():
                topic = summary.channels[cid].topic
                if counts[topic] != n:
                    failures.append(f"{topic}: statistics say {n} messages, read {counts[topic]}")
        if fesd_summary is not None:
            for topic in TOPICS:
                key = f"messages.{topic}"
                if key in fesd_summary and int(fesd_summary[key]) != counts[topic]:
                    failures.append(f"fesd.summary {key} = {fesd_summary[key]}, read {counts[topic]}")
            if int(fesd_summary.get("ticks", "-1")) != counts["/fesd/state"]:
                failures.append("fesd.summary ticks differ from the /fesd/state count")
        if expect_events and not any(
            k.startswith(("fault.", "safety.")) for k in events
        ):
            failures.append("no fault or safety event although one was expected")
        if expect_stim and pw_max <= 0.0:
            failures.append("no stimulation (pw_us > 0) although it was expected")
        for k in ("session.start", "session.end"):
            if events[k] != 1:
                failures.append(f"{k} appears {events[k]} times, want once")
    report["failures"] = failures
    return report, failures


def chunk_table(data):
    """[start, end, messages] of every chunk of a complete file, in file order."""
    summary = make_reader(io.BytesIO(data)).get_summary()
    table = [
        [ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, 0]
        for ci in sorted(summary.chunk_indexes, key=lambda ci: ci.chunk_start_offset)
    ]
    # The streaming reader meets the chunks in file order, the same order as the table.
    chunks = [
        r for r in StreamReader(io.BytesIO(data), emit_chunks=True).records if isinstance(r, Chunk)
    ]
    if len(chunks) != len(table):
        raise McapError(f"{len(chunks)} chunks in the file, {len(table)} in its summary")
    for row, chunk in zip(table, chunks):
        row[2] = sum(1 for r in breakup_chunk(chunk) if isinstance(r, Message))
    return table


def check_truncation(path, cuts):
    failures = []
    with open(path, "rb") as f:
        data = f.read()
    table = chunk_table(data)
    if not table:
        return {"file": path, "mode": "truncation", "failures": ["no chunks"]}, ["no chunks"]
    data_start, data_end = table[0][0], table[-1][1]
    points = sorted(
        {data_start + (data_end - data_start) * (k + 1) // (cuts + 1) for k in range(cuts)}
        | {table[len(table) // 2][0] + 1, table[len(table) // 2][1]}
    )
    results = []
    for cut in points:
        expected = sum(n for start, end, n in table if end <= cut)
        got = 0
        decoded_ok = True
        error = None
        reader = NonSeekingReader(io.BytesIO(data[:cut]), decoder_factories=decoders())
        try:
            for _schema, _ch, _msg, decoded in reader.iter_decoded_messages(
                log_time_order=False
            ):
                got += 1
                if decoded is None:
                    decoded_ok = False
        except (McapError, EOFError, ValueError) as e:  # the end of a cut file
            error = f"{type(e).__name__}: {e}"
        results.append(
            {"cut": cut, "expected": expected, "read": got, "stopped_with": error}
        )
        if got != expected:
            failures.append(f"cut at byte {cut}: read {got} messages, complete chunks hold {expected}")
        if error is None:
            failures.append(f"cut at byte {cut}: the reader did not notice the cut")
        if not decoded_ok:
            failures.append(f"cut at byte {cut}: a message did not decode")
    report = {
        "file": path,
        "mode": "truncation",
        "bytes": len(data),
        "chunks": len(table),
        "cuts": results,
        "failures": failures,
    }
    return report, failures


def check_partial(path):
    failures = []
    counts = collections.Counter()
    stopped = None
    last_tick = None
    gaps = 0
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, validate_crcs=True, decoder_factories=decoders())
        try:
            for _schema, ch, _msg, decoded in reader.iter_decoded_messages(log_time_order=False):
                counts[ch.topic] += 1
                if ch.topic == "/fesd/state":
                    if last_tick is not None and decoded.tick != last_tick + 1:
                        gaps += 1
                    last_tick = decoded.tick
        except (McapError, EOFError, ValueError) as e:
            stopped = f"{type(e).__name__}: {e}"
    if counts["/fesd/state"] == 0:
        failures.append("no /fesd/state message could be read")
    if gaps:
        failures.append(f"{gaps} gaps in the tick sequence of /fesd/state")
    report = {
        "file": path,
        "mode": "partial",
        "messages": dict(counts),
        "last_tick": last_tick,
        "stopped_with": stopped,
        "failures": failures,
    }
    return report, failures


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording")
    ap.add_argument("--expect-events", action="store_true")
    ap.add_argument("--expect-stim", action="store_true")
    ap.add_argument("--truncation", action="store_true")
    ap.add_argument("--cuts", type=int, default=7)
    ap.add_argument("--partial", action="store_true")
    args = ap.parse_args()
    try:
        if args.truncation:
            report, failures = check_truncation(args.recording, args.cuts)
        elif args.partial:
            report, failures = check_partial(args.recording)
        else:
            report, failures = check_file(args.recording, args.expect_events, args.expect_stim)
    except (OSError, McapError, ValueError) as e:  # CRCValidationError is a ValueError
        report, failures = {"file": args.recording, "failures": [str(e)]}, [str(e)]
    json.dump(report, sys.stdout, indent=2, sort_keys=True)
    sys.stdout.write("\n")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

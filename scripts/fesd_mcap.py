#!/usr/bin/env python3
"""Load a fesd recording (MCAP) into NumPy arrays per topic, with the official `mcap` and
`mcap-ros2-support` readers.

    import fesd_mcap                       # scripts/ on sys.path, or copy this file
    rec = fesd_mcap.load("session.mcap")
    rec.session["subject_id"], rec.session["loop_rate_hz"]
    state = rec.topics["/fesd/state"]      # dict: field name -> numpy array (one row per tick)
    t_s = state["t_ns"] / 1e9
    angle = state["knee_angle_deg"]; pw = state["pw_us"][:, 0]
    rec.events                             # list of dicts (/fesd/event)
    rec.truncated, rec.stopped_with        # a file cut short by a crash still loads
    rec.dataframe("/fesd/cycle")           # a pandas DataFrame, when pandas is installed

The file is read linearly in file order (never through its summary), so a recording cut short
by a crash loads up to its last complete chunk; `truncated` is then True and `stopped_with`
says why reading stopped. Fixed-size array fields (`pw_us`, `current_ma`, ...) become 2-D
arrays (ticks x 4).

Command line:
    python3 scripts/fesd_mcap.py RECORDING [--json]
prints the messages per topic (or, with --json, a JSON summary).
"""

import json
import sys

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, DataEnd, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

STATE = "/fesd/state"
CYCLE = "/fesd/cycle"
EVENT = "/fesd/event"


class Recording:
    """A loaded recording: `session` (dict), `summary` (dict or None), `topics` (topic ->
    field -> numpy array), `events` (list of dicts), `truncated`, `stopped_with`."""

    def __init__(self):
        self.session = {}
        self.summary = None
        self.topics = {}
        self.events = []
        self.truncated = True
        self.stopped_with = "the file ends without a data end record"

    def dataframe(self, topic):
        """The topic as a pandas DataFrame (array fields split into NAME_0 .. NAME_3)."""
        import pandas as pd  # optional dependency

        cols = {}
        for name, values in self.topics.get(topic, {}).items():
            if values.ndim == 2:
                for i in range(values.shape[1]):
                    cols[f"{name}_{i}"] = values[:, i]
            else:
                cols[name] = values
        return pd.DataFrame(cols)


def _fields(decoded):
    slots = getattr(decoded, "__slots__", None)
    if slots:
        return {s: getattr(decoded, s) for s in slots}
    return {k: v for k, v in vars(decoded).items() if not k.startswith("_")}


def load(path):
    """Read the recording at `path` (see the module doc)."""
    rec = Recording()
    schemas, channels, decoders = {}, {}, {}
    rows = {}
    factory = DecoderFactory()
    with open(path, "rb") as f:
        try:
            for r in StreamReader(f, validate_crcs=True).records:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Metadata):
                    if r.name == "fesd.session":
                        rec.session = dict(r.metadata)
                    elif r.name == "fesd.summary":
                        rec.summary = dict(r.metadata)
                elif isinstance(r, Message):
                    ch = channels.get(r.channel_id)
                    if ch is None:
                        continue
                    if ch.message_encoding == "json":
                        if ch.topic == EVENT:
                            rec.events.append(json.loads(r.data))
                        continue
                    dec = decoders.get(ch.id)
                    if dec is None:
                        dec = factory.decoder_for(ch.message_encoding, schemas.get(ch.schema_id))
                        decoders[ch.id] = dec
                    if dec is None:
                        continue
                    rows.setdefault(ch.topic, []).append(_fields(dec(r.data)))
                elif isinstance(r, DataEnd):
                    rec.truncated = False
                    rec.stopped_with = None
                    break
        except (McapError, EOFError, ValueError) as e:  # CRC errors are ValueErrors
            rec.stopped_with = f"{type(e).__name__}: {e}"
    for ch in channels.values():
        rows.setdefault(ch.topic, [])
    for topic, msgs in rows.items():
        names = list(msgs[0].keys()) if msgs else []
        rec.topics[topic] = {n: np.asarray([m[n] for m in msgs]) for n in names}
    if not rec.session:
        raise ValueError(f"{path} is not a fesd recording (no fesd.session metadata)")
    return rec


def main(argv):
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        rec = load(args.recording)
    except (OSError, ValueError, McapError) as e:
        print(f"fesd_mcap: {e}", file=sys.stderr)
        return 2
    counts = {t: (len(next(iter(f.values()))) if f else 0) for t, f in rec.topics.items()}
    counts[EVENT] = len(rec.events)
    if args.json:
        state = rec.topics.get(STATE, {})
        json.dump({
            "subject_id": rec.session.get("subject_id"),
            "messages": counts,
            "events": len(rec.events),
            "truncated": rec.truncated,
            "stopped_with": rec.stopped_with,
            "state_fields": sorted(state.keys()),
            "last_tick": int(state["tick"][-1]) if len(state.get("tick", [])) else None,
            "pw_us_shape": list(state["pw_us"].shape) if "pw_us" in state else None,
            "max_pw_us": float(state["pw_us"].max()) if "pw_us" in state and state["pw_us"].size else None,
        }, sys.stdout, indent=2)
        print()
    else:
        for t, n in sorted(counts.items()):
            print(f"{t}: {n} messages")
        if rec.truncated:
            print(f"warning: cut short ({rec.stopped_with})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

#!/usr/bin/env python3
"""Plot a fesd recording with matplotlib: an example of working with recordings in Python.

    python3 scripts/plot_session.py RECORDING --out FIGURE.png

Three panels over session time: the knee angle with the controller's reference and each
cycle's extension peak, the applied pulse width of channel slot 0, and the cycle error. Uses
scripts/fesd_mcap.py (the loader; official `mcap` / `mcap-ros2-support` readers) and needs
`pip install matplotlib numpy mcap mcap-ros2-support`. A recording cut short by a crash plots
to its last complete chunk, with a note in the title.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import fesd_mcap  # noqa: E402


def plot(rec, out):
    import matplotlib

    matplotlib.use("Agg")  # no display needed
    import matplotlib.pyplot as plt

    state = rec.topics["/fesd/state"]
    cycles = rec.topics.get("/fesd/cycle", {})
    t_s = state["t_ns"] / 1e9
    fig, (angle, pw, err) = plt.subplots(3, 1, figsize=(8.27, 11.69), sharex=False)
    title = f"subject {rec.session.get('subject_id', '?')}"
    if rec.truncated:
        title += " (recording cut short: plotted to its last complete chunk)"
    fig.suptitle(title)
    angle.plot(t_s, state["knee_angle_deg"], lw=0.8, label="knee angle")
    angle.plot(t_s, state["reference_deg"], lw=1.2, color="0.4", label="target / reference")
    if len(cycles.get("t_ns", [])):
        angle.plot(cycles["t_ns"] / 1e9, cycles["max_extension_deg"], "o", ms=3,
                   color="tab:red", label="max extension per cycle")
    angle.set_xlabel("time [s]")
    angle.set_ylabel("knee flexion [deg] (0 = full extension)")
    angle.legend(loc="lower right")
    pw.plot(t_s, state["pw_us"][:, 0], lw=0.8)
    pw.set_xlabel("time [s]")
    pw.set_ylabel("pulse width [us]")
    if len(cycles.get("cycle", [])):
        err.plot(cycles["cycle"], cycles["error_deg"], "o-", ms=3)
    err.set_xlabel("cycle")
    err.set_ylabel("cycle error [deg]")
    fig.tight_layout()
    fig.savefig(out, dpi=100)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording")
    ap.add_argument("--out", required=True, help="figure file (.png, .svg, .pdf)")
    args = ap.parse_args(argv)
    plot(fesd_mcap.load(args.recording), args.out)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main(sys.argv[1:])

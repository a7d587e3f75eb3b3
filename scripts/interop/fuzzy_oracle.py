#!/usr/bin/env python3
"""Independent oracle for fesd's fuzzy engine: evaluate a .fis or .fll system with the
fuzzylite 6 command-line tool, pyfuzzylite 8 or scikit-fuzzy and print the outputs.

Usage:
  fuzzy_oracle.py --engine fuzzylite|pyfuzzylite|skfuzzy [--fuzzylite PATH] [--points N]
                  SYSTEM < rows.tsv > outputs.tsv

Input rows: tab-separated input values in the system's input order, one row per line
(blank lines and '#' lines are skipped). Output: one line per row, the output values
tab-separated in output order, printed with repr() (round-trips). Exit 3 when the engine
cannot express the system (the caller reports it as not applicable); 2 on usage errors.

The system is read by fuzzylite itself: a .fll as is, a .fis through the fuzzylite CLI's own
FIS importer (so a .fis needs --fuzzylite or $FESD_FUZZYLITE for every engine). Before it is
evaluated, the FLL text is adjusted to the conventions fesd documents (models.md §4, §12),
so that the oracle computes what fesd claims to compute:
  * inputs are clamped to their range (lock-range: true);
  * rules with weight < 0.05 are pruned (removed);
  * Sugeno outputs get `aggregation: none` (fuzzylite 6 ignores it; pyfuzzylite 8 would
    otherwise aggregate repeated terms, which neither MATLAB nor fesd does);
  * for a .fis (MATLAB semantics): the fallback is the middle of the output range, and an
    integral defuzzifier samples N points including both ends of the range. fuzzylite samples
    the midpoints of `resolution` cells, so the range is widened by half a step on each side
    and the resolution set to N: its midpoints are then exactly MATLAB's linspace(lo, hi, N).
    A .fll keeps fuzzylite's own sampling (the file's resolution).
scikit-fuzzy is given the same output grid as its universe and fine input universes; it
integrates the piecewise-linear interpolant (with cut points inserted) instead of summing
samples, so it agrees with fesd to within about one grid step, not exactly.
"""

import argparse
import math
import os
import re
import subprocess
import sys
import tempfile

PRUNE_BELOW = 0.05  # models.md §12: a rule is pruned when w < 0.05
DEFAULT_POINTS = 201  # models.md §4
INPUT_UNIVERSE_POINTS = 20001  # skfuzzy interpolates input MFs on this grid
EXIT_UNSUPPORTED = 3

INTEGRAL = ("Centroid", "Bisector", "MeanOfMaximum", "SmallestOfMaximum", "LargestOfMaximum")


class Unsupported(Exception):
    """The engine cannot express this system."""


def read_rows(stream):
    rows = []
    for line in stream:
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        rows.append([float(v) for v in line.replace("\t", " ").split()])
    return rows


def fis_to_fll(path, fuzzylite):
    """Convert a MATLAB .fis to FLL with fuzzylite's own importer."""
    if not fuzzylite:
        raise SystemExit("fuzzy_oracle: a .fis needs the fuzzylite CLI (--fuzzylite or $FESD_FUZZYLITE)")
    with open(path, encoding="utf-8") as f:
        text = f.read()
    # fuzzylite 6 spells infinities in lower case only; MATLAB writes Inf.
    text = re.sub(r"(?<![A-Za-z])Inf(?![A-Za-z])", "inf", text)
    # fuzzylite 6 does not skip MATLAB '%' comment lines.
    text = "\n".join(l for l in text.split("\n") if not l.lstrip().startswith("%"))
    with tempfile.TemporaryDirectory() as d:
        src = os.path.join(d, "in.fis")
        dst = os.path.join(d, "out.fll")
        with open(src, "w", encoding="utf-8") as f:
            f.write(text)
        subprocess.run([fuzzylite, "-i", src, "-if", "fis", "-o", dst, "-of", "fll", "-decimals", "17"],
                       check=True, capture_output=True)
        with open(dst, encoding="utf-8") as f:
            return f.read()


def adjust(fll, matlab, points):
    """Apply fesd's documented conventions to FLL text (see the module doc)."""
    blocks = []  # (kind, lines)
    for raw in fll.split("\n"):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key = line.split(":", 1)[0].strip()
        if key in ("Engine", "InputVariable", "OutputVariable", "RuleBlock"):
            blocks.append([key, [line]])
        elif blocks:
            blocks[-1][1].append(line)
    out = []
    for kind, lines in blocks:
        if kind == "InputVariable":
            lines = [l for l in lines if not l.startswith("lock-range:")] + ["lock-range: true"]
        elif kind == "OutputVariable":
            rng = next(l for l in lines if l.startswith("range:"))
            lo, hi = (float(v) for v in rng.split(":", 1)[1].split())
            defuzz = next((l for l in lines if l.startswith("defuzzifier:")), "defuzzifier: none")
            name = defuzz.split(":", 1)[1].split()[0]
            new = []
            for l in lines:
                if matlab and name in INTEGRAL and l.startswith("range:"):
                    h = (hi - lo) / (points - 1)
                    l = "range: %r %r" % (lo - h / 2, hi + h / 2)
                elif matlab and name in INTEGRAL and l.startswith("defuzzifier:"):
                    l = "defuzzifier: %s %d" % (name, points)
                elif matlab and l.startswith("default:"):
                    l = "default: %r" % ((lo + hi) / 2)
                elif name not in INTEGRAL and l.startswith("aggregation:"):
                    l = "aggregation: none"
                new.append(l)
            lines = new
        elif kind == "RuleBlock":
            kept = []
            for l in lines:
                if l.startswith("rule:"):
                    m = re.search(r"\swith\s+(\S+)\s*$", l)
                    if m and float(m.group(1)) < PRUNE_BELOW:
                        continue
                kept.append(l)
            lines = kept
        out.append(lines[0])
        out.extend("  " + l for l in lines[1:])
    return "\n".join(out) + "\n"


def fmt(values):
    return "\t".join(repr(float(v)) for v in values)


def run_fuzzylite(fll, rows, fuzzylite, names):
    if not fuzzylite:
        raise SystemExit("fuzzy_oracle: --engine fuzzylite needs --fuzzylite or $FESD_FUZZYLITE")
    with tempfile.TemporaryDirectory() as d:
        sysf = os.path.join(d, "system.fll")
        inf = os.path.join(d, "in.fld")
        outf = os.path.join(d, "out.fld")
        with open(sysf, "w", encoding="utf-8") as f:
            f.write(fll)
        with open(inf, "w", encoding="utf-8") as f:
            f.write(" ".join(names) + "\n")
            for r in rows:
                f.write(" ".join(repr(v) for v in r) + "\n")
        subprocess.run([fuzzylite, "-i", sysf, "-if", "fll", "-of", "fld", "-d", inf, "-o", outf,
                        "-decimals", "17", "-dheader", "false", "-dinputs", "false"],
                       check=True, capture_output=True)
        with open(outf, encoding="utf-8") as f:
            lines = [l for l in f.read().split("\n") if l.strip()]
    return [[float(v) for v in l.split()] for l in lines]


def load_engine(fll):
    import fuzzylite as fl
    return fl.FllImporter().from_string(fll)


def run_pyfuzzylite(fll, rows):
    import numpy as np
    engine = load_engine(fll)
    if not rows:
        return []
    data = np.array(rows, dtype=float)
    for i, v in enumerate(engine.input_variables):
        v.value = data[:, i]
    engine.process()
    cols = [np.atleast_1d(np.asarray(v.value, dtype=float)) for v in engine.output_variables]
    return [[float(c[k]) for c in cols] for k in range(len(rows))]


def sk_mf(term, universe):
    """The scikit-fuzzy membership function equal to a fuzzylite term, sampled on `universe`."""
    import numpy as np
    import skfuzzy as fuzz
    cls = type(term).__name__
    if cls == "Triangle":
        return fuzz.trimf(universe, [term.left, term.top, term.right])
    if cls == "Trapezoid":
        return fuzz.trapmf(universe, [term.bottom_left, term.top_left, term.top_right, term.bottom_right])
    if cls == "Gaussian":
        return fuzz.gaussmf(universe, term.mean, term.standard_deviation)
    if cls == "GaussianProduct":
        if term.mean_a > term.mean_b:
            raise Unsupported("skfuzzy gauss2mf needs mean1 <= mean2")
        return fuzz.gauss2mf(universe, term.mean_a, term.standard_deviation_a,
                             term.mean_b, term.standard_deviation_b)
    if cls == "Bell":
        return fuzz.gbellmf(universe, term.width, term.slope, term.center)
    if cls == "Sigmoid":
        return fuzz.sigmf(universe, term.inflection, term.slope)
    if cls == "SigmoidDifference":
        return np.abs(fuzz.sigmf(universe, term.left, term.rising)
                      - fuzz.sigmf(universe, term.right, term.falling))
    if cls == "SigmoidProduct":
        return fuzz.psigmf(universe, term.left, term.rising, term.right, term.falling)
    if cls == "ZShape":
        return fuzz.zmf(universe, term.start, term.end)
    if cls == "SShape":
        return fuzz.smf(universe, term.start, term.end)
    if cls == "PiShape":
        return fuzz.pimf(universe, term.bottom_left, term.top_left, term.top_right, term.bottom_right)
    raise Unsupported("no scikit-fuzzy shape for %s" % cls)


def run_skfuzzy(fll, rows, matlab, points):
    import numpy as np
    from skfuzzy import control as ctrl

    engine = load_engine(fll)
    blocks = engine.rule_blocks
    imp = {type(b.implication).__name__ for b in blocks if b.implication is not None}
    if imp - {"Minimum"}:
        raise Unsupported("scikit-fuzzy always clips (min implication)")
    conj = {type(b.conjunction).__name__ for b in blocks if b.conjunction is not None}
    disj = {type(b.disjunction).__name__ for b in blocks if b.disjunction is not None}
    and_func = np.multiply if "AlgebraicProduct" in conj else np.fmin
    or_func = (lambda a, b: a + b - a * b) if "AlgebraicSum" in disj else np.fmax

    ants = {}
    for v in engine.input_variables:
        uni = np.linspace(v.minimum, v.maximum, INPUT_UNIVERSE_POINTS)
        a = ctrl.Antecedent(uni, v.name)
        for t in v.terms:
            a[t.name] = sk_mf(t, uni)
        ants[v.name] = a
    cons = {}
    methods = {"Centroid": "centroid", "Bisector": "bisector", "MeanOfMaximum": "mom",
               "SmallestOfMaximum": "som", "LargestOfMaximum": "lom"}
    for v in engine.output_variables:
        dname = type(v.defuzzifier).__name__
        if dname not in methods:
            raise Unsupported("scikit-fuzzy has only Mamdani outputs")
        lo, hi = v.minimum, v.maximum
        if matlab:
            # undo the half-step widening: the universe is MATLAB's grid itself
            h = (hi - lo) / points
            lo, hi = lo + h / 2, hi - h / 2
            uni = np.linspace(lo, hi, points)
        else:
            res = v.defuzzifier.resolution
            dx = (hi - lo) / res
            uni = lo + (np.arange(res) + 0.5) * dx
        c = ctrl.Consequent(uni, v.name, defuzzify_method=methods[dname])
        agg = type(v.aggregation).__name__
        if agg == "AlgebraicSum":
            c.accumulation_method = lambda a, b: a + b - a * b
        elif agg == "UnboundedSum":
            c.accumulation_method = lambda a, b: a + b
        elif agg != "Maximum":
            raise Unsupported("aggregation %s" % agg)
        for t in v.terms:
            c[t.name] = sk_mf(t, uni)
        cons[v.name] = c

    rules = []
    for b in blocks:
        for r in b.rules:
            text = r.text
            m = re.match(r"^if (.*) then (.*?)(?: with (\S+))?$", text)
            weight = float(m.group(3)) if m.group(3) else 1.0
            ante_txt, cons_txt = m.group(1), m.group(2)
            if " and " in ante_txt and " or " in ante_txt:
                raise Unsupported("mixed and/or")
            op = " or " if " or " in ante_txt else " and "
            expr = None
            for prop in ante_txt.split(op):
                words = prop.split()
                var, term = words[0], words[-1]
                node = ants[var][term]
                if len(words) == 4 and words[2] == "not":
                    node = ~node
                if expr is None:
                    expr = node
                else:
                    expr = (expr | node) if op == " or " else (expr & node)
            targets = []
            for prop in cons_txt.split(" and "):
                words = prop.split()
                if len(words) != 3:
                    raise Unsupported("scikit-fuzzy cannot negate a consequent")
                targets.append(cons[words[0]][words[2]] % weight)
            rules.append(ctrl.Rule(expr, targets, and_func=and_func, or_func=or_func))
    system = ctrl.ControlSystem(rules)
    sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=True, cache=False)
    results = []
    out_vars = engine.output_variables
    for r in rows:
        for v, x in zip(engine.input_variables, r):
            sim.input[v.name] = x
        try:
            sim.compute()
        except Exception:  # nothing fired anywhere: every output falls back
            results.append([v.default_value for v in out_vars])
            continue
        row = []
        for v in out_vars:
            y = sim.output.get(v.name)
            row.append(v.default_value if y is None or not math.isfinite(y) else y)
        results.append(row)
    return results


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--engine", required=True, choices=["fuzzylite", "pyfuzzylite", "skfuzzy"])
    ap.add_argument("--fuzzylite", default=os.environ.get("FESD_FUZZYLITE"))
    ap.add_argument("--points", type=int, default=DEFAULT_POINTS,
                    help="grid points of a .fis Mamdani output (fesd's default: 201)")
    ap.add_argument("--print-fll", action="store_true", help="print the adjusted FLL and exit")
    ap.add_argument("system")
    args = ap.parse_args()

    matlab = args.system.lower().endswith(".fis")
    if matlab:
        fll = fis_to_fll(args.system, args.fuzzylite)
    else:
        with open(args.system, encoding="utf-8") as f:
            fll = f.read()
    fll = adjust(fll, matlab, args.points)
    if args.print_fll:
        sys.stdout.write(fll)
        return 0
    rows = read_rows(sys.stdin)
    names = [l.split(":", 1)[1].strip() for l in fll.split("\n") if l.startswith("InputVariable:")]
    try:
        if args.engine == "fuzzylite":
            out = run_fuzzylite(fll, rows, args.fuzzylite, names)
        elif args.engine == "pyfuzzylite":
            out = run_pyfuzzylite(fll, rows)
        else:
            out = run_skfuzzy(fll, rows, matlab, args.points)
    except Unsupported as e:
        print("fuzzy_oracle: %s: not supported by %s: %s" % (args.system, args.engine, e), file=sys.stderr)
        return EXIT_UNSUPPORTED
    for r in out:
        print(fmt(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())

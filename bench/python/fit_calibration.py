"""Fits the robust classifier's confidence calibration (vision::trajectory::calibrated)
to development-seed verdicts: per kind of decision (a shape, or none), a logistic
curve P(right) = 1 / (1 + exp(-(bias + slope * margin))), by Newton's method on the
log-likelihood, smoothed (so a set with no mistakes gives no certainty).
Prints the constants to paste, and the expected calibration error before and after.

    mrocs eval --split dev --condition field --method robust --out DIR1
    mrocs eval --split dev --condition real-like --method robust --out DIR2
    python3 fit_calibration.py DIR1/trials.json DIR2/trials.json

Standard library only.
"""
import json
import math
import sys


def fit(rows, prior=1.0):
    """rows: (margin, right). Returns (bias, slope). One right and one wrong
    pseudo-verdict at margins 0 and 1 keep a set with no mistakes from claiming
    certainty (add-one smoothing)."""
    rows = rows + [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)]
    b, s = 0.0, 0.0
    for _ in range(100):
        gb = gs = 0.0
        hbb = hbs = hss = 0.0
        for m, y in rows:
            p = 1 / (1 + math.exp(-(b + s * m)))
            gb += y - p
            gs += (y - p) * m
            w = p * (1 - p)
            hbb += w
            hbs += w * m
            hss += w * m * m
        # Gaussian prior of width 1/sqrt(prior) around (0, 0) on both.
        gb -= prior * b / 10
        gs -= prior * s / 10
        hbb += prior / 10
        hss += prior / 10
        det = hbb * hss - hbs * hbs
        db = (hss * gb - hbs * gs) / det
        ds = (hbb * gs - hbs * gb) / det
        b, s = b + db, s + ds
        if abs(db) + abs(ds) < 1e-9:
            break
    return b, s


def ece(pairs, bins=5):
    """pairs: (confidence, right)."""
    total = 0.0
    for k in range(bins):
        lo, hi = 0.5 + k * 0.5 / bins, 0.5 + (k + 1) * 0.5 / bins
        inside = [(c, y) for c, y in pairs if lo <= c < hi or (k == bins - 1 and c >= hi)]
        if inside:
            conf = sum(c for c, _ in inside) / len(inside)
            acc = sum(y for _, y in inside) / len(inside)
            total += len(inside) * abs(conf - acc)
    return total / len(pairs)


trials = [t for path in sys.argv[1:] for t in json.load(open(path))]
groups = {"shape": [], "none": []}
before = []
for t in trials:
    v = t.get("robust")
    if not v or v.get("margin") is None:
        continue
    right = 1.0 if v["pattern"] == t["actual"] else 0.0
    groups["none" if v["pattern"] == "none" else "shape"].append((v["margin"], right))
    before.append((v["confidence"], right))
after = []
for kind, rows in groups.items():
    b, s = fit(rows)
    wrong = sum(1 for _, y in rows if y == 0)
    print(f"{kind.upper()}_CALIBRATION: (f64, f64) = ({b:.2f}, {s:.2f});  // {len(rows)} verdicts, {wrong} wrong")
    after += [(1 / (1 + math.exp(-(b + s * m))), y) for m, y in rows]
print(f"expected calibration error: {ece(before):.3f} as evaluated, {ece(after):.3f} refitted")

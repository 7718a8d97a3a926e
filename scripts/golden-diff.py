#!/usr/bin/env python3
"""Compares two trees of golden outputs (runs.csv, metrics.csv per case)
numerically, for a change that may move results at rounding level:

    scripts/golden-diff.py OLD_DIR NEW_DIR

For every case and file it prints the number of rows that differ, and per
differing column the largest |new - old| / max(1, |old|) (real columns) or
the number of mismatches (integer and boolean columns: these are decisions,
a rounding-level change should leave them alone). Exit status 1 when any
integer or boolean value differs.
"""
import csv
import math
import os
import sys


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def number(v):
    try:
        return float(v)
    except ValueError:
        return None


def is_integer(v):
    return v in ("true", "false", "") or v.lstrip("-").isdigit()


def compare(old, new):
    worst, decisions, rows = {}, {}, 0
    if len(old) != len(new):
        return None
    for a, b in zip(old, new):
        if a != b:
            rows += 1
        for k, va in a.items():
            vb = b.get(k)
            if va == vb:
                continue
            if is_integer(va) and is_integer(vb):
                decisions[k] = decisions.get(k, 0) + 1
                continue
            x, y = number(va), number(vb)
            if x is None or y is None or math.isnan(x) != math.isnan(y):
                decisions[k] = decisions.get(k, 0) + 1
                continue
            d = abs(y - x) / max(1.0, abs(x))
            worst[k] = max(worst.get(k, 0.0), d)
    return rows, worst, decisions


def main():
    old_root, new_root = sys.argv[1], sys.argv[2]
    bad = False
    for case in sorted(os.listdir(old_root)):
        for name in ("runs.csv", "metrics.csv"):
            po, pn = os.path.join(old_root, case, name), os.path.join(new_root, case, name)
            if not (os.path.exists(po) and os.path.exists(pn)):
                continue
            old, new = read(po), read(pn)
            r = compare(old, new)
            if r is None:
                print(f"{case}/{name}: row counts differ ({len(old)} vs {len(new)})")
                bad = True
                continue
            rows, worst, decisions = r
            if rows == 0:
                continue
            cols = ", ".join(f"{k} {v:.1e}" for k, v in sorted(worst.items()))
            dec = ", ".join(f"{k} ×{v}" for k, v in sorted(decisions.items()))
            print(f"{case}/{name}: {rows}/{len(old)} rows differ; {cols}" + (f"; DECISIONS {dec}" if dec else ""))
            bad |= bool(decisions)
    sys.exit(1 if bad else 0)


main()

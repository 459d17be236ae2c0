#!/usr/bin/env python3
"""Max |a - b| per column between two run directories' master.csv and slave.csv.

    python3 deploy/bench/compare_logs.py RUN_A RUN_B [--tol 1e-9]

Prints one line per file and column, then the first step where any column of either log
differs by more than --tol (exit status 1 if there is one). NaN equals NaN.
"""
import argparse
import sys
from pathlib import Path

import numpy as np


def load(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, data


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--tol", type=float, default=1e-9)
    args = ap.parse_args()
    worst_step = None
    for name in ("master.csv", "slave.csv"):
        ha, da = load(args.a / name)
        hb, db = load(args.b / name)
        if ha != hb or da.shape != db.shape:
            sys.exit(f"{name}: different columns or shapes: {ha} {da.shape} vs {hb} {db.shape}")
        both_nan = np.isnan(da) & np.isnan(db)
        diff = np.where(both_nan, 0.0, np.abs(da - db))
        diff = np.where(np.isnan(diff), np.inf, diff)
        print(f"{name}: max abs diff per column")
        for j, col in enumerate(ha):
            i = int(np.argmax(diff[:, j]))
            print(f"  {col:>9} {diff[i, j]:.3e}  (row {i}, t={da[i, 0]:.3f})")
        bad = np.nonzero((diff > args.tol).any(axis=1))[0]
        if bad.size:
            i = int(bad[0])
            cols = [ha[j] for j in np.nonzero(diff[i] > args.tol)[0]]
            print(f"  first row above tol {args.tol:g}: {i} (t={da[i, 0]:.3f}) in {cols}")
            worst_step = i if worst_step is None else min(worst_step, i)
        else:
            print(f"  all within tol {args.tol:g}")
    sys.exit(1 if worst_step is not None else 0)


if __name__ == "__main__":
    main()

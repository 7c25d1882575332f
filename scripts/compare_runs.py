"""Compares two runs' report JSON files (and, optionally, their ``--log`` .npz
files) number by number.

    python scripts/compare_runs.py BEFORE.json AFTER.json [BEFORE.npz AFTER.npz]

Two numbers agree within a relative 1e-9 plus an absolute tolerance by unit,
read from the key's suffix: 1e-9 m, 1e-6 N (and N s, N m), 1e-9 rad, 1e-6 s;
1e-9 for the rest. The wall time, the real-time factor and the LCM link's
wall_timing are not compared.
Prints every disagreement and exits 1 if there is any.
"""

from __future__ import annotations

import json
import math
import sys
from fnmatch import fnmatchcase

import numpy as np

RELATIVE = 1e-9
IGNORED = {"wall_time_s", "realtime_factor", "wall_timing"}
# Keys a later report may have that an earlier one lacks (docs/architecture.md,
# "The stage catalogue"): the fault counts of stages whose fault is now wired,
# and each contact body's largest lifts (patterns, as fnmatch reads them).
NEW_KEYS = {"faults.stage_fault_samples.trunk_orientation",
            "faults.stage_fault_samples.upper_body_strategy",
            "contact_bodies.*.max_lift_m", "contact_bodies.*.max_point_lift_m"}
# (suffix, absolute tolerance); the first suffix that matches counts.
REPORT_UNITS = (("_Ns", 1e-6), ("_N", 1e-6), ("_m", 1e-9), ("_rad", 1e-9),
                ("_deg", math.degrees(1e-9)), ("_s", 1e-6))
# (column prefix, absolute tolerance) of the log's columns.
LOG_UNITS = (("fz_", 1e-6), ("point_fz_", 1e-6), ("tau.", 1e-6), ("push", 1e-6), ("t", 1e-6))


def report_tolerance(key: str) -> float:
    return next((tol for suffix, tol in REPORT_UNITS if key.endswith(suffix)), 1e-9)


def compare_reports(a, b, key: str = "", path: str = "") -> list[str]:
    """Every disagreement between two report values, by its path."""
    if isinstance(a, dict) and isinstance(b, dict):
        only = {k for k in set(a) ^ set(b)
                if not (k in b and any(fnmatchcase(f"{path}.{k}" if path else k, pattern)
                                       for pattern in NEW_KEYS))}
        problems = [f"{path}: keys {sorted(only)} in one report only"] if only else []
        for k in sorted(set(a) & set(b)):
            if k not in IGNORED:
                problems += compare_reports(a[k], b[k], k, f"{path}.{k}" if path else k)
        return problems
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} against {len(b)} entries"]
        return [p for i, (x, y) in enumerate(zip(a, b, strict=True))
                for p in compare_reports(x, y, key, f"{path}[{i}]")]
    if isinstance(a, bool) or isinstance(b, bool) or not (
            isinstance(a, (int, float)) and isinstance(b, (int, float))):
        return [] if a == b else [f"{path}: {a!r} against {b!r}"]
    if math.isnan(a) and math.isnan(b):
        return []
    bound = RELATIVE * max(abs(a), abs(b)) + report_tolerance(key)
    return [] if abs(a - b) <= bound else [f"{path}: {a!r} against {b!r} (bound {bound:.3g})"]


def compare_logs(path_a: str, path_b: str) -> list[str]:
    with np.load(path_a) as a, np.load(path_b) as b:
        names_a, names_b = set(a.files) - {"meta"}, set(b.files) - {"meta"}
        problems = [f"log: columns {sorted(names_a ^ names_b)} in one log only"] \
            if names_a != names_b else []
        for name in sorted(names_a & names_b):
            x, y = a[name], b[name]
            if x.shape != y.shape:
                problems.append(f"log {name}: shape {x.shape} against {y.shape}")
                continue
            tol = next((t for prefix, t in LOG_UNITS if name.startswith(prefix)), 1e-9)
            bound = RELATIVE * np.maximum(abs(x), abs(y)) + tol
            bad = ~((abs(x - y) <= bound) | (np.isnan(x) & np.isnan(y)))
            if bad.any():
                problems.append(f"log {name}: {int(bad.sum())} samples differ, the largest "
                                f"by {np.nanmax(abs(x - y)[bad]):.3g}")
        return problems


def main(argv: list[str]) -> int:
    if len(argv) not in (2, 4):
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    with open(argv[0]) as fa, open(argv[1]) as fb:
        problems = compare_reports(json.load(fa), json.load(fb))
    if len(argv) == 4:
        problems += compare_logs(argv[2], argv[3])
    for problem in problems:
        print(problem)
    print(f"{len(problems)} disagreements")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

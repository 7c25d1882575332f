"""Compare the contact-force allocation against the same code at another commit.

    python benchmarks/allocation_equivalence.py --against REV [--problems FILE.npz] [-n N]

Loads ``systems/allocation.py`` as it was at commit ``REV`` (a single module
there, importing only numpy) and runs it beside the present
``pseudo_inverse_allocation`` and ``feasible_allocation`` on the problems of
``FILE.npz`` (written by ``record_allocation_problems.py``) and on ``N``
random problems: scattered, collinear, coincident and duplicated points, two
feet with corners and edge midpoints in random poses, CoPs inside, outside,
on segments between points and at points, ``f_zP`` of either sign, optional
weights and fixed points. Prints, per set, how many calls agree bit for bit
and the largest difference (forces relative to ``|f_P|``, CoPs relative to
the support's extent; the present ``feasible_allocation`` without its yaw
row, which the earlier code did not have); exits with status 1 if any kind differs or any
difference exceeds 1e-12. Invalid inputs must raise the same errors.

With ``--time R`` it also times both versions per call, interleaved on the
same problems (R passes, the order alternating), and prints the medians and
their ratio: a before/after comparison that shares whatever load the
machine has.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import types
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from systems.allocation.closed_form import pseudo_inverse_allocation  # noqa: E402
from systems.allocation.feasible import feasible_allocation  # noqa: E402

TOLERANCE = 1e-12
FOOT_LENGTH = 0.22
FOOT_WIDTH = 0.10

Problem = tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray | None, dict | None]


def load_module_at(rev: str, path: str = "systems/allocation.py") -> types.ModuleType:
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"], check=True,
                            capture_output=True, text=True).stdout
    module = types.ModuleType("allocation_at_" + rev.replace("/", "_"))
    sys.modules[module.__name__] = module
    exec(compile(source, f"{rev}:{path}", "exec"), module.__dict__)  # noqa: S102
    return module


def random_points(rng: np.random.Generator) -> np.ndarray:
    geometry = rng.choice(("scattered", "collinear", "one_location", "duplicates", "feet",
                           "feet_subset", "feet_axis_aligned"))
    k = int(rng.integers(2, 17))
    if geometry == "scattered":
        return rng.uniform(-0.3, 0.3, (k, 2))
    if geometry == "collinear":
        u = rng.normal(size=2) if rng.random() < 0.5 else np.eye(2)[rng.integers(2)]
        return rng.uniform(-1, 1, 2) + np.outer(rng.uniform(-0.3, 0.3, k), u / np.linalg.norm(u))
    if geometry == "one_location":
        return np.tile(rng.uniform(-1, 1, 2), (int(rng.integers(1, 17)), 1))
    if geometry == "duplicates":
        p = rng.uniform(-0.3, 0.3, (k, 2))
        p[k // 2:] = p[0]
        return p
    base = []
    for cy in (1.0, -1.0):
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1), (1, 0), (-1, 0), (0, 1), (0, -1)):
            base.append((sx * FOOT_LENGTH / 2, cy * rng.uniform(0.06, 0.15) + sy * FOOT_WIDTH / 2))
    base = np.array(base)
    k = max(k, 3)
    sel = rng.choice(16, size=k, replace=False) if geometry == "feet_subset" else np.arange(k)
    if geometry == "feet_axis_aligned":
        return base[sel]
    th = rng.uniform(-np.pi, np.pi)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return base[sel] @ R.T + rng.uniform(-2, 2, 2)


def random_problems(n: int, rng: np.random.Generator) -> Iterator[Problem]:
    for _ in range(n):
        p = random_points(rng)
        k = len(p)
        f_z = -rng.uniform(1.0, 2000.0) if rng.random() < 0.95 else rng.choice((0.0, 50.0))
        horizontal = rng.choice((0.0, 0.2, 1.5))
        f_P = np.array([*(rng.uniform(-1, 1, 2) * horizontal * max(abs(f_z), 100.0)), f_z])
        mode = rng.choice(("around", "far", "inside", "on_segment", "at_point"))
        if mode == "around":
            r_P = p.mean(axis=0) + rng.uniform(-0.3, 0.3, 2)
        elif mode == "far":
            r_P = p.mean(axis=0) + rng.uniform(-3.0, 3.0, 2)
        elif mode == "inside":
            r_P = rng.dirichlet(np.full(k, 0.3)) @ p
        else:
            i, j = rng.integers(0, k, 2)
            t = 0.0 if mode == "at_point" else (0.5 if rng.random() < 0.5 else rng.random())
            r_P = (1 - t) * p[i] + t * p[j]
        mu = float(rng.uniform(0.2, 1.5))
        weights = rng.uniform(0.2, 5.0, k) if rng.random() < 0.5 else None
        fixed = None
        if k >= 2 and rng.random() < 0.3:
            chosen = rng.choice(k, size=int(rng.integers(1, k)), replace=False)
            fixed = {}
            for j in chosen:
                fz = f_P[2] * rng.uniform(0.0, 0.3) / len(chosen)
                fixed[int(j)] = np.array([*(rng.uniform(-0.5, 0.5, 2) * mu * abs(fz)), fz])
        yield p, f_P, r_P, mu, weights, fixed


def recorded_problems(path: str, mu: float) -> Iterator[Problem]:
    data = np.load(path)
    for p, f, r in zip(data["p_xy"], data["f_P"], data["r_P"], strict=True):
        yield p, f, r, mu, None, None


class Tally:
    def __init__(self) -> None:
        self.calls = 0
        self.identical = 0
        self.max_force = 0.0
        self.max_cop = 0.0
        self.kind_mismatches = 0
        self.worst: Problem | None = None  # the first beyond TOLERANCE

    def add(self, old, new, problem: Problem) -> None:
        p, f_P = problem[0], problem[1]
        force_scale = max(float(np.linalg.norm(f_P)), 1e-300)
        length = max(float(np.ptp(p, axis=0).max()), float(np.abs(p).max()), 1e-300)
        self.calls += 1
        old_arrays = old if isinstance(old, tuple) else (old,)
        new_arrays = new if isinstance(new, tuple) else (new,)
        same = all(np.array_equal(a, b) and np.asarray(a).dtype == np.asarray(b).dtype
                   for a, b in zip(old_arrays, new_arrays, strict=True))
        self.identical += same
        kind_differs = False
        if isinstance(old, tuple):
            kind_differs = int(old.kind) != int(new.kind)
            self.kind_mismatches += kind_differs
            force = max(np.abs(old.f_S - new.f_S).max(), np.abs(old.f_P - new.f_P).max(),
                        abs(old.min_closed_form_fz - new.min_closed_form_fz)) / force_scale
            cop = np.abs(old.r_P - new.r_P).max() / length
        else:
            force = np.abs(old - new).max() / force_scale
            cop = 0.0
        if self.worst is None and (kind_differs or max(force, cop) > TOLERANCE):
            self.worst = problem
        self.max_force = max(self.max_force, force)
        self.max_cop = max(self.max_cop, cop)

    def ok(self) -> bool:
        return self.kind_mismatches == 0 and max(self.max_force, self.max_cop) <= TOLERANCE

    def line(self, name: str) -> str:
        return (f"{name:<40} {self.calls:>7} calls, {self.identical:>7} bit-identical, "
                f"max force diff {self.max_force:.1e} |f_P|, max CoP diff {self.max_cop:.1e} "
                f"(extent), kind mismatches {self.kind_mismatches}")


def compare(problems: Iterator[Problem], old: types.ModuleType) -> dict[str, Tally]:
    tallies = {"pseudo_inverse_allocation": Tally(), "feasible_allocation": Tally()}
    for problem in problems:
        p, f_P, r_P, mu, weights, fixed = problem
        tallies["pseudo_inverse_allocation"].add(
            old.pseudo_inverse_allocation(p, f_P, r_P, weights, fixed=fixed),
            pseudo_inverse_allocation(p, f_P, r_P, weights, fixed=fixed), problem)
        tallies["feasible_allocation"].add(
            old.feasible_allocation(p, f_P, r_P, mu, weights, fixed=fixed),
            feasible_allocation(p, f_P, r_P, mu, weights, fixed=fixed, yaw_row=False), problem)
    return tallies


def paired_times(problems: list[Problem], old: types.ModuleType,
                 repeats: int) -> dict[str, tuple[float, float]]:
    """Median per-call microseconds (before, now) of both functions."""
    pairs = {
        "pseudo_inverse_allocation": (
            lambda p, f, r, mu, w, fx: old.pseudo_inverse_allocation(p, f, r, w, fixed=fx),
            lambda p, f, r, mu, w, fx: pseudo_inverse_allocation(p, f, r, w, fixed=fx)),
        "feasible_allocation": (
            lambda p, f, r, mu, w, fx: old.feasible_allocation(p, f, r, mu, w, fixed=fx),
            lambda p, f, r, mu, w, fx: feasible_allocation(p, f, r, mu, w, fixed=fx,
                                                           yaw_row=False)),
    }
    clock = time.perf_counter_ns
    out = {}
    for name, (before_fn, now_fn) in pairs.items():
        before: list[int] = []
        now: list[int] = []
        for rep in range(repeats):
            first, second = ((before_fn, before), (now_fn, now))[:: 1 if rep % 2 else -1]
            for problem in problems:
                for fn, store in (first, second):
                    t0 = clock()
                    fn(*problem)
                    store.append(clock() - t0)
        out[name] = (float(np.median(before)) * 1e-3, float(np.median(now)) * 1e-3)
    return out


def error_of(fn: Callable, *args, **kwargs) -> str:
    try:
        fn(*args, **kwargs)
    except Exception as e:  # noqa: BLE001 (the point is to compare any error)
        return f"{type(e).__name__}: {e}"
    return "no error"


def compare_errors(old: types.ModuleType) -> list[str]:
    p = np.zeros((3, 2))
    p[1, 0] = p[2, 1] = 0.1
    f, r = np.array([0.0, 0.0, -10.0]), np.zeros(2)
    cases = [((np.zeros(3), f, r), {}), ((np.zeros((0, 2)), f, r), {}),
             ((p, f[:2], r), {}), ((p, f, np.zeros(3)), {}),
             ((p, f, r), {"weights": np.ones(2)}), ((p, f, r), {"weights": -np.ones(3)}),
             ((p, f, r), {"fixed": {3: f}}), ((p, f, r), {"fixed": {j: f for j in range(3)}}),
             ((p, f, r), {"fixed": {0: f[:2]}})]
    mismatches = []
    for args, kwargs in cases:
        for name, extra in (("pseudo_inverse_allocation", ()), ("feasible_allocation", (0.5,))):
            weights = kwargs.get("weights")
            fixed = kwargs.get("fixed")
            before = error_of(getattr(old, name), *args, *extra, weights, fixed=fixed)
            now_fn = pseudo_inverse_allocation if not extra else feasible_allocation
            now = error_of(now_fn, *args, *extra, weights, fixed=fixed)
            if before != now:
                mismatches.append(f"{name}: {before!r} != {now!r}")
    return mismatches


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", required=True, help="commit holding systems/allocation.py")
    parser.add_argument("--problems", help="npz with p_xy (N,k,2), f_P (N,3), r_P (N,2)")
    parser.add_argument("--mu", type=float, default=0.6, help="friction, recorded problems")
    parser.add_argument("-n", type=int, default=20000, help="random problems")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time", type=int, default=0, metavar="R",
                        help="also time both versions, R interleaved passes")
    args = parser.parse_args()
    old = load_module_at(args.against)
    problem_sets = {}
    if args.problems:
        problem_sets[args.problems] = list(recorded_problems(args.problems, args.mu))
    problem_sets[f"{args.n} random problems (seed {args.seed})"] = list(
        random_problems(args.n, np.random.default_rng(args.seed)))
    ok = True
    for name, problems in problem_sets.items():
        print(name)
        for fn, tally in compare(iter(problems), old).items():
            print("  " + tally.line(fn))
            ok &= tally.ok()
            if not tally.ok():
                print(f"    a problem beyond {TOLERANCE:g}: {tally.worst}")
        if args.time:
            for fn, (before, now) in paired_times(problems, old, args.time).items():
                print(f"  {fn:<40} median per call: {args.against[:10]} {before:.2f} us, "
                      f"now {now:.2f} us, ratio {now / before:.3f}")
    errors = compare_errors(old)
    print(f"invalid inputs: {'same errors' if not errors else '; '.join(errors)}")
    ok &= not errors
    print("equivalent" if ok else "NOT equivalent")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()

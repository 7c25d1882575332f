"""Time the contact-force allocation per call.

    python benchmarks/allocation_benchmark.py [--problems FILE.npz] [--mu MU]
        [--yaw-samples N]

Compares ``feasible_allocation`` (with the yaw row, its default, and without
it), ``pseudo_inverse_allocation`` and the same lexicographic problem, (V)
then (H) with the yaw row, built with pydrake's MathematicalProgram and solved
by Clarabel, on (a) problems where the paper's closed form is feasible and
(b) problems where it is not. Then the yaw moment each leaves about the
vertical through the CoP, on ``--yaw-samples`` random problems. Without
``--problems`` the problems are random desired CoPs and GAFs for two feet of
0.22 x 0.10 m with centres 0.2 m apart carrying m = 93.7 kg; with it,
``FILE.npz`` holds ``p_xy (N, k, 2)``, ``f_P (N, 3)`` and ``r_P (N, 2)``
recorded from a simulation.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from systems.allocation.closed_form import pseudo_inverse_allocation
from systems.allocation.feasible import AllocationKind, feasible_allocation
from systems.allocation.reference import reference_allocation
from systems.allocation.yaw import yaw_moment

MASS = 93.7
G = 9.81


def two_feet(length: float = 0.22, width: float = 0.10, separation: float = 0.2) -> np.ndarray:
    points = []
    for cy in (separation / 2, -separation / 2):
        for sx in (0.5, -0.5):
            for sy in (0.5, -0.5):
                points.append((sx * length, cy + sy * width))
    return np.array(points)


def random_problems(n: int, mu: float, closed_form_feasible: bool,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n two-feet problems with the CoP in the support rectangle whose closed
    form is (or is not) feasible."""
    p = two_feet()
    lo, hi = p.min(axis=0), p.max(axis=0)
    ps, fs, rs = [], [], []
    while len(fs) < n:
        r_P = rng.uniform(lo, hi)
        f_P = np.array([*rng.uniform(-0.15, 0.15, 2) * MASS * G, -MASS * G * rng.uniform(0.8, 1.2)])
        kind = feasible_allocation(p, f_P, r_P, mu, yaw_row=False).kind
        if (kind == AllocationKind.CLOSED_FORM) == closed_form_feasible:
            ps.append(p)
            fs.append(f_P)
            rs.append(r_P)
    return np.array(ps), np.array(fs), np.array(rs)


def qp_allocation(p_xy: np.ndarray, f_P: np.ndarray, r_P: np.ndarray, mu: float) -> np.ndarray:
    """(V) then (H) with the yaw row (zero yaw) as two QPs built with
    MathematicalProgram and solved by Clarabel (r_P must be producible)."""
    return reference_allocation(p_xy, f_P, r_P, mu, yaw=0.0)


def feasible_without_yaw_row(p_xy: np.ndarray, f_P: np.ndarray, r_P: np.ndarray,
                             mu: float) -> object:
    return feasible_allocation(p_xy, f_P, r_P, mu, yaw_row=False)


def yaw_left(n: int, mu: float, rng: np.random.Generator) -> None:
    """Prints the yaw moment about the vertical through the CoP each method
    leaves on n random problems: CoP uniform in the two feet's rectangle,
    |f_x|, |f_y| <= 0.15 m g uniform, f_z = -m g."""
    p = two_feet()
    lo, hi = p.min(axis=0), p.max(axis=0)
    methods = {
        "feasible_allocation": lambda f, r: feasible_allocation(p, f, r, mu).f_S,
        "feasible_allocation, yaw_row=False": lambda f, r: feasible_without_yaw_row(
            p, f, r, mu).f_S,
        "pseudo_inverse_allocation": lambda f, r: pseudo_inverse_allocation(p, f, r),
    }
    left: dict[str, list[float]] = {name: [] for name in methods}
    for _ in range(n):
        r_P = rng.uniform(lo, hi)
        f_P = np.array([*rng.uniform(-0.15, 0.15, 2) * MASS * G, -MASS * G])
        for name, method in methods.items():
            left[name].append(abs(yaw_moment(p, method(f_P, r_P), r_P)))
    print(f"\nyaw moment about the vertical through the CoP, {n} random problems "
          f"(f_z = -m g, mu = {mu}), |M_z| in N m:")
    for name, values in left.items():
        print(f"  {name:<36} median {np.median(values):.3g}   max {np.max(values):.3g}")


def per_call_us(fn, problems: list[tuple], repeats: int) -> np.ndarray:
    times = []
    for _ in range(repeats):
        for args in problems:
            t0 = time.perf_counter_ns()
            fn(*args)
            times.append(time.perf_counter_ns() - t0)
    return np.array(times) * 1e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", help="npz with p_xy (N,k,2), f_P (N,3), r_P (N,2)")
    parser.add_argument("--mu", type=float, default=0.6, help="friction coefficient")
    parser.add_argument("-n", type=int, default=400, help="random problems per group")
    parser.add_argument("--repeats", type=int, default=10, help="timing passes (fast methods)")
    parser.add_argument("--qp-problems", type=int, default=100,
                        help="problems per group timed through MathematicalProgram")
    parser.add_argument("--yaw-samples", type=int, default=5000,
                        help="random problems for the yaw moment left (0: skip)")
    args = parser.parse_args()
    mu = args.mu
    rng = np.random.default_rng(0)

    if args.problems:
        data = np.load(args.problems)
        p_all, f_all, r_all = data["p_xy"], data["f_P"], data["r_P"]
        kinds = np.array([feasible_allocation(p, f, r, mu, yaw_row=False).kind
                          for p, f, r in zip(p_all, f_all, r_all, strict=True)])
        groups = {
            "closed form feasible": np.flatnonzero(kinds == AllocationKind.CLOSED_FORM),
            "closed form infeasible": np.flatnonzero(kinds != AllocationKind.CLOSED_FORM),
        }
        groups["all ticks"] = np.arange(len(f_all))  # the median over the whole run
        sets = {name: (p_all[i], f_all[i], r_all[i]) for name, i in groups.items()}
        source = f"{args.problems}: {len(f_all)} ticks, {p_all.shape[1]} contact points"
    else:
        sets = {
            "closed form feasible": random_problems(args.n, mu, True, rng),
            "closed form infeasible": random_problems(args.n, mu, False, rng),
        }
        source = (f"two feet 0.22 x 0.10 m, centres 0.2 m apart, m = {MASS} kg, "
                  f"random CoP in the support rectangle, |f_x|, |f_y| <= 0.15 m g")
    print(source)
    print(f"mu = {mu}; per-call times in microseconds (median / p90)\n")

    rows: dict[str, dict[str, tuple[float, float]]] = {}
    notes: dict[str, str] = {}
    for name, (ps, fs, rs) in sets.items():
        if len(fs) == 0:
            continue
        feasible_args = [(p, f, r, mu) for p, f, r in zip(ps, fs, rs, strict=True)]
        pinv_args = [(p, f, r) for p, f, r in zip(ps, fs, rs, strict=True)]
        # The QP is posed at the CoP actually producible (the request unless
        # it lies outside the support hull).
        qp_args = [(p, f, feasible_allocation(p, f, r, mu).r_P, mu)
                   for p, f, r, _ in feasible_args[: args.qp_problems]]
        results = {
            "feasible_allocation": per_call_us(feasible_allocation, feasible_args, args.repeats),
            "feasible_allocation, yaw_row=False": per_call_us(feasible_without_yaw_row,
                                                              feasible_args, args.repeats),
            "pseudo_inverse_allocation": per_call_us(pseudo_inverse_allocation, pinv_args,
                                                     args.repeats),
            "MathematicalProgram + Clarabel": per_call_us(qp_allocation, qp_args, 1),
        }
        for method, t in results.items():
            rows.setdefault(method, {})[name] = (np.median(t), np.percentile(t, 90))
        err = max(
            np.abs(feasible_allocation(*a).f_S - qp_allocation(*b)).max() / np.linalg.norm(a[1])
            for a, b in zip(feasible_args, qp_args, strict=False)
        )
        kinds = [feasible_allocation(*a).kind for a in feasible_args]
        counts = ", ".join(f"{k.name} {kinds.count(k)}" for k in AllocationKind if k in kinds)
        notes[name] = f"{len(fs)} problems ({counts}); max |f - f_QP| / |f_P| = {err:.1e}"

    names = list(notes)
    ratio_label = "speed-up (QP / feasible, median)"
    width = max(len(ratio_label), *(len(m) for m in rows)) + 2
    cell = 26
    print(f"{'method':<{width}}" + "".join(f"{n:>{cell}}" for n in names))
    for method, cols in rows.items():
        cells = "".join(f"{f'{cols[n][0]:.1f} / {cols[n][1]:.1f}':>{cell}}" for n in names)
        print(f"{method:<{width}}{cells}")
    qp, fast = rows["MathematicalProgram + Clarabel"], rows["feasible_allocation"]
    ratios = "".join(f"{f'{qp[n][0] / fast[n][0]:.0f}x':>{cell}}" for n in names)
    print(f"{ratio_label:<{width}}{ratios}")
    print()
    for n in names:
        print(f"{n}: {notes[n]}")
    if args.yaw_samples:
        yaw_left(args.yaw_samples, mu, rng)


if __name__ == "__main__":
    main()

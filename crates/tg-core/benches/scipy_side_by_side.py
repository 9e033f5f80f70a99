"""Times scipy on the problems of the `metrics` criterion bench, for side-by-side ratios.

    cargo bench -p tg-core --bench metrics      # writes target/tgrasp-bench/metrics_problems.json
    python crates/tg-core/benches/scipy_side_by_side.py [target/tgrasp-bench/metrics_problems.json]

For every problem (a real force-closure Barrett grasp with one use location, the input
format of tests/scipy_check.py) it times, averaged over all problems like the bench:

* scipy.spatial.ConvexHull on the edge wrenches plus epsilon from its facet offsets
  (the bench's `wrench_hull_qhull_only` and `epsilon_closure_lp_and_hull`), with scipy's
  default options (exact merging) and with `QJ` (joggle, the option tg-core and GraspIt!
  use);
* the six E_h LPs with scipy.optimize.linprog (HiGHS), the matrices built beforehand so
  only the solver calls are timed (`e_h_six_lps`);
* E_i and U_tau the same way (`e_i_lp`, `u_tau_lp`), and their sum (the LP part of
  `use_metrics_e_i_u_tau_delta_u_g_tasks`).

The LPs are the thesis' form of tests/scipy_check.py (8 tangential components and a
normal force per contact); values are checked against that script's `grasp_lp`.
"""

import json
import math
import os
import sys
import time

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
import scipy_check  # noqa: E402  (the independent formulation of the checks)


def build(case, fixed, variable, cap, objective):
    """The arguments of linprog for scipy_check.grasp_lp's problem, without solving."""
    contacts = case["contacts"]
    com = case["com"]
    nc = len(contacts)
    nv = len(variable)
    n = 9 * nc + nv
    a_eq = np.zeros((6, n))
    a_ub = np.zeros((nc, n))
    bounds = []
    c = np.zeros(n)
    for i, ct in enumerate(contacts):
        p, nrm, u, v, mu = ct["p"], np.array(ct["n"]), np.array(ct["u"]), np.array(ct["v"]), ct["mu"]
        for j in range(8):
            th = j * 2 * math.pi / 8
            a_eq[:, 9 * i + j] = scipy_check.wrench(p, math.cos(th) * u + math.sin(th) * v, com)
            bounds.append((0, None))
        a_eq[:, 9 * i + 8] = scipy_check.wrench(p, nrm, com)
        bounds.append((0, cap))
        a_ub[i, 9 * i : 9 * i + 8] = 1.0
        a_ub[i, 9 * i + 8] = -mu
        if objective == "min_normal":
            c[9 * i + 8] = 1.0
    for k, w in enumerate(variable):
        a_eq[:, 9 * nc + k] = w
        bounds.append((0, None))
    if objective == "max_w0":
        c[9 * nc] = -1.0
    b_eq = -np.asarray(fixed, dtype=float)
    return dict(c=c, A_ub=a_ub, b_ub=np.zeros(nc), A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")


def problems_of(case, physics):
    eh = [
        build(case, np.concatenate([np.array(g, float), np.zeros(3)]), [], None, "min_normal")
        for g in scipy_check.GRAVITY
    ]
    pu, nu = np.array(case["use_point"]), np.array(case["use_normal"])
    nu = nu / np.linalg.norm(nu)
    reaction = scipy_check.wrench(pu, -nu, case["com"])
    zg = np.array(case["approach"])
    zg = zg / np.linalg.norm(zg)
    torque = case["inertia"] * physics["alpha"] * zg
    ei = build(case, np.concatenate([np.zeros(3), torque]), [reaction], None, "min_normal")
    weight = case["mass"] * physics["g"] * nu
    ut = build(case, np.concatenate([weight, np.zeros(3)]), [reaction], physics["f_max"], "max_w0")
    return eh, ei, ut


def per_problem_us(fn, items, min_seconds=2.0):
    """Mean seconds per item of fn over all items, repeated until min_seconds passed, in us."""
    reps, start = 0, time.perf_counter()
    while True:
        for it in items:
            fn(it)
        reps += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_seconds:
            return 1e6 * elapsed / (reps * len(items))


def hull_eps(edges):
    hull = ConvexHull(edges)
    off = hull.equations[:, -1]
    return float(np.min(-off)) if np.all(off < 0) else -1.0


def main():
    default = os.path.join("target", "tgrasp-bench", "metrics_problems.json")
    path = sys.argv[1] if len(sys.argv) > 1 else default
    with open(path) as f:
        data = json.load(f)
    cases, physics = data["cases"], data["physics"]
    built = [problems_of(c, physics) for c in cases]
    # The prebuilt problems are scipy_check's: same optimum.
    for case, (eh, _, _) in zip(cases, built, strict=True):
        fixed = np.concatenate([np.array(scipy_check.GRAVITY[0], float), np.zeros(3)])
        ref = scipy_check.grasp_lp(case, fixed, [], None, "min_normal")
        res = linprog(**eh[0])
        assert res.status == 0 and abs(res.fun - ref[0]) <= 1e-9 * max(1.0, abs(ref[0])), (res.fun, ref)
    edges = [np.asarray(c["edges"], float) for c in cases]
    contacts = sum(len(c["contacts"]) for c in cases) / len(cases)
    version = __import__("scipy").__version__
    print(f"{len(cases)} problems, {contacts:.1f} contacts on average, scipy {version}")
    rows = [
        ("wrench_hull (ConvexHull)", per_problem_us(lambda e: ConvexHull(e), edges)),
        ("wrench_hull (ConvexHull, QJ)", per_problem_us(lambda e: ConvexHull(e, qhull_options="QJ"), edges)),
        ("epsilon (ConvexHull + offsets)", per_problem_us(hull_eps, edges)),
        ("e_h_six_lps (6 x linprog)", per_problem_us(lambda b: [linprog(**p) for p in b[0]], built)),
        ("e_i_lp (linprog)", per_problem_us(lambda b: linprog(**b[1]), built)),
        ("u_tau_lp (linprog)", per_problem_us(lambda b: linprog(**b[2]), built)),
    ]
    rows.append(("e_i + u_tau (2 x linprog)", rows[4][1] + rows[5][1]))
    for name, us in rows:
        print(f"{name:<34} {us:10.1f} us")


if __name__ == "__main__":
    main()

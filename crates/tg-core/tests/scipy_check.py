"""Independent check of tg-core's epsilon and grasp LPs with scipy.

Run by the Rust test `metrics::tests::scipy_agrees_on_random_contact_sets` when the
environment variable TGRASP_PYTHON names a Python with numpy and scipy:

    python scipy_check.py CASES.json  > RESULTS.json

For every case it computes, with nothing from tg-core but the contact data:

* epsilon and the hull volume with scipy.spatial.ConvexHull (qhull) over the given
  edge wrenches: epsilon = min over facets of -offset when every offset is negative
  (the origin strictly inside), else -1; a qhull error gives -1 and volume 0;
* E_h (6 gravity directions), E_i and U_tau with scipy.optimize.linprog (HiGHS),
  written in the thesis' own variables (section 5.3.3.2): per contact 8 tangential
  components t_ij >= 0 along d_j = cos(j 45deg) u + sin(j 45deg) v, a normal
  component 0 <= n_i <= tau_N, sum_j t_ij <= mu n_i, variable wrench weights w_l >= 0,
  and sum_i M_i [t_i; n_i] + sum W-bar + sum W_l w_l = 0.

Values that are not finite are written as the strings "inf", "-inf" or "nan".
"""

import json
import math
import sys

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

GRAVITY = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]


def number(x):
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return float(x)


def hull_metrics(edges):
    """epsilon and volume from scipy's exact hull; where exact qhull gives up on a
    precision error, from its joggled hull ('QJ', GraspIt!'s option), as tg-core does."""
    pts = np.asarray(edges, dtype=float)
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        if np.linalg.matrix_rank(pts - pts.mean(axis=0), tol=1e-9 * np.abs(pts).max()) < 6:
            return -1.0, 0.0
        try:
            hull = ConvexHull(pts, qhull_options="QJ")
        except (QhullError, ValueError):
            return -1.0, 0.0
    offsets = hull.equations[:, -1]
    eps = float(np.min(-offsets)) if np.all(offsets < 0) else -1.0
    return eps, float(hull.volume)


def wrench(point, force, com):
    r = np.asarray(point) - np.asarray(com)
    return np.concatenate([force, np.cross(r, force)])


def grasp_lp(case, fixed, variable, cap, objective):
    """The thesis' general grasp LP. objective: 'min_normal' or 'max_w0'."""
    contacts = case["contacts"]
    com = case["com"]
    nc = len(contacts)
    nv = len(variable)
    n = 9 * nc + nv  # per contact: t_1..t_8, n_i
    a_eq = np.zeros((6, n))
    a_ub = []
    b_ub = []
    bounds = []
    c = np.zeros(n)
    for i, ct in enumerate(contacts):
        p, nrm, u, v, mu = ct["p"], np.array(ct["n"]), np.array(ct["u"]), np.array(ct["v"]), ct["mu"]
        for j in range(8):
            th = j * 2 * math.pi / 8
            d = math.cos(th) * u + math.sin(th) * v
            a_eq[:, 9 * i + j] = wrench(p, d, com)
            bounds.append((0, None))
        a_eq[:, 9 * i + 8] = wrench(p, nrm, com)
        bounds.append((0, cap))
        row = np.zeros(n)
        row[9 * i : 9 * i + 8] = 1.0
        row[9 * i + 8] = -mu
        a_ub.append(row)
        b_ub.append(0.0)
        if objective == "min_normal":
            c[9 * i + 8] = 1.0
    for k, w in enumerate(variable):
        a_eq[:, 9 * nc + k] = w
        bounds.append((0, None))
    if objective == "max_w0":
        c[9 * nc] = -1.0
    b_eq = -np.asarray(fixed, dtype=float)
    if n == 0:
        ok = np.allclose(b_eq, 0)
        if ok:
            return 0.0, "optimal"
        return (math.inf if objective == "min_normal" else -math.inf), "infeasible"
    # HiGHS' default choice now and then stops on numerical difficulties (status 4,
    # about 1 LP in 40000 of the random check): its interior point and then its dual
    # simplex, still HiGHS, decide those.
    for method in ("highs", "highs-ipm", "highs-ds"):
        res = linprog(
            c,
            A_ub=np.array(a_ub) if a_ub else None,
            b_ub=np.array(b_ub) if b_ub else None,
            A_eq=a_eq,
            b_eq=b_eq,
            bounds=bounds,
            method=method,
        )
        if res.status in (0, 2, 3):
            break
    sign = 1.0 if objective == "min_normal" else -1.0
    if res.status == 0:
        return sign * float(res.fun), "optimal"
    if res.status == 2:
        return (math.inf if objective == "min_normal" else -math.inf), "infeasible"
    if res.status == 3:
        return (-math.inf if objective == "min_normal" else math.inf), "unbounded"
    return math.nan, f"failed:{res.status}"


def check(case, physics):
    out = {}
    out["eps"], out["volume"] = hull_metrics(case["edges"])
    e_h = []
    for g in GRAVITY:
        fixed = np.concatenate([np.array(g, dtype=float), np.zeros(3)])
        e_h.append(grasp_lp(case, fixed, [], None, "min_normal"))
    out["e_h"] = e_h
    pu = np.array(case["use_point"])
    nu = np.array(case["use_normal"])
    nu = nu / np.linalg.norm(nu)
    reaction = wrench(pu, -nu, case["com"])
    zg = np.array(case["approach"])
    zg = zg / np.linalg.norm(zg)
    torque = case["inertia"] * physics["alpha"] * zg
    out["e_i"] = grasp_lp(case, np.concatenate([np.zeros(3), torque]), [reaction], None, "min_normal")
    weight = case["mass"] * physics["g"] * nu
    fixed = np.concatenate([weight, np.zeros(3)])
    val, status = grasp_lp(case, fixed, [reaction], physics["f_max"], "max_w0")
    if status == "infeasible":
        val = 0.0  # issue 4: U_tau of an infeasible problem is 0
    out["u_tau"] = (val, status)
    return out


def main():
    with open(sys.argv[1]) as f:
        data = json.load(f)
    results = []
    for case in data["cases"]:
        r = check(case, data["physics"])
        results.append(
            {
                "eps": number(r["eps"]),
                "volume": number(r["volume"]),
                "e_h": [[number(v), s] for v, s in r["e_h"]],
                "e_i": [number(r["e_i"][0]), r["e_i"][1]],
                "u_tau": [number(r["u_tau"][0]), r["u_tau"][1]],
            }
        )
    json.dump({"results": results}, sys.stdout)


if __name__ == "__main__":
    main()

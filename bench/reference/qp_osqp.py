#!/usr/bin/env python3
"""Python/OSQP reference for the linear-MPC QP formulations of dissertation section 5.4.

Usage:
    python3 qp_osqp.py problems.json        # measure the problems in the file, JSON on stdout
    python3 qp_osqp.py --demo [--selfcheck] # build a random stable problem and measure it
    python3 qp_osqp.py --selfcheck          # same as --demo --selfcheck
    python3 qp_osqp.py --demo --size n13    # the n = 13-like size (nx=26, nu=13, T=100, p=5)

See README.md in this folder for the input format and the meaning of every output field.
"""

import os

# Single-threaded BLAS, set before numpy is imported.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import json
import platform
import statistics
import sys
import time

import numpy as np
import scipy
import scipy.linalg
import scipy.sparse as sp
import osqp

try:
    import clarabel
except Exception:  # pragma: no cover - optional dependency
    clarabel = None

FORMULATIONS = (
    "traditional_sparse",
    "traditional_condensed",
    "parameterized_sparse",
    "parameterized_condensed",
)

EPS = 1e-4


# --------------------------------------------------------------------------- helpers


def _version(mod):
    return getattr(mod, "__version__", None)


def _osqp_major():
    try:
        return int(str(osqp.__version__).split(".")[0])
    except Exception:
        return 1


def osqp_settings():
    """eps_abs = eps_rel = 1e-4, cold start, no polishing, quiet (OSQP 0.6 and 1.x names)."""
    s = dict(eps_abs=EPS, eps_rel=EPS, verbose=False)
    if _osqp_major() >= 1:
        s.update(polishing=False, warm_starting=False)
    else:
        s.update(polish=False, warm_start=False)
    return s


def interpolation_matrix(T, p):
    """T x p matrix Phi with u_k = sum_j Phi[k, j] U_j (linear interpolation over p knots)."""
    if p == T:
        return np.eye(T)
    if p == 1:
        return np.ones((T, 1))
    dT = (T - 1) / (p - 1)
    k = np.arange(T)
    idx1 = np.minimum(np.floor(k / dT).astype(int), p - 2)
    c = (k - idx1 * dT) / dT
    Phi = np.zeros((T, p))
    Phi[k, idx1] = 1.0 - c
    Phi[k, idx1 + 1] += c
    return Phi


def problem_arrays(prob):
    nx, nu = int(prob["nx"]), int(prob["nu"])
    d = dict(
        nx=nx,
        nu=nu,
        T=int(prob["T"]),
        p=int(prob["knots"]),
        A=np.asarray(prob["A"], dtype=float).reshape(nx, nx),
        B=np.asarray(prob["B"], dtype=float).reshape(nx, nu),
        w=np.asarray(prob["w"], dtype=float).reshape(nx),
        x0=np.asarray(prob["x0"], dtype=float).reshape(nx),
        xgoal=np.asarray(prob["xgoal"], dtype=float).reshape(nx),
        q=np.asarray(prob["q_diag"], dtype=float).reshape(nx),
        r=np.asarray(prob["r_diag"], dtype=float).reshape(nu),
        qt=np.asarray(prob["qt_diag"], dtype=float).reshape(nx),
        umax=float(prob["umax"]),
    )
    if not (1 <= d["p"] <= d["T"]):
        raise ValueError(f"knots must lie in [1, T], found p={d['p']}, T={d['T']}")
    return d


# --------------------------------------------------------------------------- assembly
#
# Every builder returns (P, q, Ac, l, u) for OSQP's  min 1/2 z'Pz + q'z  s.t. l <= Ac z <= u,
# with P upper triangular CSC.  P and q are those of the dissertation (P = S'Q̄S + R̄,
# q = S'Q̄(v - x̄goal), and the sparse analogues), i.e. the QP objective is J/2 minus a
# constant; the reported J is always recomputed by simulation.


def _sparse_common(d, Bu_map, Rbar, n_in):
    """Sparse formulation with inputs u = Bu_map-applied variables (n_in of them)."""
    nx, T = d["nx"], d["T"]
    A, w, x0, g = d["A"], d["w"], d["x0"], d["xgoal"]
    nX = nx * (T + 1)
    # cost: blockdiag(Q, ..., Q, Qt, Rbar)
    Pdiag_x = np.concatenate([np.tile(d["q"], T), d["qt"]])
    P = sp.block_diag([sp.diags(Pdiag_x), Rbar], format="csc")
    q = np.concatenate([-Pdiag_x * np.tile(g, T + 1), np.zeros(n_in)])
    # dynamics: -x_0 = -x0 ;  A x_k - x_{k+1} + B u_k = -w
    Ax = sp.kron(sp.eye(T + 1), -sp.eye(nx)) + sp.kron(sp.eye(T + 1, k=-1), A)
    Aeq = sp.hstack([Ax, Bu_map], format="csc")
    leq = np.concatenate([-x0, np.tile(-w, T)])
    # input (or knot) bounds
    Aineq = sp.hstack([sp.csc_matrix((n_in, nX)), sp.eye(n_in)], format="csc")
    lineq = np.full(n_in, -d["umax"])
    uineq = np.full(n_in, d["umax"])
    Ac = sp.vstack([Aeq, Aineq], format="csc")
    l = np.concatenate([leq, lineq])
    u = np.concatenate([leq, uineq])
    return sp.triu(P, format="csc"), q, Ac, l, u


def build_traditional_sparse(d):
    nx, nu, T, B = d["nx"], d["nu"], d["T"], d["B"]
    shift = sp.vstack([sp.csc_matrix((1, T)), sp.eye(T)])  # (T+1) x T
    Bu = sp.kron(shift, B)
    Rbar = sp.diags(np.tile(d["r"], T))
    return _sparse_common(d, Bu, Rbar, nu * T)


def build_parameterized_sparse(d):
    nu, T, p, B = d["nu"], d["T"], d["p"], d["B"]
    Phi = interpolation_matrix(T, p)
    shifted = sp.vstack([sp.csc_matrix((1, p)), sp.csc_matrix(Phi)])  # (T+1) x p
    Bu = sp.kron(shifted, B)
    Rbar = sp.kron(sp.csc_matrix(Phi.T @ Phi), sp.diags(d["r"]))
    return _sparse_common(d, Bu, Rbar, nu * p)


def _free_response(d):
    """v = [x_1..x_T] with zero inputs: v_{k+1} = A v_k + w, starting at x0."""
    A, w, T, nx = d["A"], d["w"], d["T"], d["nx"]
    v = np.empty((T, nx))
    x = d["x0"]
    for k in range(T):
        x = A @ x + w
        v[k] = x
    return v.reshape(-1)


def _condensed_common(d, S, Rbar_dense, n_in):
    T, nx = d["T"], d["nx"]
    qbar = np.concatenate([np.tile(d["q"], T - 1), d["qt"]])  # weights of x_1..x_T
    v = _free_response(d)
    SQ = S.T * qbar  # S' Q̄ (Q̄ diagonal)
    P = SQ @ S + Rbar_dense
    q = SQ @ (v - np.tile(d["xgoal"], T))
    Ac = sp.identity(n_in, format="csc")
    l = np.full(n_in, -d["umax"])
    u = np.full(n_in, d["umax"])
    return sp.csc_matrix(np.triu(P)), q, Ac, l, u


def build_traditional_condensed(d):
    A, B, T, nx, nu = d["A"], d["B"], d["T"], d["nx"], d["nu"]
    # powers A^i B, i = 0..T-1
    AiB = np.empty((T, nx, nu))
    AiB[0] = B
    for i in range(1, T):
        AiB[i] = A @ AiB[i - 1]
    # block lower triangular S: block (i, j) = A^{i-j} B for the state x_{i+1}
    S = np.zeros((T * nx, T * nu))
    for j in range(T):
        S[j * nx:, j * nu:(j + 1) * nu] = AiB[: T - j].reshape(-1, nu)
    Rbar = np.diag(np.tile(d["r"], T))
    return _condensed_common(d, S, Rbar, T * nu)


def build_parameterized_condensed(d):
    A, B, T, p, nx, nu = d["A"], d["B"], d["T"], d["p"], d["nx"], d["nu"]
    Phi = interpolation_matrix(T, p)
    # block row k (state x_{k+1}) = A * block row k-1 + B in the proportions Phi[k, :]
    S = np.empty((T * nx, p * nu))
    row = np.zeros((nx, p * nu))
    for k in range(T):
        row = A @ row + np.kron(Phi[k], B)
        S[k * nx:(k + 1) * nx] = row
    Rbar = np.kron(Phi.T @ Phi, np.diag(d["r"]))
    return _condensed_common(d, S, Rbar, p * nu)


BUILDERS = {
    "traditional_sparse": build_traditional_sparse,
    "traditional_condensed": build_traditional_condensed,
    "parameterized_sparse": build_parameterized_sparse,
    "parameterized_condensed": build_parameterized_condensed,
}


def inputs_from_solution(d, formulation, z):
    """The T x nu input sequence u_0..u_{T-1} encoded by a solution vector z."""
    nx, nu, T, p = d["nx"], d["nu"], d["T"], d["p"]
    off = nx * (T + 1) if formulation.endswith("sparse") else 0
    if formulation.startswith("traditional"):
        return np.asarray(z[off:off + nu * T]).reshape(T, nu)
    U = np.asarray(z[off:off + nu * p]).reshape(p, nu)
    return interpolation_matrix(T, p) @ U


def objective(d, useq):
    """J of eq. 5.3 (no 1/2), x_0 term included, by simulating the dynamics."""
    A, B, w, g = d["A"], d["B"], d["w"], d["xgoal"]
    Q, R, Qt = d["q"], d["r"], d["qt"]
    x = d["x0"].copy()
    J = 0.0
    for k in range(d["T"]):
        e = x - g
        J += float(e @ (Q * e) + useq[k] @ (R * useq[k]))
        x = A @ x + B @ useq[k] + w
    e = x - g
    J += float(e @ (Qt * e))
    return J


# --------------------------------------------------------------------------- solvers


def solve_osqp(P, q, Ac, l, u):
    t0 = time.perf_counter()
    solver = osqp.OSQP()
    solver.setup(P, q, Ac, l, u, **osqp_settings())
    res = solver.solve()
    wall = time.perf_counter() - t0
    return res, wall


def solve_clarabel(P, q, Ac, l, u):
    """Same QP with Clarabel: equality rows (l == u) -> zero cone, others split in two."""
    eq = l == u
    ineq = ~eq
    Ac = sp.csr_matrix(Ac)
    Aeq = Ac[eq]
    Ain = Ac[ineq]
    lo, hi = l[ineq], u[ineq]
    has_hi = np.isfinite(hi)
    has_lo = np.isfinite(lo)
    Acl = sp.vstack([Aeq, Ain[has_hi], -Ain[has_lo]], format="csc")
    b = np.concatenate([l[eq], hi[has_hi], -lo[has_lo]])
    cones = []
    if Aeq.shape[0]:
        cones.append(clarabel.ZeroConeT(Aeq.shape[0]))
    n_in = int(has_hi.sum() + has_lo.sum())
    if n_in:
        cones.append(clarabel.NonnegativeConeT(n_in))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(sp.triu(P, format="csc"), q, Acl, b, cones, settings)
    return solver.solve()


def measure_problem(prob, repeats, formulations=FORMULATIONS):
    d = problem_arrays(prob)
    out = []
    for f in formulations:
        build = BUILDERS[f]
        t_asm, t_run, t_wall, t_cla = [], [], [], []
        res = None
        cla = None
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            P, q, Ac, l, u = build(d)
            t_asm.append(time.perf_counter() - t0)
            res, wall = solve_osqp(P, q, Ac, l, u)
            t_wall.append(wall)
            t_run.append(float(res.info.run_time))
            if clarabel is not None:
                cla = solve_clarabel(P, q, Ac, l, u)
                t_cla.append(float(cla.solve_time))
        useq = inputs_from_solution(d, f, res.x)
        entry = {
            "id": prob.get("id"),
            "n": prob.get("n"),
            "T": d["T"],
            "knots": d["p"],
            "formulation": f,
            "n_variables": int(P.shape[0]),
            "n_constraints": int(Ac.shape[0]),
            "assembly_s": statistics.median(t_asm),
            "osqp_run_time_s": statistics.median(t_run),
            "osqp_wall_s": statistics.median(t_wall),
            "clarabel_solve_s": statistics.median(t_cla) if t_cla else None,
            "objective": objective(d, useq) if np.all(np.isfinite(useq)) else None,
            "u0": [float(x) for x in useq[0]],
            "osqp_iterations": int(res.info.iter),
            "status": str(res.info.status),
        }
        if cla is not None:
            cu = inputs_from_solution(d, f, np.asarray(cla.x))
            entry["clarabel_status"] = str(cla.status)
            entry["clarabel_objective"] = objective(d, cu) if np.all(np.isfinite(cu)) else None
        out.append(entry)
    return out


def versions():
    return {
        "python": platform.python_version(),
        "numpy": _version(np),
        "scipy": _version(scipy),
        "osqp": _version(osqp),
        "clarabel": _version(clarabel) if clarabel is not None else None,
    }


# --------------------------------------------------------------------------- demo problems


def _zoh(Ac, Bc, dt):
    """Zero-order-hold discretisation via the augmented matrix exponential."""
    nx, nu = Bc.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx] = Ac
    M[:nx, nx:] = Bc
    E = scipy.linalg.expm(M * dt)
    return E[:nx, :nx], E[:nx, nx:]


def _to_json_problem(n, T, p, A, B, w, x0, xgoal, q, r, umax, qt):
    nx, nu = B.shape
    return {
        "n": n, "T": T, "knots": p, "nx": nx, "nu": nu,
        "A": A.reshape(-1).tolist(), "B": B.reshape(-1).tolist(), "w": w.tolist(),
        "x0": x0.tolist(), "xgoal": xgoal.tolist(), "q_diag": q.tolist(),
        "r_diag": r.tolist(), "umax": float(umax), "qt_diag": qt.tolist(),
    }


def demo_small(rng, T=20, p=5):
    """Two damped double integrators: nx = 4, nu = 2, ZOH with dt = 0.1."""
    dt = 0.1
    Ac = np.zeros((4, 4))
    Ac[0, 2] = Ac[1, 3] = 1.0
    Ac[2, 0], Ac[3, 1] = -0.5, -0.8
    Ac[2, 2], Ac[3, 3] = -0.6, -0.4
    Bc = np.zeros((4, 2))
    Bc[2, 0] = Bc[3, 1] = 1.0
    A, B = _zoh(Ac, Bc, dt)
    w = 0.01 * rng.standard_normal(4)
    x0 = rng.standard_normal(4)
    xgoal = np.array([1.0, -0.5, 0.0, 0.0])
    q = rng.uniform(0.5, 2.0, 4)
    r = rng.uniform(0.05, 0.2, 2)
    qt = 10.0 * q
    return _to_json_problem(2, T, p, A, B, w, x0, xgoal, q, r, 1.0, qt)


def demo_n13(rng, T=100, p=5, n=13):
    """n-link-like size: nx = 2n, nu = n, A = expm(dt*[[0, I], [-K, -D]]), dt = 0.01."""
    dt = 0.01
    M = rng.standard_normal((n, n))
    K = M @ M.T / n + np.eye(n)
    M = rng.standard_normal((n, n))
    D = 0.5 * (M @ M.T / n) + 0.5 * np.eye(n)
    Ac = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -D]])
    Bc = np.vstack([np.zeros((n, n)), np.eye(n)])
    A, B = _zoh(Ac, Bc, dt)
    w = np.concatenate([np.zeros(n), -9.81 * dt * 0.1 * rng.uniform(0, 1, n)])
    x0 = 0.1 * rng.standard_normal(2 * n)
    xgoal = np.concatenate([rng.uniform(-1, 1, n), np.zeros(n)])
    q = np.concatenate([np.full(n, 10.0), np.full(n, 0.1)])
    r = np.full(n, 0.01)
    qt = 10.0 * q
    return _to_json_problem(n, T, p, A, B, w, x0, xgoal, q, r, 5.0, qt)


def selfcheck(prob, repeats=1):
    """Sparse vs condensed agreement, and p = T parameterized == traditional."""
    ok = True
    lines = []

    def rel(a, b):
        return abs(a - b) / max(1.0, abs(a), abs(b))

    res = {r["formulation"]: r for r in measure_problem(prob, repeats)}
    full = dict(prob, knots=prob["T"])
    res_full = {r["formulation"]: r for r in measure_problem(full, repeats)}
    d = problem_arrays(prob)

    checks = [
        ("traditional sparse vs condensed", res["traditional_sparse"], res["traditional_condensed"], 1e-3),
        (f"parameterized (p={prob['knots']}) sparse vs condensed",
         res["parameterized_sparse"], res["parameterized_condensed"], 1e-3),
        ("p=T parameterized sparse vs traditional sparse",
         res_full["parameterized_sparse"], res_full["traditional_sparse"], 1e-6),
        ("p=T parameterized condensed vs traditional condensed",
         res_full["parameterized_condensed"], res_full["traditional_condensed"], 1e-6),
    ]
    for name, a, b, tol in checks:
        e = rel(a["objective"], b["objective"])
        good = e <= tol and a["status"] == "solved" and b["status"] == "solved"
        ok &= good
        lines.append(f"{'PASS' if good else 'FAIL'} {name}: J = {a['objective']:.8g} vs "
                     f"{b['objective']:.8g} (rel {e:.2e}, tol {tol:g})")
        if "clarabel_objective" in a and a["clarabel_objective"] is not None:
            ec = rel(a["clarabel_objective"], b["clarabel_objective"])
            lines.append(f"     clarabel: J = {a['clarabel_objective']:.8g} vs "
                         f"{b['clarabel_objective']:.8g} (rel {ec:.2e})")
    # with p = T the interpolation matrix must be the identity, so the QPs are identical
    for s, t in (("parameterized_sparse", build_traditional_sparse),
                 ("parameterized_condensed", build_traditional_condensed)):
        a = BUILDERS[s](problem_arrays(full))
        b = t(problem_arrays(full))
        diff = max(abs(a[0] - b[0]).max(), np.abs(a[1] - b[1]).max(), abs(a[2] - b[2]).max())
        good = diff <= 1e-12
        ok &= good
        lines.append(f"{'PASS' if good else 'FAIL'} p=T {s} QP data == traditional (max |diff| {diff:.1e})")
    # interpolation sanity: every row of Phi sums to 1 and is a convex combination
    Phi = interpolation_matrix(d["T"], d["p"])
    good = np.allclose(Phi.sum(1), 1.0) and Phi.min() >= 0 and np.allclose(Phi[0, 0], 1) \
        and np.allclose(Phi[-1, -1], 1)
    ok &= good
    lines.append(f"{'PASS' if good else 'FAIL'} interpolation matrix rows are convex combinations, "
                 f"ends hit the first and last knot")
    return ok, lines


# --------------------------------------------------------------------------- main


def main(argv):
    args = argv[1:]
    if not args or "-h" in args or "--help" in args:
        print(__doc__, file=sys.stderr)
        return 2
    demo = "--demo" in args
    check = "--selfcheck" in args
    repeats = 20
    size = "small"
    if "--size" in args:
        size = args[args.index("--size") + 1]
    if "--repeats" in args:
        repeats = int(args[args.index("--repeats") + 1])
    if demo or check:
        rng = np.random.default_rng(0)
        if size == "small":
            prob = demo_small(rng)
        elif size == "n13":
            prob = demo_n13(rng)
        else:
            raise SystemExit(f"unknown --size {size} (small or n13)")
        if check:
            ok, lines = selfcheck(prob)
            print("\n".join(lines), file=sys.stderr)
            print("selfcheck " + ("PASSED" if ok else "FAILED"), file=sys.stderr)
            if not ok:
                return 1
            if not demo:
                return 0
        data = {"problems": [prob], "repeats": repeats}
    else:
        with open(args[0]) as fh:
            data = json.load(fh)
    reps = int(data.get("repeats", 1))
    out = versions()
    out["results"] = []
    for prob in data["problems"]:
        out["results"].extend(measure_problem(prob, reps, prob.get("formulations", FORMULATIONS)))
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

#!/usr/bin/env python3
"""Exported C against an independent sympy closed form, for one continuum joint (chapter 3).

Times, in one C harness built with ``gcc -O3 -march=native``, two implementations of the same
quantity for ``models/continuum_joint.ocp`` (m = 1.2, h = 0.25, r = 0.1, k_spring = 5,
k_damp = 0.5, gravity [0, 0, -9.81]):

(a) the project's export, ``ocp export models/continuum_joint.ocp --what dynamics --format c``,
    called as its header says: x = [u, v, ud, vd], u = tau, p in the model's order, outputs
    M (2x2, row-major) and b = tau - C qd - g - D qd - K q;
(b) a closed form derived here with sympy from the physics (see ``derive``), simplified
    (Groebner reduction modulo u^2 + v^2 = phi^2 and sin^2 + cos^2 = 1, simplify under a time
    budget, cse) and printed with sympy's C printer. It is 0/0 (NaN) at u = v = 0.

The same random states (phi in (0.05, 1.5], random direction, rates in [-2, 2], tau = 0) feed
both. Before timing, (a) is checked against (b) evaluated in __float128 (the very same printed
expressions, compiled a second time with quad precision) to 1e-9 relative on every state: this
validates both the export and the derivation, and a failure exits with status 1. (b) in double
is compared with (a) too; its error grows like eps / phi^k towards phi -> 0 (the closed form's
removable singularity), and is reported per band of phi (``--strict`` makes any state above
1e-9 fatal as well).

Usage: python3 bench/reference/continuum_c.py [path/to/ocp] [--rounds 200] [--states 1024]

Not part of the build or the tests. Needs Python 3.11, sympy (tested with 1.14), gcc with
libquadmath; builds ``target/release/ocp`` with cargo if that binary is missing (after waiting
for any other cargo to finish).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.simplify.fu import TR8

REPO = Path(__file__).resolve().parents[2]
MODEL = Path("models/continuum_joint.ocp")
DEFAULT_OCP = Path("target/release/ocp")
PARAMS = {"m": 1.2, "h": 0.25, "r": 0.1, "k_spring": 5.0, "k_damp": 0.5}
PARAM_ORDER_B = ["m", "h", "r", "k_spring", "k_damp"]  # the order (b) takes its parameters in
GRAVITY = (0.0, 0.0, -9.81)
TOL = 1e-9


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------------------------
# (a): the ocp binary and its export
# --------------------------------------------------------------------------------------------


def other_cargo_running() -> list[str]:
    out = subprocess.run(["pgrep", "-a", "cargo"], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if line.strip()]


def ensure_ocp(ocp: Path) -> Path:
    path = ocp if ocp.is_absolute() else REPO / ocp
    if path.exists():
        return path
    if path.resolve() != (REPO / DEFAULT_OCP).resolve():
        sys.exit(f"error: {path} does not exist (only the default {DEFAULT_OCP} is built by this script)")
    waited = 0
    while running := other_cargo_running():
        if waited % 60 == 0:
            log(f"waiting for another cargo to finish ({len(running)} running: {running[0][:100]}) ...")
        time.sleep(10)
        waited += 10
    # The crate in cli/ is the package `ocp` (binary `ocp`); `--bin ocp` names it either way.
    log("building ocp: cargo build --release --bin ocp")
    res = subprocess.run(["cargo", "build", "--release", "--bin", "ocp"], cwd=REPO)
    if res.returncode != 0:
        sys.exit(f"error: cargo build --release --bin ocp failed ({res.returncode})")
    if not path.exists():
        sys.exit(f"error: cargo finished but {path} is missing")
    return path


class Export:
    """What the harness needs from the exported C (parsed from its header comment and prototypes)."""

    def __init__(self, text: str):
        self.text = text
        kern = re.findall(r"^ \*\s+(\w+)\(([^)]*)\)( \(split\))?: (\d+) instructions", text, re.M)
        if len(kern) != 1:
            sys.exit(f"error: expected one kernel in the export's header, found {len(kern)}")
        self.fname, args, split, ops = kern[0]
        self.split = bool(split)
        self.instructions = int(ops)
        self.args = [(n, int(k)) for n, k in re.findall(r"(\w+)\[(\d+)\]", args)]
        proto = re.search(rf"^void {self.fname}\(([^)]*)\);", text, re.M)
        if not proto:
            sys.exit(f"error: no prototype of {self.fname} in the export")
        self.prototype = proto.group(0)
        self.params = [s.strip() for s in re.search(r"Parameters p:\s*(.*)", text).group(1).split(",")]
        self.states = [s.strip() for s in re.search(r"States x:\s*(.*)", text).group(1).split(",")]
        self.inputs = [s.strip() for s in re.search(r"Inputs u:\s*(.*)", text).group(1).split(",")]
        work = re.search(rf"#define {self.fname.upper()}_WORK_LEN (\d+)", text)
        self.work_len = int(work.group(1)) if work else 0
        if self.split and not self.work_len:
            sys.exit("error: split kernel without a WORK_LEN define")
        names = [n for n, _ in self.args]
        expected = ["x", "u", "p", "M", "b"]
        if names[:5] != expected or dict(self.args)["x"] != 4 or dict(self.args)["M"] != 4:
            sys.exit(f"error: unexpected kernel arguments {self.args} (expected x[4], u[2], p[5], M[4], b[2], ...)")
        if sorted(self.params) != sorted(PARAMS):
            sys.exit(f"error: the export's parameters {self.params} are not {sorted(PARAMS)}")

    def call(self, x: str, u: str, p: str, m: str, b: str, extra: dict[str, str]) -> str:
        """A C call expression; outputs after b (e.g. `rates`) go to `extra[name]`."""
        vals = {"x": x, "u": u, "p": p, "M": m, "b": b}
        argv = [vals.get(n) or extra[n] for n, _ in self.args]
        if self.split:
            argv.append(extra["w"])
        return f"{self.fname}({', '.join(argv)})"


def export_c(ocp: Path) -> Export:
    cmd = [str(ocp), "export", str(MODEL), "--what", "dynamics", "--format", "c"]
    log("exporting: " + " ".join(cmd))
    res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"error: ocp export failed ({res.returncode}):\n{res.stderr}")
    return Export(res.stdout)


# --------------------------------------------------------------------------------------------
# (b): the sympy derivation
# --------------------------------------------------------------------------------------------

u, v, ud, vd = sp.symbols("u v ud vd", real=True)
phi, sigma, h, r, m = sp.symbols("phi sigma h r m", positive=True)
ks, kd = sp.symbols("k_spring k_damp", positive=True)
_S, _C = sp.symbols("S_phi C_phi")


class Timeout(BaseException):  # BaseException: sympy's `except Exception` must not swallow it
    pass


def with_budget(fn, expr, seconds: float):
    """fn(expr), or None when it takes longer than `seconds` (SIGALRM, main thread)."""
    if seconds <= 0:
        return None

    def on_alarm(signum, frame):
        raise Timeout

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        return fn(expr)
    except Timeout:
        return None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def dq(f, q):
    """Total derivative in q = u or v, phi = sqrt(u^2 + v^2) kept as a symbol (dphi/dq = q/phi)."""
    return sp.diff(f, q) + (q / phi) * sp.diff(f, phi)


def reduce_identities(e):
    """Reduces e modulo u^2 + v^2 = phi^2 and sin^2 phi + cos^2 phi = 1 (lex Groebner basis)."""
    e = sp.expand_trig(sp.expand(e)).subs({sp.sin(phi): _S, sp.cos(phi): _C})
    num, den = sp.fraction(sp.together(e))
    basis = [u**2 + v**2 - phi**2, _S**2 + _C**2 - 1]
    _, rem = sp.reduced(sp.expand(num), basis, v, _S, u, _C, phi, h, r, m, ud, vd, ks, kd, order="lex")
    return (rem / den).subs({_S: sp.sin(phi), _C: sp.cos(phi)})


def tidy(e, budget: float, by=()):
    """reduce_identities, then (coefficient by coefficient of the monomials in `by`) simplify
    under a time budget; the smallest of the forms tried is kept."""
    e = reduce_identities(e)
    forms = [e, sp.collect(sp.expand(e), list(by) + [h, r]) if by else sp.factor_terms(e)]
    if by:
        poly = sp.Poly(sp.expand(e), *by)
        t_each = budget / max(1, len(poly.terms()))
        pieces = []
        for mono, coeff in poly.terms():
            s = with_budget(sp.simplify, coeff, t_each)
            best = min([c for c in (coeff, s) if c is not None], key=sp.count_ops)
            pieces.append(sp.Mul(*[g**k for g, k in zip(by, mono)]) * best)
        forms.append(sp.Add(*pieces))
    else:
        s = with_budget(sp.simplify, e, budget)
        if s is not None:
            forms.append(s)
    return min(forms, key=sp.count_ops)


def derive(budget: float):
    """M (2x2) and b = -C qd - g - k_damp qd - k_spring q of one continuum joint, as sympy
    expressions in u, v, ud, vd, phi (= sqrt(u^2 + v^2)) and m, h, r, k_spring, k_damp."""
    t0 = time.time()
    q, qd = [u, v], [ud, vd]
    th = sigma * phi
    # Disc at sigma in [0, 1]: position, and body angular velocity omega = J_r(w) wdot with
    # w = sigma [u, v, 0] and the right Jacobian J_r(w) = I - (1 - cos|w|)/|w|^2 hat(w)
    # + (|w| - sin|w|)/|w|^3 hat(w)^2 (checked against R^T Rdot in selfcheck_omega).
    pos = sp.Matrix([h * v * (1 - sp.cos(th)) / phi**2, -h * u * (1 - sp.cos(th)) / phi**2, h * sp.sin(th) / phi])
    jp = sp.Matrix.hstack(*[pos.applyfunc(lambda e, qk=qk: dq(e, qk)) for qk in q])
    w = sigma * sp.Matrix([u, v, 0])
    wdot = sigma * sp.Matrix([ud, vd, 0])
    omega = wdot - (1 - sp.cos(th)) / th**2 * w.cross(wdot) + (th - sp.sin(th)) / th**3 * w.cross(w.cross(wdot))
    jw = omega.jacobian(qd)
    weights = sp.diag(sp.Rational(1, 4), sp.Rational(1, 4), sp.Rational(1, 2))
    integrand = jp.T * jp + r**2 * jw.T * weights * jw
    mm = sp.zeros(2, 2)
    for i, j in [(0, 0), (0, 1), (1, 1)]:
        # product-to-sum, then exact integration of sigma^k sin/cos(n sigma phi) over [0, 1]
        e = sp.expand(TR8(sp.expand(integrand[i, j])))
        mm[i, j] = tidy(m * sp.integrate(e, (sigma, 0, 1)), budget / 6)
    mm[1, 0] = mm[0, 1]
    log(f"  M: {time.time() - t0:.1f} s, count_ops {[sp.count_ops(mm[i, j]) for i, j in [(0, 0), (0, 1), (1, 1)]]}")
    # Coriolis vector from the Christoffel symbols of M.
    dm = [mm.applyfunc(lambda e, qk=qk: dq(e, qk)) for qk in q]
    cqd = [
        sum(sp.Rational(1, 2) * (dm[k][i, j] + dm[j][i, k] - dm[i][j, k]) * qd[j] * qd[k] for j in range(2) for k in range(2))
        for i in range(2)
    ]
    # Gravity: V = -m gravity . CoM, CoM = int_0^1 pos dsigma, g = dV/dq.
    com = pos.applyfunc(lambda e: sp.integrate(e, (sigma, 0, 1)))
    pot = -m * sum(sp.Float(gk) * ck for gk, ck in zip(GRAVITY, com) if gk != 0.0)
    grav = [tidy(dq(pot, qk), budget / 12) for qk in q]
    cqd = [tidy(c, budget / 4, by=(ud, vd)) for c in cqd]
    b = [-cqd[i] - grav[i] - kd * qd[i] - ks * q[i] for i in range(2)]
    log(f"  C qd, g: {time.time() - t0:.1f} s, count_ops C qd {[sp.count_ops(c) for c in cqd]}, g {[sp.count_ops(g) for g in grav]}")
    return [mm[0, 0], mm[0, 1], mm[1, 0], mm[1, 1]], b


def selfcheck_omega() -> float:
    """The right-Jacobian angular velocity against vee(R^T Rdot) by central differences."""

    def rot(a):
        t = math.sqrt(sum(x * x for x in a))
        k = [x / t for x in a]
        kx = [[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]]
        kk = [[sum(kx[i][l] * kx[l][j] for l in range(3)) for j in range(3)] for i in range(3)]
        return [[(i == j) + math.sin(t) * kx[i][j] + (1 - math.cos(t)) * kk[i][j] for j in range(3)] for i in range(3)]

    s, q0, qd0, dt = 0.7, (0.6, -0.9), (1.3, 0.4), 1e-6
    rp = rot([s * (q0[0] + dt * qd0[0]), s * (q0[1] + dt * qd0[1]), 0])
    rm = rot([s * (q0[0] - dt * qd0[0]), s * (q0[1] - dt * qd0[1]), 0])
    r0 = rot([s * q0[0], s * q0[1], 0])
    rdot = [[(rp[i][j] - rm[i][j]) / (2 * dt) for j in range(3)] for i in range(3)]
    om_hat = [[sum(r0[l][i] * rdot[l][j] for l in range(3)) for j in range(3)] for i in range(3)]
    fd = [om_hat[2][1], om_hat[0][2], om_hat[1][0]]
    th = sp.sqrt((sigma * u) ** 2 + (sigma * v) ** 2)
    w = sigma * sp.Matrix([u, v, 0])
    wdot = sigma * sp.Matrix([ud, vd, 0])
    om = wdot - (1 - sp.cos(th)) / th**2 * w.cross(wdot) + (th - sp.sin(th)) / th**3 * w.cross(w.cross(wdot))
    sub = {sigma: s, u: q0[0], v: q0[1], ud: qd0[0], vd: qd0[1]}
    return max(abs(float(om[k].subs(sub)) - fd[k]) for k in range(3))


class Printer(C99CodePrinter):
    """C99 with small integer powers as products, and sin/cos/sqrt through macros (so the same
    text compiles in double and in __float128)."""

    def __init__(self):
        super().__init__({"user_functions": {"sin": "SIN", "cos": "COS"}})

    def _print_Pow(self, e):
        base, ex = e.base, e.exp
        if ex == sp.Rational(1, 2):
            return f"SQRT({self._print(base)})"
        if ex == -sp.Rational(1, 2):
            return f"(ONE/SQRT({self._print(base)}))"
        if ex.is_Integer and 0 < abs(int(ex)) <= 16:
            b = self.parenthesize(base, 1000)  # an atom or a parenthesized expression
            prod = "*".join([b] * abs(int(ex)))
            return f"({prod})" if ex > 0 else f"(ONE/({prod}))"
        return super()._print_Pow(e)

    def _print_Rational(self, e):
        return f"((REAL){e.p}.0/(REAL){e.q}.0)"

    def _print_Float(self, e):
        return repr(float(e))


def emit_sympy_c(outs, names=("M", "b")):
    """The body of `void FN(const REAL *x, const REAL *p, REAL *M, REAL *b)`; returns the text and
    the operation count after cse."""
    printer = Printer()
    # sin(2 phi), cos(2 phi) from simplify -> products of sin(phi), cos(phi): two libm calls in all
    flat = [sp.expand_trig(e) for e in list(outs[0]) + list(outs[1])]
    repl, red = sp.cse(flat, symbols=sp.numbered_symbols("t"), optimizations="basic")
    ops = sum(sp.count_ops(e) for _, e in repl) + sum(sp.count_ops(e) for e in red)
    lines = [
        "    const REAL u = x[0], v = x[1], ud = x[2], vd = x[3];",
        "    const REAL m = p[0], h = p[1], r = p[2], k_spring = p[3], k_damp = p[4];",
        "    const REAL phi = SQRT(u*u + v*v);",
        "    (void)m; (void)h; (void)r; (void)k_spring; (void)k_damp; (void)ud; (void)vd;",
    ]
    for s, e in repl:
        lines.append(f"    const REAL {s} = {printer.doprint(e)};")
    for k, e in enumerate(red[:4]):
        lines.append(f"    M[{k}] = {printer.doprint(e)};")
    for k, e in enumerate(red[4:]):
        lines.append(f"    b[{k}] = {printer.doprint(e)};")
    return "\n".join(lines), ops + 1


def c_op_count(body: str) -> tuple[int, int]:
    """Rough counts in straight-line C: (+ - * / operators, function calls) on the right-hand
    sides of the assignments; negative literals are not counted, pointer loads x[k] are free."""
    arith = calls = 0
    for line in body.splitlines():
        if "=" not in line or not line.rstrip().endswith(";"):
            continue
        rhs = line.split("=", 1)[1]
        rhs = re.sub(r"(?<![\w.])\d+\.?\d*(?:[eE][+-]?\d+)?", "N", rhs)
        rhs = re.sub(r"\(\s*-\s*N\s*\)", "N", rhs)
        rhs = re.sub(r"\(\(REAL\)N/\(REAL\)N\)", "N", rhs)  # rational constants of (b)
        arith += len(re.findall(r"[-+*/]", rhs))
        calls += len(re.findall(r"\b(?!REAL\b)[A-Za-z_]\w*\s*\(", rhs))
    return arith, calls


def kernel_body(text: str, fname: str) -> str:
    m = re.search(rf"^void {fname}\([^)]*\)\s*\{{\n(.*?)^\}}", text, re.M | re.S)
    return m.group(1) if m else ""


# --------------------------------------------------------------------------------------------
# The harness
# --------------------------------------------------------------------------------------------

SYMPY_TEMPLATE = """/* (b): sympy closed form of one continuum joint's M and b (tau = 0), generated by
 * bench/reference/continuum_c.py. NaN (0/0) at u = v = 0. */
{prelude}
void {fn}(const REAL *x, const REAL *p, REAL *M, REAL *b) {{
{body}
}}
"""

PRELUDE_D = """#include <math.h>
typedef double REAL;
#define SIN sin
#define COS cos
#define SQRT sqrt
#define ONE 1.0"""

PRELUDE_Q = """#include <quadmath.h>
typedef __float128 REAL;
#define SIN sinq
#define COS cosq
#define SQRT sqrtq
#define ONE ((__float128)1.0)"""

HARNESS = r"""/* Harness of bench/reference/continuum_c.py: (a) the ocp export, (b) the sympy closed form. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

{proto_a}
void sympy_continuum(const double *x, const double *p, double *M, double *b);
void sympy_continuum_q(const __float128 *x, const __float128 *p, __float128 *M, __float128 *b);

#define N {n_states}
#define ROUNDS {rounds}
#define WARMUP {warmup}
#define TOL {tol}

static double X[N][4], MA[N][4], BA[N][2], MB[N][4], BB[N][2];
static double PA[{np_a}] = {{{params_a}}};
static double PB[5] = {{{params_b}}};
static const double TAU[2] = {{0.0, 0.0}};
static double RATES[{rates_len}];
static double WORK[{work_len}];

static uint64_t rng = 0x2545F4914F6CDD1DULL;
static double uniform(void) {{ /* splitmix64 -> [0, 1) */
    uint64_t z = (rng += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return (double)(z >> 11) * 0x1.0p-53;
}}

static void eval_a(const double *x, double *M, double *b) {{ {call_a}; }}
static void eval_b(const double *x, double *M, double *b) {{ sympy_continuum(x, PB, M, b); }}
static void eval_bq(const double *x, double *M, double *b) {{
    __float128 xq[4], pq[5], Mq[4], bq[2];
    for (int k = 0; k < 4; k++) xq[k] = x[k];
    for (int k = 0; k < 5; k++) pq[k] = PB[k];
    sympy_continuum_q(xq, pq, Mq, bq);
    for (int k = 0; k < 4; k++) M[k] = (double)Mq[k];
    for (int k = 0; k < 2; k++) b[k] = (double)bq[k];
}}

static double now_ns(void) {{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}}

/* max |a - ref| / max |ref| over one output group */
static double group_err(const double *a, const double *ref, int n) {{
    double d = 0.0, s = 0.0;
    for (int k = 0; k < n; k++) {{
        double e = fabs(a[k] - ref[k]);
        if (!(e <= d)) d = e; /* NaN sticks */
        if (fabs(ref[k]) > s) s = fabs(ref[k]);
    }}
    return s > 0.0 ? d / s : d;
}}

static int cmp(const void *a, const void *b) {{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}}

typedef void (*evalfn)(const double *, double *, double *);
static double round_ns(evalfn f, double (*M)[4], double (*B)[2]) {{
    double t0 = now_ns();
    for (int i = 0; i < N; i++) f(X[i], M[i], B[i]);
    return (now_ns() - t0) / N;
}}

int main(int argc, char **argv) {{
    int strict = argc > 1 && strcmp(argv[1], "--strict") == 0;
    double phis[N];
    for (int i = 0; i < N; i++) {{
        double ph = 1.5 - 1.45 * uniform(); /* (0.05, 1.5] */
        double al = 2.0 * M_PI * uniform();
        X[i][0] = ph * cos(al);
        X[i][1] = ph * sin(al);
        X[i][2] = 4.0 * uniform() - 2.0;
        X[i][3] = 4.0 * uniform() - 2.0;
        phis[i] = hypot(X[i][0], X[i][1]);
    }}

    /* 1. (a) against (b) in quad precision: validates the export and the derivation. */
    double worst_q = 0.0; int iq = 0, bad_q = 0;
    for (int i = 0; i < N; i++) {{
        double Ma[4], ba[2], Mq[4], bq[2];
        eval_a(X[i], Ma, ba);
        eval_bq(X[i], Mq, bq);
        double e = fmax(group_err(Ma, Mq, 4), group_err(ba, bq, 2));
        if (!(e <= TOL)) bad_q++;
        if (!(e <= worst_q)) {{ worst_q = e; iq = i; }}
    }}
    printf("check (a) vs (b, __float128): max rel err %.3e over %d states (phi = %.4f at the worst)\n", worst_q, N, phis[iq]);
    if (bad_q) {{
        double Ma[4], ba[2], Mq[4], bq[2];
        eval_a(X[iq], Ma, ba);
        eval_bq(X[iq], Mq, bq);
        fprintf(stderr, "FAIL: %d of %d states disagree beyond %.0e; worst x = [%.17g, %.17g, %.17g, %.17g]\n",
                bad_q, N, TOL, X[iq][0], X[iq][1], X[iq][2], X[iq][3]);
        fprintf(stderr, "  (a) M = [%.17g %.17g; %.17g %.17g], b = [%.17g %.17g]\n", Ma[0], Ma[1], Ma[2], Ma[3], ba[0], ba[1]);
        fprintf(stderr, "  (b) M = [%.17g %.17g; %.17g %.17g], b = [%.17g %.17g]\n", Mq[0], Mq[1], Mq[2], Mq[3], bq[0], bq[1]);
        return 1;
    }}

    /* 2. (a) against (b) in double, by band of phi. */
    const double edges[] = {{0.05, 0.1, 0.2, 0.5, 1.0, 1.5}};
    const int nb = 5;
    double band_err[5] = {{0}}; int band_n[5] = {{0}}, band_bad[5] = {{0}};
    int bad_d = 0; double worst_d = 0.0;
    for (int i = 0; i < N; i++) {{
        double Ma[4], ba[2], Mb[4], bb[2];
        eval_a(X[i], Ma, ba);
        eval_b(X[i], Mb, bb);
        double e = fmax(group_err(Mb, Ma, 4), group_err(bb, ba, 2));
        int k = 0;
        while (k < nb - 1 && phis[i] > edges[k + 1]) k++;
        band_n[k]++;
        if (!(e <= band_err[k])) band_err[k] = e;
        if (!(e <= TOL)) {{ band_bad[k]++; bad_d++; }}
        if (!(e <= worst_d)) worst_d = e;
    }}
    printf("check (a) vs (b, double): max rel err %.3e; %d of %d states above %.0e\n", worst_d, bad_d, N, TOL);
    printf("  %-14s %7s %12s %10s\n", "phi band", "states", "max rel err", "> 1e-9");
    for (int k = 0; k < nb; k++)
        printf("  (%.2f, %.2f]   %7d %12.3e %10d\n", edges[k], edges[k + 1], band_n[k], band_err[k], band_bad[k]);
    if (strict && bad_d) {{
        fprintf(stderr, "FAIL (--strict): (b) in double misses %.0e on %d states\n", TOL, bad_d);
        return 1;
    }}

    /* 3. timing: rounds of (a) and (b) interleaved, median ns per evaluation. */
    static double ta[ROUNDS], tb[ROUNDS];
    for (int k = 0; k < WARMUP; k++) {{ round_ns(eval_a, MA, BA); round_ns(eval_b, MB, BB); }}
    for (int k = 0; k < ROUNDS; k++) {{
        ta[k] = round_ns(eval_a, MA, BA);
        tb[k] = round_ns(eval_b, MB, BB);
    }}
    double sa = 0.0, sb = 0.0;
    for (int i = 0; i < N; i++) {{ sa += MA[i][0] + BA[i][1]; sb += MB[i][0] + BB[i][1]; }}
    qsort(ta, ROUNDS, sizeof(double), cmp);
    qsort(tb, ROUNDS, sizeof(double), cmp);
    double meda = ta[ROUNDS / 2], medb = tb[ROUNDS / 2];
    printf("\ntiming: %d rounds x %d states (after %d warm-up rounds), ns per evaluation\n", ROUNDS, N, WARMUP);
    printf("  %-34s %9s %9s %9s\n", "", "median", "min", "p90");
    printf("  %-34s %9.2f %9.2f %9.2f\n", "(a) ocp export", meda, ta[0], ta[(ROUNDS * 9) / 10]);
    printf("  %-34s %9.2f %9.2f %9.2f\n", "(b) sympy closed form", medb, tb[0], tb[(ROUNDS * 9) / 10]);
    printf("  ratio (b)/(a) of the medians: %.3f\n", medb / meda);
    printf("  (checksums %.6g %.6g)\n", sa, sb);

    /* 4. the straight configuration */
    double x0[4] = {{0.0, 0.0, 0.3, -0.2}}, Ma[4], ba[2], Mb[4], bb[2];
    eval_a(x0, Ma, ba);
    eval_b(x0, Mb, bb);
    printf("\nat u = v = 0 (ud = 0.3, vd = -0.2):\n");
    printf("  (a) M = [%.15g %.15g; %.15g %.15g], b = [%.15g %.15g]\n", Ma[0], Ma[1], Ma[2], Ma[3], ba[0], ba[1]);
    printf("  (b) M = [%g %g; %g %g], b = [%g %g]\n", Mb[0], Mb[1], Mb[2], Mb[3], bb[0], bb[1]);
    return 0;
}}
"""


def build_harness(work: Path, exp: Export, body: str, n_states: int, rounds: int, warmup: int) -> Path:
    (work / "exported.c").write_text(exp.text)
    for name, prelude, fn in [("sympy_d.c", PRELUDE_D, "sympy_continuum"), ("sympy_q.c", PRELUDE_Q, "sympy_continuum_q")]:
        (work / name).write_text(SYMPY_TEMPLATE.format(prelude=prelude, fn=fn, body=body))
    extra_lens = {n: k for n, k in exp.args[5:]}
    extra = {n: "RATES" for n in extra_lens}
    extra["w"] = "WORK"
    call = exp.call("x", "TAU", "PA", "M", "b", extra)
    harness = HARNESS.format(
        proto_a=exp.prototype,
        n_states=n_states,
        rounds=rounds,
        warmup=warmup,
        tol=repr(TOL),
        np_a=len(exp.params),
        params_a=", ".join(repr(PARAMS[n]) for n in exp.params),
        params_b=", ".join(repr(PARAMS[n]) for n in PARAM_ORDER_B),
        rates_len=max([1] + list(extra_lens.values())),
        work_len=max(1, exp.work_len),
        call_a=call,
    )
    (work / "harness.c").write_text(harness)
    exe = work / "harness"
    cmd = ["gcc", "-O3", "-march=native", "-std=gnu11", "-o", str(exe), "harness.c", "exported.c", "sympy_d.c", "sympy_q.c", "-lquadmath", "-lm"]
    log("compiling: " + " ".join(cmd))
    t0 = time.time()
    subprocess.run(cmd, cwd=work, check=True)
    log(f"  {time.time() - t0:.1f} s")
    return exe


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ocp", nargs="?", default=str(DEFAULT_OCP), help=f"path to the ocp binary (default {DEFAULT_OCP})")
    ap.add_argument("--rounds", type=int, default=200, help="timed rounds over the states (default 200)")
    ap.add_argument("--warmup", type=int, default=10, help="untimed rounds first (default 10)")
    ap.add_argument("--states", type=int, default=1024, help="random states (default 1024)")
    ap.add_argument("--simplify-seconds", type=float, default=120.0, help="sympy simplify budget in all (default 120)")
    ap.add_argument("--workdir", help="keep the generated C and the harness here (default: a temporary folder)")
    ap.add_argument("--strict", action="store_true", help="also fail when (b) in double misses 1e-9 on some state")
    args = ap.parse_args()

    ocp = ensure_ocp(Path(args.ocp))
    exp = export_c(ocp)
    log(f"  {exp.fname}: {exp.instructions} Tape instructions, p = [{', '.join(exp.params)}], x = [{', '.join(exp.states)}]")
    if len(exp.states) != 4 or len(exp.inputs) != 2:
        sys.exit(f"error: expected 4 states and 2 inputs, got {exp.states} and {exp.inputs}")

    err = selfcheck_omega()
    if err > 1e-6:
        sys.exit(f"error: right-Jacobian angular velocity off by {err:.2e} against finite differences")
    log("deriving (b) with sympy ...")
    t0 = time.time()
    mm, b = derive(args.simplify_seconds)
    body, ops_b = emit_sympy_c((mm, b))
    t_sympy = time.time() - t0
    log(f"  sympy total {t_sympy:.1f} s; {ops_b} operations after cse")

    tmp = None
    if args.workdir:
        work = Path(args.workdir).resolve()
        work.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.mkdtemp(prefix="continuum_c_")
        work = Path(tmp)
    try:
        exe = build_harness(work, exp, body, args.states, args.rounds, args.warmup)
        cpu = ""
        try:
            cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
        except (OSError, StopIteration):
            pass
        gcc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
        print(f"continuum joint, {MODEL}: M (2x2) and b, tau = 0; params {PARAMS}")
        a_ops, a_calls = c_op_count(kernel_body(exp.text, exp.fname))
        b_ops, b_calls = c_op_count(body)
        print(f"(a) {exp.fname} from `ocp export --what dynamics --format c`: {exp.instructions} Tape instructions"
              + (f" (split, work array {exp.work_len})" if exp.split else "")
              + f"; in C {a_ops} + - * / and {a_calls} calls")
        print(f"(b) sympy {sp.__version__} closed form, derived in {t_sympy:.0f} s: {ops_b} operations after cse (count_ops)"
              + f"; in C {b_ops} + - * / and {b_calls} calls (sqrt, sin, cos)")
        print("    (C counts: rough token counts of the function bodies; ocp_powi and a * a * a count as written)")
        print(f"{gcc}, -O3 -march=native; {cpu}\n")
        sys.stdout.flush()
        res = subprocess.run([str(exe)] + (["--strict"] if args.strict else []))
        if res.returncode != 0:
            print(f"\nFAILED (harness exit status {res.returncode}); generated files in {work}", file=sys.stderr)
            tmp = None  # keep them
            return 1
        return 0
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())

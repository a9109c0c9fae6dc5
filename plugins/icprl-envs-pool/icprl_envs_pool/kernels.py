"""The solver's hot loops compiled with numba: event prediction (`predict_setup`, `predict_finish`) and the motion
between events (`advance`). Optional: without numba (or with `ICPRL_POOL_NUMBA=0`) `physics.py` runs its numpy code.

Both paths give the same floats bit for bit, so the records of a game do not depend on which ran. That is why the
kernels copy the numpy code's arithmetic operation for operation, including three things that are not what they look
like: Python's `math.hypot` (CPython's own correctly rounded algorithm, not libm's `hypot`, which `numpy.hypot`
calls), `numpy.float64 ** 2` (libm's `pow`, not `x * x`), and `(k, 2) @ (2,)` (OpenBLAS's gemv, which fuses a
multiply-add from two rows on). The quartics' roots stay with `numpy.linalg.eigvals` (LAPACK), called on the batch the
kernels build. `AVAILABLE` is False (and the numpy path runs) where numba is missing or where this machine's numpy does
not compute the gemv as emulated here (`_probe_gemv`). Compiled once per machine: the machine code is cached in the
user's cache folder (`cache_dir`).
"""

from __future__ import annotations

import math
import os

import numpy as np

try:  # an optional dependency: `pip install icprl-envs-pool[fast]`
    import numba
    from numba import types
    from numba.extending import intrinsic
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None

STATIONARY, SPINNING, SLIDING, ROLLING, POCKETED = 0, 1, 2, 3, 4  # as in physics.py
LINEAR, CIRCULAR, POCKET, BALL_BALL = 0, 1, 2, 3  # what a predicted row is
_EPS_T = 1e-9

AVAILABLE = False
REASON = "numba is not installed"


def cache_dir() -> str:
    """Where the compiled kernels are kept: the user's NUMBA_CACHE_DIR where one is set, else `icprl/numba` in the
    user's cache folder; never the package's own `__pycache__`, whose files pip does not uninstall (a folder of them
    left in site-packages shadows a later editable install of the plugin as an empty namespace package)."""
    if numba is not None and numba.config.CACHE_DIR:
        return numba.config.CACHE_DIR
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(root, "icprl", "numba")


if numba is not None:

    def _jit(function):
        """numba.njit with IEEE division (inf, nan) as numpy does, no fastmath, cached in `cache_dir()` (numba picks a
        function's cache folder when it is decorated, from its config)."""
        saved, numba.config.CACHE_DIR = numba.config.CACHE_DIR, cache_dir()
        try:
            return numba.njit(cache=True, error_model="numpy")(function)
        finally:
            numba.config.CACHE_DIR = saved

    @intrinsic
    def _fma(typingctx, a, b, c):
        """a * b + c rounded once (LLVM's llvm.fma)."""
        sig = types.float64(types.float64, types.float64, types.float64)

        def codegen(context, builder, signature, args):
            return builder.fma(*args)

        return sig, codegen

    @_jit
    def _py_hypot(x, y):
        """CPython 3.8+'s math.hypot for two floats (Modules/mathmodule.c `vector_norm`), bit for bit."""
        x, y = abs(x), abs(y)
        if math.isnan(x) or math.isnan(y):
            return math.inf if (math.isinf(x) or math.isinf(y)) else math.nan
        mx = max(x, y)
        if math.isinf(mx):
            return mx
        if mx == 0.0:
            return mx
        _, max_e = math.frexp(mx)
        unit = 1.0
        if max_e < -1023:  # subnormals: brought up by DBL_MIN (exact) first, as CPython does
            unit = 2.2250738585072014e-308
            x, y, mx = x / unit, y / unit, mx / unit
            _, max_e = math.frexp(mx)
        scale = math.ldexp(1.0, -max_e)
        csum, frac1, frac2 = 1.0, 0.0, 0.0
        for z in (x, y):
            z *= scale
            hi = z * z
            lo = _fma(z, z, -hi)
            s_hi = csum + hi
            s_lo = (csum - s_hi) + hi
            csum = s_hi
            frac1 += lo
            frac2 += s_lo
        h = math.sqrt(csum - 1.0 + (frac1 + frac2))
        hi = -h * h
        lo = _fma(-h, h, -hi)
        s_hi = csum + hi
        s_lo = (csum - s_hi) + hi
        csum = s_hi
        frac1 += lo
        frac2 += s_lo
        z = csum - 1.0 + (frac1 + frac2)
        h += z / (2.0 * h)
        return unit * (h / scale)

    @_jit
    def _gemv2(m0, m1, v0, v1, rows):
        """One row of numpy's (rows, 2) @ (2,): a plain dot for one row, OpenBLAS's fused m0 v0 + (m1 v1) beyond."""
        if rows == 1:
            return m0 * v0 + m1 * v1
        return _fma(m0, v0, m1 * v1)

    @_jit
    def _motion(r, v, w, s, R, g, u_s, u_r, u_sp):
        """BallSystem._motion: A, B of r(t) = r + B t + A t^2 and the time to each ball's next transition."""
        n = s.shape[0]
        A = np.zeros((n, 2))
        B = np.zeros((n, 2))
        trans = np.full(n, math.inf)
        for i in range(n):
            st = s[i]
            vx, vy = v[i, 0], v[i, 1]
            if st == SLIDING:
                ux, uy = vx - R * w[i, 1], vy + R * w[i, 0]
                un = _py_hypot(ux, uy)
                trans[i] = 2 * un / (7 * u_s * g)
                B[i, 0], B[i, 1] = vx, vy
                if un > 0:
                    k = -0.5 * u_s * g / un
                    A[i, 0], A[i, 1] = k * ux, k * uy
            elif st == ROLLING:
                vn = _py_hypot(vx, vy)
                trans[i] = vn / (u_r * g)
                if vn > 0:
                    k = -0.5 * u_r * g / vn
                    A[i, 0], A[i, 1] = k * vx, k * vy
                    B[i, 0], B[i, 1] = vx, vy
            elif st == SPINNING:
                trans[i] = abs(w[i, 2]) * 2 * R / (5 * u_sp * g)
        return A, B, trans

    @_jit
    def _add_row(rows, n_rows, a0, a1, b0, b1, c0, c1, rad, horizon, kind, i, k):
        """Append one |d(t)|^2 = rad^2 quartic (coefficients as `_first_entry_times` forms them) to `rows`."""
        if n_rows == rows.shape[0]:
            grown = np.empty((2 * rows.shape[0], rows.shape[1]))
            grown[:n_rows] = rows[:n_rows]
            rows = grown
        rows[n_rows, 0] = a0 * a0 + a1 * a1
        rows[n_rows, 1] = 2 * (a0 * b0 + a1 * b1)
        rows[n_rows, 2] = (b0 * b0 + b1 * b1) + 2 * (a0 * c0 + a1 * c1)
        rows[n_rows, 3] = 2 * (b0 * c0 + b1 * c1)
        rows[n_rows, 4] = (c0 * c0 + c1 * c1) - rad * rad
        rows[n_rows, 5] = horizon
        rows[n_rows, 6] = kind
        rows[n_rows, 7] = i
        rows[n_rows, 8] = k
        return rows

    @_jit
    def predict_setup(r, v, w, s, balls, now, trans_at, pair, rail, rail_kind, rail_k,
                      p1, seg_dir, seg_len, seg_n, targets, radii, nc, R, g, u_s, u_r, u_sp, two):
        """BallSystem._predict up to the quartics: resets the predictions of `balls`, solves their linear-cushion
        quadratics in place, and returns the quartic rows (a4, a3, a2, a1, a0, horizon, kind, i, k), the companion
        matrices of the batch and whether every row is a true quartic. `two` is 2.0, passed so that `h ** two`
        stays libm's pow (what numpy's scalar power calls) instead of being folded into h * h."""
        A, B, trans = _motion(r, v, w, s, R, g, u_s, u_r, u_sp)
        n = s.shape[0]
        reach_speed = np.empty(n)
        reach_acc = np.empty(n)
        for j in range(n):
            reach_speed[j] = math.hypot(B[j, 0], B[j, 1])  # libm's hypot, as numpy.hypot
            reach_acc[j] = math.hypot(A[j, 0], A[j, 1])
        live = s != POCKETED
        mov = (s == SLIDING) | (s == ROLLING)
        for i in balls:
            trans_at[i] = now + trans[i] if live[i] else math.inf
            pair[i, :] = math.inf
            pair[:, i] = math.inf
            rail[i] = math.inf
        rows = np.empty((32, 9))
        n_rows = 0
        nseg = p1.shape[0]
        ks = np.empty(nseg, dtype=np.int64)
        lt = np.empty(nseg)
        for i in balls:
            if not live[i]:
                continue
            for j in range(n):
                if j == i or not live[j] or not (mov[j] or mov[i]):
                    continue
                horizon = min(trans[i], trans[j])
                if not math.isfinite(horizon):
                    horizon = 60.0
                reach = (reach_speed[i] + reach_speed[j]) * horizon
                reach += (reach_acc[i] + reach_acc[j]) * (horizon * horizon)  # an array's ** 2 is a square
                d0, d1 = r[j, 0] - r[i, 0], r[j, 1] - r[i, 1]
                if math.hypot(d0, d1) - 2 * R <= reach + 1e-9:
                    rows = _add_row(rows, n_rows, A[j, 0] - A[i, 0], A[j, 1] - A[i, 1], B[j, 0] - B[i, 0],
                                    B[j, 1] - B[i, 1], d0, d1, 2 * R, horizon, BALL_BALL, i, j)
                    n_rows += 1
            if not mov[i]:
                continue
            horizon = trans[i] if math.isfinite(trans[i]) else 60.0
            reach = reach_speed[i] * horizon + reach_acc[i] * horizon**two
            # linear cushions: first t > 0 where the signed distance reaches +-R while shrinking
            m = 0
            for k in range(nseg):
                s0 = (r[i, 0] - p1[k, 0]) * seg_n[k, 0] + (r[i, 1] - p1[k, 1]) * seg_n[k, 1]
                if abs(s0) - R <= reach + 1e-9:
                    ks[m] = k
                    lt[m] = s0
                    m += 1
            best, best_k = math.inf, -1
            for q in range(m):
                k, s0 = ks[q], lt[q]
                side = 1.0 if s0 >= 0 else -1.0
                a = _gemv2(seg_n[k, 0], seg_n[k, 1], A[i, 0], A[i, 1], m)
                b = _gemv2(seg_n[k, 0], seg_n[k, 1], B[i, 0], B[i, 1], m)
                t = _quadratic_first_time(a, b, s0 - side * R, side)
                if not (math.isfinite(t) and t <= horizon + 1e-12):
                    continue
                x = (r[i, 0] + t * B[i, 0]) + (t * t) * A[i, 0]
                y = (r[i, 1] + t * B[i, 1]) + (t * t) * A[i, 1]
                along = (x - p1[k, 0]) * seg_dir[k, 0] + (y - p1[k, 1]) * seg_dir[k, 1]
                if along >= 0 and along <= seg_len[k] and t < best:
                    best, best_k = t, k
            if best_k >= 0:
                rail[i] = now + best
                rail_kind[i] = LINEAR
                rail_k[i] = best_k
            # jaw tips and pocket capture circles
            for k in range(targets.shape[0]):
                d0, d1 = r[i, 0] - targets[k, 0], r[i, 1] - targets[k, 1]
                if math.hypot(d0, d1) - radii[k] <= reach + 1e-9:
                    kind, kk = (CIRCULAR, k) if k < nc else (POCKET, k - nc)
                    rows = _add_row(rows, n_rows, A[i, 0], A[i, 1], B[i, 0], B[i, 1], d0, d1, radii[k], horizon,
                                    kind, i, kk)
                    n_rows += 1
        found = rows[:n_rows].copy()
        comp = np.zeros((n_rows, 4, 4))
        quartic = True
        for q in range(n_rows):
            a4 = found[q, 0]
            quartic = quartic and a4 > 1e-18
            comp[q, 0, 0], comp[q, 0, 1] = -found[q, 1] / a4, -found[q, 2] / a4
            comp[q, 0, 2], comp[q, 0, 3] = -found[q, 3] / a4, -found[q, 4] / a4
            comp[q, 1, 0] = comp[q, 2, 1] = comp[q, 3, 2] = 1.0
        return found, comp, quartic

    @_jit
    def _quadratic_first_time(a, b, c, side):
        """physics._quadratic_first_times for one row."""
        out = math.inf
        lin = abs(a) < 1e-15
        disc = b * b - 4 * a * c
        sq = math.sqrt(max(disc, 0.0)) if not math.isnan(disc) else math.nan
        if lin:
            r1, r2 = -c / b, math.inf
        else:
            r1, r2 = (-b - sq) / (2 * a), (-b + sq) / (2 * a)
        ok = lin or disc >= 0
        for root in (r1, r2):
            slope = 2 * a * root + b
            if ok and math.isfinite(root) and root > _EPS_T and side * slope < 0 and root < out:
                out = root
        return out

    @_jit
    def predict_finish(rows, roots, now, pair, rail, rail_kind, rail_k):
        """The rest of BallSystem._predict: each quartic's first falling root (one Newton polish), then the pair and
        rail predictions it improves, in the numpy code's order."""
        for q in range(rows.shape[0]):
            c4, c3, c2, c1, c0 = rows[q, 0], rows[q, 1], rows[q, 2], rows[q, 3], rows[q, 4]
            tt = math.inf
            for m in range(4):
                t = roots[q, m].real
                if not abs(roots[q, m].imag) <= 1e-7 * (1 + abs(t)):
                    t = math.nan
                f = (((c4 * t + c3) * t + c2) * t + c1) * t + c0
                df = ((4 * c4 * t + 3 * c3) * t + 2 * c2) * t + c1
                step = f / df
                if abs(step) < 1e-4:
                    t = t - step
                df = ((4 * c4 * t + 3 * c3) * t + 2 * c2) * t + c1
                if not (t > _EPS_T and df < 0):
                    t = math.inf
                if t < tt:
                    tt = t
            if not (tt <= rows[q, 5] + 1e-12) or not math.isfinite(tt):
                continue
            kind, i, k = int(rows[q, 6]), int(rows[q, 7]), int(rows[q, 8])
            if kind == BALL_BALL:
                a, b = (i, k) if i < k else (k, i)
                if now + tt < pair[a, b]:
                    pair[a, b] = now + tt
            elif now + tt < rail[i]:
                rail[i] = now + tt
                rail_kind[i] = kind
                rail_k[i] = k

    @_jit
    def advance(r, v, w, s, dt, R, g, u_s, u_r, u_sp):
        """BallSystem._advance: every ball dt along its state's closed-form motion, in place."""
        if dt <= 0:
            return
        spin_drop = 5 * u_sp * g / (2 * R) * dt
        k_spin = 5 * u_s * g / (2 * R) * dt
        for i in range(s.shape[0]):
            st = s[i]
            if st == POCKETED or st == STATIONARY:
                continue
            wz = w[i, 2]
            if wz > 0:
                x = wz - spin_drop
                w[i, 2] = 0.0 if 0.0 > x else x  # Python's max(x, 0.0)
            else:
                x = wz + spin_drop
                w[i, 2] = 0.0 if 0.0 < x else x  # min(x, 0.0)
            vx, vy = v[i, 0], v[i, 1]
            if st == SLIDING:
                ux, uy = vx - R * w[i, 1], vy + R * w[i, 0]
                un = _py_hypot(ux, uy)
                hx, hy = (ux / un, uy / un) if un > 0 else (0.0, 0.0)
                a = u_s * g
            elif st == ROLLING:
                vn = _py_hypot(vx, vy)
                hx, hy = (vx / vn, vy / vn) if vn > 0 else (0.0, 0.0)
                a = u_r * g
            else:
                continue
            r[i, 0] = r[i, 0] + vx * dt - 0.5 * a * dt * dt * hx
            r[i, 1] = r[i, 1] + vy * dt - 0.5 * a * dt * dt * hy
            v[i, 0] = vx - a * dt * hx
            v[i, 1] = vy - a * dt * hy
            if st == SLIDING:
                w[i, 0] -= k_spin * hy
                w[i, 1] += k_spin * hx
            else:
                w[i, 0], w[i, 1] = -v[i, 1] / R, v[i, 0] / R

    def _probe_gemv() -> bool:
        """Whether this machine's numpy computes (rows, 2) @ (2,) as `_gemv2` does."""
        rng = np.random.default_rng(0)
        for rows in range(1, 19):
            for _ in range(40):
                M, x = rng.normal(size=(rows, 2)), rng.normal(size=2)
                ours = [_gemv2(M[k, 0], M[k, 1], x[0], x[1], rows) for k in range(rows)]
                if ours != (M @ x).tolist():
                    return False
        return True

    if os.environ.get("ICPRL_POOL_NUMBA", "1") == "0":
        REASON = "disabled by ICPRL_POOL_NUMBA=0"
    elif not _probe_gemv():  # compiles _gemv2 (cached) on import
        REASON = "this machine's numpy matmul rounds unlike the emulation: the numpy path runs"
    else:
        AVAILABLE, REASON = True, ""

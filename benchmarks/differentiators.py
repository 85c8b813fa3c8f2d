"""Throughput of :func:`slidingmode.differentiate` vs a hand-fused Numba loop and plain Python.

Run: ``.venv/bin/python benchmarks/differentiators.py [--samples N] [--repeats R]``.

For each order n = 1..5 and method (euler, taylor, implicit; recursive form)
it times, warm and side by side in one process, best of R repeats:

- ``differentiate``: the library (validation, packing, the compiled driver
  calling the shared kernels, output allocation);
- ``fused``: the same scheme written inline below as one Numba loop (no kernel
  calls, no dispatch), allocating the same output;
- ``python``: the ``fused`` source run as plain Python (``.py_func``) on fewer
  samples.

Target: differentiate <= 1.5x fused.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from numba import njit

from slidingmode._differentiate import differentiate
from slidingmode.algorithms._levant import default_lam, nonrecursive_coefficients, recursive_coefficients
from slidingmode.algorithms._util import upow


@njit(cache=True)
def fused_explicit(samples, c, tau, taylor, out):
    """Recursive RED, Euler or Taylor, everything inline (state in ``z``)."""
    ns = samples.shape[0]
    n = c.shape[0] - 1
    z = np.zeros(n + 1)
    z[0] = samples[0]
    for k in range(ns):
        vprev = samples[k]
        for j in range(n + 1):
            zj = z[j]
            a = zj - vprev
            if j < n:
                q = (n - j) / (n + 1 - j)
                pw = upow(abs(a), q) if a != 0.0 else 0.0  # sqrt for q = 1/2, as the library
                v = -c[j] * (pw if a > 0 else -pw) + z[j + 1]
            else:
                v = -c[j] * (1.0 if a > 0 else (-1.0 if a < 0 else 0.0))
            acc = 0.0
            if taylor:
                cf = tau
                for m in range(2, n - j + 1):
                    cf *= tau / m
                    acc += cf * z[j + m]
            z[j] = zj + tau * v + acc
            out[k, j] = z[j]
            vprev = v


@njit(cache=True)
def fused_implicit(samples, c, tau, out):
    """Implicit Euler RED (non-recursive coefficients ``c``), root finding inline."""
    ns = samples.shape[0]
    n = c.shape[0] - 1
    h = tau
    z = np.zeros(n + 1)
    z[0] = samples[0]
    a = np.empty(n + 1)
    for j in range(n + 1):
        a[j] = h ** (j + 1) * c[j]
    for k in range(ns):
        f = samples[k]
        if n == 1:
            b = z[0] + h * z[1] - f
            ab = abs(b)
            if ab <= a[1]:
                z[1] -= b / h
                z[0] = f
            else:
                d = ab - a[1]
                rho = 2.0 * d / (a[0] + math.sqrt(a[0] * a[0] + 4.0 * d))
                s = 1.0 if b > 0 else -1.0
                z[1] -= h * c[1] * s
                z[0] = f + s * rho * rho
        else:
            b = z[n]
            for m in range(n - 1, -1, -1):
                b = z[m] + h * b
            b -= f
            ab = abs(b)
            if ab <= a[n]:
                sset, s, x = b / a[n], 0.0, 0.0
            else:
                s = 1.0 if b > 0 else -1.0
                sset = s
                d = ab - a[n]
                x = d ** (1.0 / (n + 1))
                for j in range(n):
                    cand = (d / a[j]) ** (1.0 / (n - j))
                    x = min(x, cand)
                for _ in range(60):
                    P, dP = 1.0, 0.0
                    for j in range(n):
                        dP = dP * x + P
                        P = P * x + a[j]
                    dP = dP * x + P
                    P = P * x - d
                    if P <= 0.0:
                        break
                    xn = x - P / dP
                    if xn >= x:
                        break
                    done = x - xn <= 1e-15 * x
                    x = xn
                    if done:
                        break
            z[n] -= h * c[n] * sset
            for j in range(n - 1, 0, -1):
                z[j] += h * (-c[j] * s * x ** (n - j) + z[j + 1])
            z[0] = f + s * x ** (n + 1)
        for j in range(n + 1):
            out[k, j] = z[j]


def run_fused(method, samples, n, L, tau):
    lam = default_lam(n)
    out = np.empty((samples.shape[0], n + 1))
    if method == "implicit":
        fused_implicit(samples, nonrecursive_coefficients(lam, L), tau, out)
    else:
        fused_explicit(samples, recursive_coefficients(lam, L), tau, method == "taylor", out)
    return out


def run_python(method, samples, n, L, tau):
    lam = default_lam(n)
    out = np.empty((samples.shape[0], n + 1))
    if method == "implicit":
        fused_implicit.py_func(samples, nonrecursive_coefficients(lam, L), tau, out)
    else:
        fused_explicit.py_func(samples, recursive_coefficients(lam, L), tau, method == "taylor", out)
    return out


def best(fns, repeats):
    """Best time of each callable over ``repeats`` rounds, interleaved so load spikes hit all."""
    times = np.full(len(fns), np.inf)
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            times[i] = min(times[i], time.perf_counter() - t0)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200_000)
    ap.add_argument("--python-samples", type=int, default=2_000)
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    tau, L = 1e-3, 10.0
    t = np.arange(args.samples) * tau
    f = np.sin(t) + 0.5 * np.sin(2.1 * t)
    fp = f[: args.python_samples].copy()

    print(f"samples={args.samples} (python {args.python_samples}), best of {args.repeats}, "
          "ns per sample; recursive form")
    head = (f"{'n':>2} {'method':>9} {'differentiate':>14} {'fused':>8} {'python':>9} "
            f"{'diff/fused':>11} {'python/diff':>12} {'Msamples/s':>11}")
    print(head)
    print("-" * len(head))
    worst = 0.0
    for n in range(1, 6):
        for method in ("euler", "taylor", "implicit"):
            lib = differentiate(f, tau, order=n, L=L, method=method).z  # warm up (compile)
            ref = run_fused(method, f, n, L, tau)
            # the fused loop is the same arithmetic: check it really is the same scheme (to round-off,
            # which the implicit scheme amplifies by about tau^(1-n) on z_n, MODELS.md §2.3)
            scale = np.abs(ref[:2000]).max(axis=0)
            assert np.allclose(lib[:2000], ref[:2000], rtol=1e-9, atol=1e-9 * scale), (n, method)
            t_lib, t_fus = best([lambda n=n, method=method: differentiate(f, tau, order=n, L=L, method=method),
                                 lambda n=n, method=method: run_fused(method, f, n, L, tau)],
                                args.repeats) / args.samples
            t_py = best([lambda n=n, method=method: run_python(method, fp, n, L, tau)], 3)[0] / fp.size
            worst = max(worst, t_lib / t_fus)
            print(f"{n:>2} {method:>9} {t_lib * 1e9:>14.1f} {t_fus * 1e9:>8.1f} {t_py * 1e9:>9.0f} "
                  f"{t_lib / t_fus:>11.2f} {t_py / t_lib:>12.0f} {1e-6 / t_lib:>11.2f}")
    print(f"worst differentiate/fused ratio: {worst:.2f} (target <= 1.5)")


if __name__ == "__main__":
    main()

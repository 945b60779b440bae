"""Benchmark: fourier1 fits per second, ours (vectorised variable projection) vs curve_fit.

2,000 synthetic noisy cycles (60–200 samples, w within ±15 % of 2π/N). The reference fits each
cycle with a plain ``scipy.optimize.curve_fit`` (default settings) started, as the method says, from
the linear fit at w = 2π/N. Prints cycles per second of both, their ratio (target ≥ 3) and how far
the two answers are apart.

Run: ``.venv/bin/python benchmarks/bench_fourier.py``
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit

from waistmodel.model.fourier import fit_cycles, fourier1

N_CYCLES = 2000
REPEATS = 3


def make_cycles(count: int, seed: int = 2023) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    cycles = []
    for _ in range(count):
        n = int(rng.integers(60, 200))
        w = 2 * np.pi / n * rng.uniform(0.85, 1.15)
        i = np.arange(n)
        amplitude, phase = rng.uniform(20, 100), rng.uniform(-np.pi, np.pi)
        cycles.append(rng.normal(0, 10) + amplitude * np.cos(w * i + phase) + rng.normal(0, 1.5, n))
    return cycles


def curve_fit_all(cycles: list[np.ndarray]) -> np.ndarray:
    out = np.full((len(cycles), 4), np.nan)
    for k, y in enumerate(cycles):
        i = np.arange(y.size, dtype=float)
        w0 = 2 * np.pi / y.size
        basis = np.column_stack([np.ones_like(i), np.cos(w0 * i), np.sin(w0 * i)])
        start = [*np.linalg.lstsq(basis, y, rcond=None)[0], w0]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", OptimizeWarning)
                out[k] = curve_fit(fourier1, i, y, p0=start)[0]
        except RuntimeError:
            pass
    return out


def best_time(function, *args) -> tuple[float, object]:
    times, result = [], None
    for _ in range(REPEATS):
        start = time.perf_counter()
        result = function(*args)
        times.append(time.perf_counter() - start)
    return min(times), result


def main() -> None:
    cycles = make_cycles(N_CYCLES)
    fit_cycles(cycles[:10])  # warm-up
    ours_s, table = best_time(fit_cycles, cycles)
    theirs_s, reference = best_time(curve_fit_all, cycles)
    ours = table[["a0", "a1", "b1", "w"]].to_numpy()
    ok = np.isfinite(reference).all(axis=1)
    rel_w = np.abs(ours[ok, 3] - reference[ok, 3]) / reference[ok, 3]
    amp = np.hypot(ours[ok, 1], ours[ok, 2])
    rel_amp = np.abs(amp - np.hypot(reference[ok, 1], reference[ok, 2])) / amp
    print(f"cycles: {N_CYCLES} (60-200 samples each), best of {REPEATS} runs")
    for name, seconds in (
        ("ours (variable projection)", ours_s),
        ("curve_fit per cycle", theirs_s),
    ):
        print(f"{name:<27} {seconds:.3f} s, {N_CYCLES / seconds:>9,.0f} cycles/s")
    print(f"speed-up: {theirs_s / ours_s:.1f}x (target >= 3x)")
    print(
        f"agreement with curve_fit over {ok.sum()} cycles it fitted: max relative difference "
        f"w {rel_w.max():.1e}, amplitude {rel_amp.max():.1e}"
    )


if __name__ == "__main__":
    main()

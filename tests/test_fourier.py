"""The fourier1 fit: exact on exact data, equal to a tight least-squares solve, robust start."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

from waistmodel.errors import InputError
from waistmodel.model.fourier import MIN_FIT_POINTS, fit_cycles, fit_fourier1, fourier1

PARAMS = ("a0", "a1", "b1", "w")


def noisy_cycles(count, seed=0, noise_mm=1.5):
    """Cycles of 60-200 samples, w near 2π/N, random centre/amplitude/phase, white noise."""
    rng = np.random.default_rng(seed)
    cycles, truth = [], []
    for _ in range(count):
        n = int(rng.integers(60, 200))
        w = 2 * np.pi / n * rng.uniform(0.85, 1.15)
        a0, amp, phi = rng.normal(0, 10), rng.uniform(20, 100), rng.uniform(-np.pi, np.pi)
        i = np.arange(n)
        cycles.append(a0 + amp * np.cos(w * i + phi) + rng.normal(0, noise_mm, n))
        truth.append((a0, amp * np.cos(phi), -amp * np.sin(phi), w))
    return cycles, np.array(truth)


def tight_least_squares(y, w_start):
    """Reference: scipy least_squares on all four parameters, tight tolerances, good start."""
    i = np.arange(y.size, dtype=float)
    basis = np.column_stack([np.ones_like(i), np.cos(w_start * i), np.sin(w_start * i)])
    linear = np.linalg.lstsq(basis, y, rcond=None)[0]
    result = least_squares(
        lambda p: fourier1(i, *p) - y,
        x0=[*linear, w_start],
        method="lm",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=10000,
    )
    return result.x


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(20, 400),
    ratio=st.floats(0.8, 1.25),
    a0=st.floats(-50, 50),
    amplitude=st.floats(5, 150),
    phase=st.floats(-np.pi, np.pi),
)
def test_exact_fourier1_data_is_recovered_exactly(n, ratio, a0, amplitude, phase):
    w = 2 * np.pi / n * ratio
    i = np.arange(n)
    a1, b1 = amplitude * np.cos(phase), -amplitude * np.sin(phase)
    fit = fit_fourier1(fourier1(i, a0, a1, b1, w))
    assert fit["w"] == pytest.approx(w, rel=1e-9)
    assert fit["amplitude"] == pytest.approx(amplitude, rel=1e-8)
    for name, value in (("a0", a0), ("a1", a1), ("b1", b1)):
        assert fit[name] == pytest.approx(value, abs=1e-7 * amplitude), name
    assert fit["r2"] == pytest.approx(1.0, abs=1e-12)
    assert fit["rmse"] < 1e-8 * amplitude


@pytest.mark.parametrize("start_factor", [None, 2.0, 0.5])
def test_agrees_with_a_tight_least_squares_solve_even_from_a_poor_start(start_factor):
    cycles, truth = noisy_cycles(25, seed=3)
    starts = None if start_factor is None else truth[:, 3] * start_factor
    table = fit_cycles(cycles, w_start=starts)
    for k, y in enumerate(cycles):
        reference = tight_least_squares(y, truth[k, 3])
        ours = table.loc[k, list(PARAMS)].to_numpy(float)
        # 1e-6 relative: to the amplitude for a0, a1, b1 (a0 may be near 0), to w for w
        scale = np.array([np.hypot(reference[1], reference[2])] * 3 + [reference[3]])
        assert np.all(np.abs(ours - reference) <= 1e-6 * scale), (k, ours, reference)


def test_a_batch_gives_the_same_fits_as_one_at_a_time():
    cycles, _ = noisy_cycles(12, seed=5)
    batch = fit_cycles(cycles, rate_hz=120.0)
    for k, y in enumerate(cycles):
        single = fit_fourier1(y, rate_hz=120.0)
        for column in batch.columns:
            assert batch.loc[k, column] == pytest.approx(single[column], rel=1e-9, abs=1e-9)


def test_goodness_of_fit_and_frequency_in_hz_follow_their_definitions():
    cycles, _ = noisy_cycles(5, seed=7, noise_mm=4.0)
    table = fit_cycles(cycles, rate_hz=100.0)
    for k, y in enumerate(cycles):
        row = table.loc[k]
        resid = y - fourier1(np.arange(y.size), row.a0, row.a1, row.b1, row.w)
        sse, sst = (resid**2).sum(), ((y - y.mean()) ** 2).sum()
        assert row.N == y.size
        assert row.r2 == pytest.approx(1 - sse / sst, rel=1e-12)
        assert row.rmse == pytest.approx(np.sqrt(sse / (y.size - 4)), rel=1e-10)
        assert row.amplitude == pytest.approx(np.hypot(row.a1, row.b1), rel=1e-12)
        assert row.w_hz == pytest.approx(row.w * 100.0 / (2 * np.pi), rel=1e-12)
        # the fit is a least-squares optimum: the residual is orthogonal to the model's gradient
        i = np.arange(y.size)
        jac = np.column_stack(
            [np.ones(y.size), np.cos(row.w * i), np.sin(row.w * i),
             i * (row.b1 * np.cos(row.w * i) - row.a1 * np.sin(row.w * i))]
        )  # fmt: skip
        gradient = jac.T @ resid / (np.linalg.norm(jac, axis=0) * np.linalg.norm(resid))
        assert np.abs(gradient).max() < 1e-8


def test_a_partial_cycle_is_fitted_and_tiny_fragments_get_nan():
    i = np.arange(70)  # 0.6 of a revolution of a 117-sample cycle
    y = 8.0 + 38.0 * np.cos(0.0536 * i) - 5.0 * np.sin(0.0536 * i)
    table = fit_cycles([y, y[: MIN_FIT_POINTS - 1]])
    assert table.loc[0, "w"] == pytest.approx(0.0536, rel=1e-8)
    assert table.loc[1, "N"] == MIN_FIT_POINTS - 1
    assert table.loc[1, ["a0", "w", "r2", "rmse"]].isna().all()


def test_bad_arguments_are_refused_with_a_message_naming_them():
    with pytest.raises(InputError, match="segments"):
        fit_cycles([])
    with pytest.raises(InputError, match="NaN"):
        fit_cycles([np.array([1.0, np.nan, 2.0, 3.0, 4.0, 5.0])])
    with pytest.raises(InputError, match="w_start"):
        fit_cycles([np.arange(10.0)], w_start=4.0)
    with pytest.raises(InputError, match="rate_hz"):
        fit_cycles([np.arange(10.0)], rate_hz=-1.0)

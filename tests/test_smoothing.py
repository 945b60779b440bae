"""The numpy Butterworth low-pass and cubic spline give scipy's bits; ingest imports no scipy."""

import subprocess
import sys

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.linalg import solve_banded
from scipy.signal import butter, sosfilt, sosfilt_zi, sosfiltfilt

from waistmodel import synth
from waistmodel.ingest import pelvis, smoothing

RNG = np.random.default_rng(20261215)


def walk(n, k, scale=10.0):
    """A random walk (n, k) about 500 mm, like a marker coordinate."""
    return 500.0 + scale * np.cumsum(RNG.normal(size=(n, k)), axis=0)


@pytest.mark.parametrize("order", range(9))
def test_butter_design_is_scipys_to_the_bit(order):
    for rate in (50.0, 60.0, 100.0, 120.0, 200.0, 250.0, 1000.0, 148.0):
        for cutoff in (0.01, 0.5, 3.0, 6.0, 6.25, 10.0, 12.5, 20.0, 0.4999 * rate):
            if not cutoff < rate / 2:
                continue
            expected = butter(order, cutoff, btype="low", fs=rate, output="sos")
            got = smoothing.butter_lowpass_sos(order, cutoff, rate)
            assert got.shape == expected.shape and np.array_equal(got, expected), (rate, cutoff)


def test_butter_refuses_what_scipy_refuses():
    for cutoff in (0.0, 30.0, 31.0, -1.0):
        with pytest.raises(ValueError):
            butter(2, cutoff, btype="low", fs=60.0, output="sos")
        with pytest.raises(ValueError):
            smoothing.butter_lowpass_sos(2, cutoff, 60.0)
    with pytest.raises(ValueError):
        smoothing.butter_lowpass_sos(1.5, 6.0, 60.0)


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
def test_sosfilt_zi_and_sosfilt_are_scipys_to_the_bit(order):
    sos = butter(order, 6.0, btype="low", fs=100.0, output="sos")
    assert np.array_equal(smoothing.sosfilt_zi(sos), sosfilt_zi(sos))
    x = walk(400, 5)
    zi = RNG.normal(size=(len(sos), 2, 5)) * 100
    expected, _ = sosfilt(sos, x, axis=0, zi=zi)
    assert np.array_equal(smoothing.sosfilt(sos, x, zi), expected)


@pytest.mark.parametrize(
    ("order", "cutoff", "rate"),
    [(2, 6.0, 60.0), (2, 6.0, 100.0), (2, 6.0, 120.0), (1, 6.0, 60.0), (3, 6.0, 100.0),
     (4, 10.0, 120.0), (2, 0.5, 250.0), (5, 20.0, 100.0), (2, 29.0, 60.0), (0, 6.0, 60.0)],
)  # fmt: skip
def test_sosfiltfilt_is_scipys_to_the_bit(order, cutoff, rate):
    sos = butter(order, cutoff, btype="low", fs=rate, output="sos")
    default = 3 * (2 * len(sos) + 1)  # lowpass's padlen
    for n in (1, 2, 3, 7, 16, 101, 1200):
        for k in (1, 3, 12):
            x = walk(n, k)
            for padlen in sorted({0, 1, n // 2, min(default, n - 1), n - 1}):
                if not 0 <= padlen < n:
                    continue
                expected = sosfiltfilt(sos, x, axis=0, padlen=padlen)
                got = smoothing.sosfiltfilt(sos, x, padlen)
                assert np.array_equal(got, expected), (n, k, padlen)
    one_d = walk(300, 1)[:, 0]
    expected = sosfiltfilt(sos, one_d, padlen=default)
    assert np.array_equal(smoothing.sosfiltfilt(sos, one_d, default), expected)


def test_sosfiltfilt_keeps_signed_zeros_steps_and_constants():
    sos = butter(2, 6.0, btype="low", fs=60.0, output="sos")
    x = np.zeros((200, 6))
    x[:, 1] = -0.0
    x[100:, 2] = 1000.0  # a step
    x[:, 3] = 123.456  # constant
    x[::2, 4] = -0.0
    x[:, 5] = np.where(np.arange(200) % 7 == 0, 1e-300, -1e300)
    for padlen in (0, 15, 199):
        expected = sosfiltfilt(sos, x, axis=0, padlen=padlen)
        got = smoothing.sosfiltfilt(sos, x, padlen)
        assert np.array_equal(np.signbit(got), np.signbit(expected))
        assert np.array_equal(got, expected)


def test_sosfiltfilt_refuses_a_pad_as_long_as_the_signal():
    sos = butter(2, 6.0, btype="low", fs=60.0, output="sos")
    with pytest.raises(ValueError, match="padlen"):
        smoothing.sosfiltfilt(sos, walk(15, 2), 15)


def spline_cases():
    yield np.array([0.0, 1.0]), [-1.0, 0.0, 0.5, 1.0, 2.0]  # n == 2: the line
    yield np.array([2.0, 5.0, 6.0]), [0.0, 2.0, 3.0, 5.5, 6.0, 9.0]  # n == 3: the parabola
    yield np.array([0.0, 1.0, 3.0, 4.0]), np.linspace(-2, 6, 33)
    yield np.array([0.0, 0.5, 0.75, 4.0, 4.1]), np.linspace(-1, 5, 61)
    for n in (6, 50, 3000):  # frames of a marker with gaps, evaluated in the gaps and beyond
        frames = np.flatnonzero(RNG.random(n + n // 5) > 0.17)[:n]
        yield frames, np.arange(frames[0] - 4, frames[-1] + 5)
    x = np.cumsum(RNG.uniform(0.01, 3.0, 200))
    yield x, np.concatenate([x, (x[:-1] + x[1:]) / 2, [x[0] - 10.0, x[-1] + 10.0]])


@pytest.mark.parametrize("case", range(8))
def test_cubic_spline_is_scipys_to_the_bit(case):
    x, x_new = list(spline_cases())[case]
    x_new = np.asarray(x_new, dtype=float)
    for y in (walk(len(x), 3, 100.0), walk(len(x), 1)[:, 0], np.zeros((len(x), 2))):
        if y.ndim == 2 and y.shape[1] == 2:
            y[::2, 1] = -0.0
        expected = CubicSpline(x, y, axis=0)(x_new)
        got = smoothing.cubic_spline(x, y, x_new)
        assert got.shape == expected.shape
        assert np.array_equal(got, expected) and np.array_equal(
            np.signbit(got), np.signbit(expected)
        )


def test_cubic_spline_at_knots_nan_and_integer_knots():
    x = np.array([0, 1, 2, 4, 7, 8, 9, 12])
    y = walk(len(x), 3)
    points = np.array([np.nan, 0.0, 12.0, 4.0, 3.0, np.inf, -np.inf, 12.0 - 1e-12])
    with np.errstate(invalid="ignore"):
        expected = CubicSpline(x, y, axis=0)(points)
        got = smoothing.cubic_spline(x, y, points)
    assert np.array_equal(got, expected, equal_nan=True)
    assert np.isnan(got[0]).all() and np.array_equal(got[[1, 3]], y[[0, 3]])
    with pytest.raises(ValueError):
        smoothing.cubic_spline([0.0, 1.0, 1.0], np.zeros((3, 1)), [0.5])
    with pytest.raises(ValueError):
        smoothing.cubic_spline([0.0, 1.0, 2.0], np.array([[0.0], [np.nan], [1.0]]), [0.5])


def test_tridiagonal_solve_is_lapacks_to_the_bit():
    for n in (2, 3, 4, 9, 200, 2000):
        for dominant in (True, False):  # the spline's system, and one that needs row interchanges
            d = RNG.uniform(2, 10, n) if dominant else RNG.normal(size=n)
            du, dl = RNG.normal(size=n - 1), RNG.normal(size=n - 1)
            b = RNG.normal(size=(n, 3)) * 100
            b[:: max(2, n // 3)] = -0.0
            banded = np.zeros((3, n))
            banded[0, 1:], banded[1], banded[2, :-1] = du, d, dl
            expected = solve_banded((1, 1), banded, b, check_finite=False)
            got = smoothing._gtsv(dl.tolist(), d.tolist(), du.tolist(), b)
            assert np.array_equal(got, expected) and np.array_equal(
                np.signbit(got), np.signbit(expected)
            )


def scipy_fill_short_gaps(values, max_gap_frames):
    """The former scipy ``fill_short_gaps``: the reference."""
    values = np.array(values, dtype=float)
    missing = np.isnan(values).any(axis=1)
    runs = pelvis.nan_runs(missing)
    interior = (runs[:, 0] > 0) & (runs[:, 1] < values.shape[0])
    short = runs[interior & (runs[:, 1] - runs[:, 0] <= max_gap_frames)]
    known = np.flatnonzero(~missing)
    spline = CubicSpline(known, values[known], axis=0)
    for start, stop in short:
        values[start:stop] = spline(np.arange(start, stop))
    return values


@pytest.mark.parametrize("index", [0, 1, 5, 9])
def test_pelvis_fill_and_lowpass_of_demo_trials_are_scipys(index):
    spec = synth.demo_specs(20)[index]
    trial = synth.simulate(spec)
    waist = trial["points_mm"][:, :4].astype(float)
    gaps, max_gap = 0, round(0.1 * spec.rate_hz)  # the default max_gap_s
    for m in range(4):
        filled, mask = pelvis.fill_short_gaps(waist[:, m], max_gap)
        if mask.any():
            gaps += 1
            expected = scipy_fill_short_gaps(waist[:, m], max_gap)
            assert np.array_equal(filled, expected, equal_nan=True)
        waist[:, m] = filled
    assert gaps > 0
    segment = np.nan_to_num(waist.reshape(-1, 12))  # long gaps and trial ends aside
    for order_total, cutoff in ((4, 6.0), (6, 6.0), (4, 10.0), (2, 3.0)):
        sos = butter(order_total // 2, cutoff, btype="low", fs=spec.rate_hz, output="sos")
        padlen = min(3 * (2 * len(sos) + 1), segment.shape[0] - 1)
        expected = sosfiltfilt(sos, segment, axis=0, padlen=padlen)
        got = pelvis.lowpass(segment, spec.rate_hz, cutoff, order_total)
        assert np.array_equal(got, expected)


def test_ingest_imports_no_scipy():
    code = (
        "import sys, numpy as np\n"
        "import waistmodel.ingest.stage\n"
        "from waistmodel.ingest import pelvis\n"
        "t = np.arange(2000.0)\n"
        "v = np.column_stack([np.sin(t / 50), np.cos(t / 70), t])\n"
        "v[500:504] = np.nan\n"
        "v, _ = pelvis.fill_short_gaps(v, 6)\n"
        "pelvis.lowpass(v, 100.0, 6.0, 4)\n"
        "assert not [m for m in sys.modules if m.startswith('scipy')], 'scipy imported'\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr

"""The Butterworth low-pass and the gap-filling cubic spline of the pelvis algorithm, in numpy.

:func:`butter_lowpass_sos` and :func:`sosfiltfilt` are ``scipy.signal.butter(order, cutoff_hz,
btype="low", fs=rate_hz, output="sos")`` and ``scipy.signal.sosfiltfilt(sos, x, axis=0,
padlen=padlen)``; :func:`cubic_spline` is ``scipy.interpolate.CubicSpline(x, y, axis=0)(x_new)``
(not-a-knot ends). They are transcriptions of scipy 1.17's code path, operation for operation, so
their results are bit-identical to scipy's (``tests/test_smoothing.py`` checks it with
``np.array_equal`` over many inputs): importing ``scipy.signal`` and ``scipy.interpolate`` costs
the ingest process about 0.9 s, more than all its work. The spline's tridiagonal solve is
LAPACK's ``dgtsv`` transcribed too (:func:`_gtsv`); only a spline through exactly three points
still imports ``scipy.linalg`` for its dense solve.
"""

from __future__ import annotations

import numpy as np

__all__ = ["butter_lowpass_sos", "cubic_spline", "sosfilt", "sosfilt_zi", "sosfiltfilt"]


# ---------------------------------------------------------------- Butterworth design (butter)


def _cplxreal(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The complex-pair halves (positive imaginary parts) and the real values of ``z``, sorted
    (``scipy.signal._filter_design._cplxreal``)."""
    z = np.atleast_1d(z)
    if z.size == 0:
        return z, z
    tol = 100 * np.finfo((1.0 * z).dtype).eps
    z = z[np.lexsort((abs(z.imag), z.real))]
    real_indices = abs(z.imag) <= tol * abs(z)
    zr = z[real_indices].real
    if len(zr) == len(z):
        return np.array([]), zr
    z = z[~real_indices]
    zp = z[z.imag > 0]
    zn = z[z.imag < 0]
    if len(zp) != len(zn):
        raise ValueError("Array contains complex value with no matching conjugate.")
    same_real = np.diff(zp.real) <= tol * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    run_starts = np.nonzero(diffs > 0)[0]
    run_stops = np.nonzero(diffs < 0)[0]
    for i in range(len(run_starts)):
        start = run_starts[i]
        stop = run_stops[i] + 1
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if any(abs(zp - zn.conj()) > tol * abs(zn)):
        raise ValueError("Array contains complex value with no matching conjugate.")
    return (zp + zn.conj()) / 2, zr


def _poly(zeros) -> np.ndarray:
    """Polynomial coefficients from its roots (``scipy.signal._polyutils.poly``)."""
    zeros = np.atleast_1d(np.asarray(zeros))
    if zeros.shape[0] == 0:
        return np.asarray(1.0, dtype=np.real(zeros).dtype)
    a = np.ones((1,), dtype=zeros.dtype)
    one = np.ones_like(zeros[0])
    for zero in zeros:
        a = np.convolve(a, np.stack((one, -zero)), mode="full")
    if np.iscomplexobj(a):
        roots = np.asarray(zeros, dtype=np.complex128)
        if np.all(np.sort(np.imag(roots)) == np.sort(np.imag(np.conj(roots)))):
            a = np.array(np.real(a), copy=True)
    return a


def _single_sos(z, p) -> np.ndarray:
    """One section (6,) of unit gain from its zeros and poles (``_single_zpksos`` + ``zpk2tf``)."""
    z, p = np.asarray(z), np.asarray(p)
    k = np.atleast_1d(np.asarray(1, dtype=np.result_type(np.real(z), np.real(p), 1)))
    b = np.multiply(k, _poly(np.atleast_1d(z)))
    a = np.atleast_1d(np.asarray(_poly(p)))
    sos = np.zeros(6)
    sos[3 - len(b) : 3] = b
    sos[6 - len(a) : 6] = a
    return sos


def _nearest(fro: np.ndarray, to, which: str):
    """Index in ``fro`` of the value nearest ``to`` (of kind ``which``: real, complex, any)."""
    order = np.argsort(np.abs(fro - to))
    if which == "any":
        return order[0]
    mask = np.isreal(fro[order])
    if which == "complex":
        mask = ~mask
    return order[np.nonzero(mask)[0][0]]


def _zpk2sos(z: np.ndarray, p: np.ndarray, k) -> np.ndarray:
    """Second-order sections of a digital filter, pairing ``nearest`` (``zpk2sos``)."""
    z, p, k = np.asarray(z), np.asarray(p), np.asarray(k)
    if len(z) == len(p) == 0:
        return np.asarray([[k, 0.0, 0.0, 1.0, 0.0, 0.0]])
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p = np.concatenate((p, [0.0]))
        z = np.concatenate((z, [0.0]))
    z = np.concatenate(_cplxreal(z))
    p = np.concatenate(_cplxreal(p))
    if not np.isreal(k):
        raise ValueError("k must be real")
    k = k.real

    def idx_worst(p):  # digital: the pole nearest the unit circle
        return np.argmin(np.abs(1 - np.abs(p)))

    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):  # the "worst" sections last
        p1_idx = idx_worst(p)
        p1 = p[p1_idx]
        p = np.delete(p, p1_idx)
        if np.isreal(p1) and np.isreal(p).sum() == 0:  # the last real pole
            z1_idx = _nearest(z, p1, "real")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sos[si] = _single_sos([z1, 0], [p1, 0])
        elif (
            len(p) + 1 == len(z)
            and not np.isreal(p1)
            and np.isreal(p).sum() == 1
            and np.isreal(z).sum() == 1
        ):  # one real pole and one real zero left: pair with a complex zero
            z1_idx = _nearest(z, p1, "complex")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sos[si] = _single_sos([z1, z1.conj()], [p1, p1.conj()])
        else:
            if np.isreal(p1):
                prealidx = np.flatnonzero(np.isreal(p))
                p2_idx = prealidx[idx_worst(p[prealidx])]
                p2 = p[p2_idx]
                p = np.delete(p, p2_idx)
            else:
                p2 = p1.conj()
            if len(z) > 0:
                z1_idx = _nearest(z, p1, "any")
                z1 = z[z1_idx]
                z = np.delete(z, z1_idx)
                if not np.isreal(z1):
                    sos[si] = _single_sos([z1, z1.conj()], [p1, p2])
                elif len(z) > 0:
                    z2_idx = _nearest(z, p1, "real")
                    z2 = z[z2_idx]
                    z = np.delete(z, z2_idx)
                    sos[si] = _single_sos([z1, z2], [p1, p2])
                else:
                    sos[si] = _single_sos([z1], [p1, p2])
            else:
                sos[si] = _single_sos([], [p1, p2])
    sos[0][:3] *= k
    return sos


def butter_lowpass_sos(order: int, cutoff_hz: float, rate_hz: float) -> np.ndarray:
    """Digital Butterworth low-pass of ``order`` as second-order sections (n_sections, 6).

    The same bits as ``scipy.signal.butter(order, cutoff_hz, btype="low", fs=rate_hz,
    output="sos")``: analog prototype, pre-warp, lowpass scaling, bilinear transform, pairing.
    """
    if abs(int(order)) != order:
        raise ValueError("Filter order must be a nonnegative integer")
    wn = np.asarray(cutoff_hz, dtype=np.float64)
    fs = float(rate_hz)
    wn = wn / (fs / 2)
    if np.any(wn <= 0) or np.any(wn >= 1):
        raise ValueError(
            f"Digital filter critical frequencies must be 0 < Wn < fs/2 (fs={fs} -> fs/2={fs / 2})"
        )
    # analog prototype (buttap): poles on the unit circle, the middle one exactly real
    m = np.arange(-order + 1, order, 2, dtype=np.float64)
    p = -np.exp(1j * np.pi * m / (2 * order))
    z = np.asarray([], dtype=np.float64)
    k = 1.0
    # pre-warp, then lp2lp_zpk
    fs = 2.0
    wo = float(2 * fs * np.tan(np.pi * wn / fs))
    degree = p.shape[0] - z.shape[0]
    z, p, k = wo * z, wo * p, k * wo**degree
    # bilinear_zpk
    fs2 = 2.0 * fs
    z_z = (fs2 + z) / (fs2 - z)
    p_z = (fs2 + p) / (fs2 - p)
    z_z = np.concatenate((z_z, -np.ones(degree)))
    k_z = k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))
    return _zpk2sos(z_z, p_z, k_z)


# ---------------------------------------------------------------- zero-phase filter (sosfiltfilt)


def _lfilter_zi(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Steady-state initial state of one section (b, a of 3, ``a[0] == 1``) for a unit step
    (``lfilter_zi``)."""
    n = max(a.shape[0], b.shape[0])
    companion = np.zeros((n - 1, n - 1))  # scipy.linalg.companion(a)
    companion[0, :] = -a[1:] / (1.0 * a[0:1])
    companion[np.arange(1, n - 1), np.arange(0, n - 2)] = 1
    i_minus_a = np.eye(n - 1) - companion.T
    return np.linalg.solve(i_minus_a, b[1:] - a[1:] * b[0])


def sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """Initial states (n_sections, 2) for a unit step's steady state (``sosfilt_zi``)."""
    zi = np.empty((sos.shape[0], 2), dtype=sos.dtype)
    scale = 1.0
    for section in range(sos.shape[0]):
        b = sos[section, :3]
        a = sos[section, 3:]
        zi[section, ...] = scale * _lfilter_zi(b, a)
        scale *= np.sum(b) / np.sum(a)
    return zi


def sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """Filter the columns of ``x`` (n_samples, k) through the sections from the states ``zi``
    (n_sections, 2, k); returns the filtered copy (n_samples, k).

    scipy's compiled ``_sosfilt`` loop (direct form II transposed), the same operations in the
    same order on Python floats (IEEE doubles): one column, then one section over the whole
    column before the next (a section's output at a sample depends on nothing later). About 5 ms
    per section for 12 columns of 3600 samples, faster than numpy on rows of 12.
    """
    x = np.asarray(x, dtype=np.float64)
    columns = x.reshape(x.shape[0], -1).T.tolist()
    for s, (b0, b1, b2, _, a1, a2) in enumerate(sos.tolist()):
        states = zip(zi[s, 0].ravel().tolist(), zi[s, 1].ravel().tolist(), strict=True)
        for j, (z0, z1) in enumerate(states):
            out = []
            keep = out.append
            for x_n in columns[j]:
                y_n = b0 * x_n + z0
                z0 = b1 * x_n - a1 * y_n + z1
                z1 = b2 * x_n - a2 * y_n
                keep(y_n)
            columns[j] = out
    y = np.array(columns, dtype=np.float64).T
    return np.ascontiguousarray(y).reshape(x.shape)


def _odd_ext(x: np.ndarray, n: int) -> np.ndarray:
    """``x`` extended by ``n`` samples at each end, point-reflected about its end values."""
    if n < 1:
        return x
    if n > x.shape[0] - 1:
        raise ValueError(
            f"The extension length n ({n}) is too big. It must not exceed x.shape[axis]-1, "
            f"which is {x.shape[0] - 1}."
        )
    left = 2 * x[0:1] - x[n:0:-1]
    right = 2 * x[-1:] - x[-2 : -(n + 2) : -1]
    return np.concatenate((left, x, right), axis=0)


def sosfiltfilt(sos: np.ndarray, x: np.ndarray, padlen: int) -> np.ndarray:
    """Zero-phase filter of ``x`` along axis 0: forward then backward through the sections, with
    an odd extension of ``padlen`` samples at each end (``sosfiltfilt(sos, x, axis=0,
    padlen=padlen)``)."""
    sos = np.asarray(sos, dtype=np.float64)
    x = np.asarray(x)
    if x.ndim == 0:
        raise ValueError("x must be at least 1-D")
    if sos.ndim != 2 or sos.shape[1] != 6 or not np.all(sos[:, 3] == 1):
        raise ValueError("sos must be shape (n_sections, 6) with sos[:, 3] all ones")
    if x.shape[0] <= padlen:
        raise ValueError(
            f"The length of the input vector x must be greater than padlen, which is {padlen}."
        )
    shape = x.shape
    ext = _odd_ext(x.reshape(shape[0], -1), padlen)
    zi = sosfilt_zi(sos)[:, :, None]
    y = sosfilt(sos, ext, zi * ext[0:1])
    y = sosfilt(sos, y[::-1], zi * y[-1:])[::-1]
    if padlen > 0:
        y = y[padlen:-padlen]
    return y.reshape((y.shape[0], *shape[1:]))


# ---------------------------------------------------------------- not-a-knot cubic spline


def _gtsv(dl: list, d: list, du: list, b: np.ndarray) -> np.ndarray:
    """Solve the tridiagonal system (sub-, main and super-diagonal ``dl``, ``d``, ``du``) for the
    columns of ``b`` (n, k): LAPACK's ``dgtsv``, Gaussian elimination with partial pivoting, the
    same operations in the same order on Python floats (what ``scipy.linalg.solve_banded((1, 1),
    ...)`` calls; bit-identical, and no 0.1 s ``scipy.linalg`` import)."""
    n = len(d)
    columns = b.T.tolist()
    for i in range(n - 1):
        if abs(d[i]) >= abs(dl[i]):  # no row interchange
            if d[i] == 0.0:
                raise np.linalg.LinAlgError("singular matrix")
            fact = dl[i] / d[i]
            d[i + 1] = d[i + 1] - fact * du[i]
            for col in columns:
                col[i + 1] = col[i + 1] - fact * col[i]
            dl[i] = 0.0
        else:  # interchange rows i and i + 1
            fact = d[i] / dl[i]
            d[i] = dl[i]
            temp = d[i + 1]
            d[i + 1] = du[i] - fact * temp
            if i < n - 2:
                dl[i] = du[i + 1]
                du[i + 1] = -fact * dl[i]
            du[i] = temp
            for col in columns:
                temp = col[i]
                col[i] = col[i + 1]
                col[i + 1] = temp - fact * col[i + 1]
    if d[n - 1] == 0.0:
        raise np.linalg.LinAlgError("singular matrix")
    for col in columns:  # back substitution
        col[n - 1] = col[n - 1] / d[n - 1]
        if n > 1:
            col[n - 2] = (col[n - 2] - du[n - 2] * col[n - 1]) / d[n - 2]
        for i in range(n - 3, -1, -1):
            col[i] = (col[i] - du[i] * col[i + 1] - dl[i] * col[i + 2]) / d[i]
    return np.array(columns, dtype=np.float64).T.reshape(b.shape)


def _slopes(x: np.ndarray, y: np.ndarray, dx: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """The spline's first derivatives at the knots (``CubicSpline.__init__``, not-a-knot)."""
    n = len(x)
    dxr = dx.reshape([dx.shape[0]] + [1] * (y.ndim - 1))
    if n == 3:  # both conditions are the same: the parabola through the three points
        from scipy.linalg import solve  # LAPACK, only for this (rare) case

        a = np.zeros((3, 3))
        b = np.empty((3, *y.shape[1:]), dtype=y.dtype)
        a[0, 0] = 1
        a[0, 1] = 1
        a[1, 0] = dx[1]
        a[1, 1] = 2 * (dx[0] + dx[1])
        a[1, 2] = dx[0]
        a[2, 1] = 1
        a[2, 2] = 1
        b[0] = 2 * slope[0]
        b[1] = 3 * (dxr[0] * slope[1] + dxr[1] * slope[0])
        b[2] = 2 * slope[1]
        s = solve(a, b.reshape(3, -1), overwrite_a=True, overwrite_b=True, check_finite=False)
        return s.reshape(b.shape)
    a = np.zeros((3, n))  # tridiagonal, banded storage
    b = np.empty((n, *y.shape[1:]), dtype=y.dtype)
    a[1, 1:-1] = 2 * (dx[:-1] + dx[1:])
    a[0, 2:] = dx[:-1]
    a[-1, :-2] = dx[1:]
    b[1:-1] = 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    if n == 2:  # the straight line: first derivatives given
        a[1, 0] = 1
        a[0, 1] = 0
        b[0] = slope[0]
        a[1, -1] = 1
        a[-1, -2] = 0
        b[-1] = slope[0]
    else:
        a[1, 0] = dx[1]
        a[0, 1] = x[2] - x[0]
        d = x[2] - x[0]
        b[0] = ((dxr[0] + 2 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
        a[1, -1] = dx[-2]
        a[-1, -2] = x[-1] - x[-3]
        d = x[-1] - x[-3]
        b[-1] = (dxr[-1] ** 2 * slope[-2] + (2 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
    s = _gtsv(a[2, :-1].tolist(), a[1].tolist(), a[0, 1:].tolist(), b.reshape(n, -1))
    return s.reshape(b.shape)


def cubic_spline(x, y, x_new) -> np.ndarray:
    """The not-a-knot cubic spline through (``x``, ``y`` along axis 0) evaluated at ``x_new``,
    extrapolating beyond the ends: ``scipy.interpolate.CubicSpline(x, y, axis=0)(x_new)``.

    ``x`` strictly increasing (n >= 2), ``y`` (n, ...) finite; returns (len(x_new), ...).
    """
    x = np.asarray(x).astype(np.float64)
    y = np.asarray(y).astype(np.float64, copy=False)
    if x.ndim != 1 or x.shape[0] < 2 or x.shape[0] != y.shape[0]:
        raise ValueError("`x` must be 1-D with at least 2 elements, as many as `y` along axis 0")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("`x` and `y` must contain only finite values.")
    dx = np.diff(x)
    if np.any(dx <= 0):
        raise ValueError("`x` must be strictly increasing sequence.")
    dxr = dx.reshape([dx.shape[0]] + [1] * (y.ndim - 1))
    slope = np.diff(y, axis=0) / dxr
    if y.size == 0:
        dydx = np.zeros_like(y)
    else:
        dydx = _slopes(x, y, dx, slope)
    # CubicHermiteSpline: the power-basis coefficients of each interval (PPoly)
    t = (dydx[:-1, ...] + dydx[1:, ...] - 2 * slope) / dxr
    c = np.stack((t / dxr, (slope - dydx[:-1, ...]) / dxr - t, dydx[:-1, ...], y[:-1, ...]))
    c = np.ascontiguousarray(c.reshape(4, c.shape[1], -1))
    # PPoly evaluation (_ppoly.evaluate): interval [x[i], x[i+1]) (the last one closed), then
    # the terms from the lowest order up, z *= s
    points = np.ascontiguousarray(np.asarray(x_new).ravel(), dtype=np.float64)
    interval = np.clip(np.searchsorted(x, points, side="right") - 1, 0, len(x) - 2)
    s = (points - x[interval])[:, None]
    coef = c[:, interval]
    res = 0.0 + coef[3] * 1.0
    z = s
    res = res + coef[2] * z
    z = z * s
    res = res + coef[1] * z
    z = z * s
    res = res + coef[0] * z
    res[np.isnan(points)] = np.nan
    return res.reshape(np.shape(x_new) + y.shape[1:])

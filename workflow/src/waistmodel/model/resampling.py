"""The paired bootstrap interval of :mod:`waistmodel.model.uncertainty`, without ``scipy.stats``.

A transcription of the one path of ``scipy.stats.bootstrap`` (SciPy 1.17.1,
``scipy/stats/_resampling.py``) that the model stage takes: ``paired=True, vectorized=True,
axis=0, alternative="two-sided", batch=None`` with ``method="BCa"`` or ``"percentile"`` and a
:class:`numpy.random.Generator`. Importing ``scipy.stats`` costs about 0.6 s, more than half of a
``waistmodel model`` process; this module does the same operations in the same order on the same
array shapes and memory layouts (a mean's pairwise summation depends on the layout), so its bounds
are bit-identical to SciPy's (``tests/test_resampling.py`` checks them with ``==``).

The normal CDF and its inverse are Cephes' ``ndtr`` and ``ndtri`` as ``scipy.special`` compiles
them (``xsf/cephes/ndtr.h``, ``ndtri.h``), in Python floats with :mod:`math`'s ``exp``, ``log`` and
``sqrt`` (the C library's, as in SciPy): bit-identical to ``scipy.special``, exhaustively on every
``c / (2 B)`` the BCa bias correction can meet, and without its 0.1 s import.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["ndtr", "ndtri", "paired_bootstrap_interval", "quantile_linear"]

# Cephes constants (xsf/cephes/const.h, ndtr.h, ndtri.h)
_MAXLOG = 7.09782712893383996732e2  # log(DBL_MAX)
_SQRT1_2 = 0.70710678118654752440  # M_SQRT1_2
_SQRT2PI = 2.50662827463100050242e0
_EXP_M2 = 0.13533528323661269189  # exp(-2)

# erfc, 1 <= x < 8: P(x) / Q(x)
_ERFC_P = (
    2.46196981473530512524e-10,
    5.64189564831068821977e-1,
    7.46321056442269912687e0,
    4.86371970985681366614e1,
    1.96520832956077098242e2,
    5.26445194995477358631e2,
    9.34528527171957607540e2,
    1.02755188689515710272e3,
    5.57535335369399327526e2,
)
_ERFC_Q = (
    1.32281951154744992508e1,
    8.67072140885989742329e1,
    3.54937778887819891062e2,
    9.75708501743205489753e2,
    1.82390916687909736289e3,
    2.24633760818710981792e3,
    1.65666309194161350182e3,
    5.57535340817727675546e2,
)
# erfc, x >= 8: R(x) / S(x)
_ERFC_R = (
    5.64189583547755073984e-1,
    1.27536670759978104416e0,
    5.01905042251180477414e0,
    6.16021097993053585195e0,
    7.40974269950448939160e0,
    2.97886665372100240670e0,
)
_ERFC_S = (
    2.26052863220117276590e0,
    9.39603524938001434673e0,
    1.20489539808096656605e1,
    1.70814450747565897222e1,
    9.60896809063285878198e0,
    3.36907645100081516050e0,
)
# erf, |x| <= 1: x T(x²) / U(x²)
_ERF_T = (
    9.60497373987051638749e0,
    9.00260197203842689217e1,
    2.23200534594684319226e3,
    7.00332514112805075473e3,
    5.55923013010394962768e4,
)
_ERF_U = (
    3.35617141647503099647e1,
    5.21357949780152679795e2,
    4.59432382970980127987e3,
    2.26290000613890934246e4,
    4.92673942608635921086e4,
)
# ndtri, |y - 0.5| <= 3/8
_NDTRI_P0 = (
    -5.99633501014107895267e1,
    9.80010754185999661536e1,
    -5.66762857469070293439e1,
    1.39312609387279679503e1,
    -1.23916583867381258016e0,
)
_NDTRI_Q0 = (
    1.95448858338141759834e0,
    4.67627912898881538453e0,
    8.63602421390890590575e1,
    -2.25462687854119370527e2,
    2.00260212380060660359e2,
    -8.20372256168333339912e1,
    1.59056225126211695515e1,
    -1.18331621121330003142e0,
)
# ndtri, z = sqrt(-2 log y) in [2, 8)
_NDTRI_P1 = (
    4.05544892305962419923e0,
    3.15251094599893866154e1,
    5.71628192246421288162e1,
    4.40805073893200834700e1,
    1.46849561928858024014e1,
    2.18663306850790267539e0,
    -1.40256079171354495875e-1,
    -3.50424626827848203418e-2,
    -8.57456785154685413611e-4,
)
_NDTRI_Q1 = (
    1.57799883256466749731e1,
    4.53907635128879210584e1,
    4.13172038254672030440e1,
    1.50425385692907503408e1,
    2.50464946208309415979e0,
    -1.42182922854787788574e-1,
    -3.80806407691578277194e-2,
    -9.33259480895457427372e-4,
)
# ndtri, z in [8, 64]
_NDTRI_P2 = (
    3.23774891776946035970e0,
    6.91522889068984211695e0,
    3.93881025292474443415e0,
    1.33303460815807542389e0,
    2.01485389549179081538e-1,
    1.23716634817820021358e-2,
    3.01581553508235416007e-4,
    2.65806974686737550832e-6,
    6.23974539184983293730e-9,
)
_NDTRI_Q2 = (
    6.02427039364742014255e0,
    3.67983563856160859403e0,
    1.37702099489081330271e0,
    2.16236993594496635890e-1,
    1.34204006088543189037e-2,
    3.28014464682127739104e-4,
    2.89247864745380683936e-6,
    6.79019408009981274425e-9,
)


def _polevl(x: float, coef: tuple[float, ...]) -> float:
    ans = coef[0]
    for c in coef[1:]:
        ans = ans * x + c
    return ans


def _p1evl(x: float, coef: tuple[float, ...]) -> float:
    """A polynomial whose leading coefficient 1 is not in ``coef``."""
    ans = x + coef[0]
    for c in coef[1:]:
        ans = ans * x + c
    return ans


def _erfc(a: float) -> float:
    if math.isnan(a):
        return math.nan
    x = -a if a < 0.0 else a
    if x < 1.0:
        return 1.0 - _erf(a)
    z = -a * a
    if z < -_MAXLOG:
        return 2.0 if a < 0 else 0.0
    z = math.exp(z)
    if x < 8.0:
        p, q = _polevl(x, _ERFC_P), _p1evl(x, _ERFC_Q)
    else:
        p, q = _polevl(x, _ERFC_R), _p1evl(x, _ERFC_S)
    y = (z * p) / q
    if a < 0:
        y = 2.0 - y
    if y != 0.0:
        return y
    return 2.0 if a < 0 else 0.0  # underflow


def _erf(x: float) -> float:
    if math.isnan(x):
        return math.nan
    if x < 0.0:
        return -_erf(-x)
    if abs(x) > 1.0:
        return 1.0 - _erfc(x)
    z = x * x
    return x * _polevl(z, _ERF_T) / _p1evl(z, _ERF_U)


def _ndtr(a: float) -> float:
    if math.isnan(a):
        return math.nan
    x = a * _SQRT1_2
    z = abs(x)
    if z < 1.0:
        return 0.5 + 0.5 * _erf(x)
    y = 0.5 * _erfc(z)
    if x > 0:
        y = 1.0 - y
    return y


def _ndtri(y0: float) -> float:
    if y0 == 0.0:
        return -math.inf
    if y0 == 1.0:
        return math.inf
    if not 0.0 < y0 < 1.0:  # outside [0, 1], or NaN
        return math.nan
    code = 1
    y = y0
    if y > 1.0 - _EXP_M2:
        y = 1.0 - y
        code = 0
    if y > _EXP_M2:
        y = y - 0.5
        y2 = y * y
        x = y + y * (y2 * _polevl(y2, _NDTRI_P0) / _p1evl(y2, _NDTRI_Q0))
        return x * _SQRT2PI
    x = math.sqrt(-2.0 * math.log(y))
    x0 = x - math.log(x) / x
    z = 1.0 / x
    if x < 8.0:  # y > exp(-32)
        x1 = z * _polevl(z, _NDTRI_P1) / _p1evl(z, _NDTRI_Q1)
    else:
        x1 = z * _polevl(z, _NDTRI_P2) / _p1evl(z, _NDTRI_Q2)
    x = x0 - x1
    return -x if code != 0 else x


def _elementwise(function: Callable[[float], float], values) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    flat = [function(float(v)) for v in array.ravel()]
    return np.asarray(flat, dtype=float).reshape(array.shape)


def ndtr(values) -> np.ndarray:
    """The standard normal CDF, ``scipy.special.ndtr``'s bits (float64, elementwise)."""
    return _elementwise(_ndtr, values)


def ndtri(values) -> np.ndarray:
    """The inverse of :func:`ndtr`, ``scipy.special.ndtri``'s bits (float64, elementwise)."""
    return _elementwise(_ndtri, values)


def quantile_linear(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``scipy.stats.quantile(x, p, axis=-1)`` (method "linear", NaNs propagate, ``keepdims``
    left to SciPy's default) for a float64 ``x`` and probabilities ``p`` whose last axis holds
    several probabilities per slice of ``x``."""
    y = np.sort(x, axis=-1)
    p = np.broadcast_to(p, y.shape[:-1] + p.shape[-1:])
    if p.shape[-1] == 1:
        raise ValueError("quantile_linear takes several probabilities per slice")
    nans = np.isnan(y)
    if nans.any():
        nan_out = nans.any(axis=-1)
        y = np.array(y, copy=True)
        y[nan_out] = np.nan
    n = np.asarray(y.shape[-1], dtype=y.dtype)
    p_mask = (p > 1) | (p < 0) | np.isnan(p)
    if p_mask.any():
        p = np.array(p, copy=True)
        p[p_mask] = 0.5  # NaN-ed out below
    m = 1 - p
    jg = p * n + m
    jp1 = jg // 1
    j = jp1 - 1
    g = jg % 1
    g[j < 0] = 0
    j = np.clip(j, 0.0, n - 1)
    jp1 = np.clip(jp1, 0.0, n - 1)
    res = (1 - g) * np.take_along_axis(y, j.astype(np.int64), axis=-1) + g * np.take_along_axis(
        y, jp1.astype(np.int64), axis=-1
    )
    res[p_mask] = np.nan
    return res


def _bca_interval(index, statistic, alpha, theta_hat_b):
    """SciPy's ``_bca_interval`` for one (index) sample and no batching: the two probabilities."""
    theta_hat = np.expand_dims(statistic(index, axis=-1), axis=-1)
    # _percentile_of_score
    B = theta_hat_b.shape[-1]
    nonzeros = np.count_nonzero(theta_hat_b < theta_hat, axis=-1) + np.count_nonzero(
        theta_hat_b <= theta_hat, axis=-1
    )
    percentile = nonzeros.astype(theta_hat.dtype) / (2 * B)
    z0_hat = ndtri(percentile)

    # the jackknife: each row leaves out one observation
    n = index.shape[-1]
    keep = np.ones((n, n), dtype=bool)
    np.fill_diagonal(keep[:, 0:n], False)
    i = np.broadcast_to(np.arange(n), (n, n))[keep].reshape((n, n - 1))
    theta_hat_i = np.concatenate([statistic(index[..., i], axis=-1)], axis=-1)
    n_j = float(theta_hat_i.shape[-1])
    theta_hat_dot = np.mean(theta_hat_i, axis=-1, keepdims=True)
    U_i = (n_j - 1) * (theta_hat_dot - theta_hat_i)
    nums = [np.sum(U_i**3, axis=-1) / n_j**3]
    dens = [np.sum(U_i**2, axis=-1) / n_j**2]
    a_hat = 1 / 6 * sum(nums) / sum(dens) ** (3 / 2)

    z_alpha = float(ndtri(alpha))
    z_1alpha = -z_alpha
    num1 = z0_hat + z_alpha
    alpha_1 = ndtr(z0_hat + num1 / (1 - a_hat * num1))
    num2 = z0_hat + z_1alpha
    alpha_2 = ndtr(z0_hat + num2 / (1 - a_hat * num2))
    return alpha_1, alpha_2


def paired_bootstrap_interval(
    data: Sequence[np.ndarray],
    statistic: Callable[..., np.ndarray],
    n_resamples: int,
    confidence_level: float,
    method: str,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.stats.bootstrap(data, statistic, paired=True, vectorized=True, n_resamples=...,
    confidence_level=..., method=..., rng=rng).confidence_interval`` for 1-D samples of one
    length: (low, high), NaN where the interval cannot be computed (a degenerate BCa).

    ``statistic(*samples, axis=-1)`` reduces the last axis; ``method`` is "BCa" or "percentile";
    ``rng`` is advanced exactly as SciPy advances it. Floating-point warnings are the caller's.
    """
    samples = [np.asarray(sample) for sample in data]
    if not samples:
        raise ValueError("`data` must contain at least one sample.")
    if any(sample.ndim != 1 for sample in samples):
        raise ValueError("paired_bootstrap_interval takes 1-D samples")
    n = samples[0].shape[-1]
    if n <= 1:
        raise ValueError("each sample in `data` must contain two or more observations.")
    if any(sample.shape[-1] != n for sample in samples[1:]):
        raise ValueError("the paired samples must have the same length")
    if int(n_resamples) != n_resamples or n_resamples <= 0:
        raise ValueError("`n_resamples` must be a positive integer.")
    method = method.lower()
    if method not in {"bca", "percentile"}:
        raise ValueError("`method` must be 'BCa' or 'percentile'")

    def paired(i, axis=-1):  # the statistic of the samples' observations i
        return statistic(*[sample[..., i] for sample in samples], axis=axis)

    index = np.arange(n)  # the paired data become one sample of observation indices
    resample = index[..., rng.integers(0, n, (int(n_resamples), n), dtype="int64")]
    theta_hat_b = np.concatenate([paired(resample, axis=-1)], axis=-1)

    alpha = (1 - float(confidence_level)) / 2
    if method == "bca":
        interval = _bca_interval(index, paired, alpha, theta_hat_b)
    else:
        alpha = np.asarray(alpha, dtype=theta_hat_b.dtype)
        interval = alpha, 1 - alpha
    ci = quantile_linear(theta_hat_b, np.stack(interval, axis=-1))
    return ci[..., 0], ci[..., 1]

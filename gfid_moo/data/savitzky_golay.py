"""scipy.signal.savgol_filter (scipy 1.17, BSD-3-Clause) for float64 data along axis 0 with mode "interp",
the same operations in the same order, so its results are scipy's to the bit (tests/test_derivatives.py).

Importing scipy.signal loads scipy.stats, scipy.interpolate and scipy.optimize: 0.8 s of every command's
start on this machine, for the one filter the data preparation needs at every run.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lstsq
from scipy.ndimage import convolve1d


def savgol_coeffs(window: int, order: int, deriv: int = 0, delta: float = 1.0) -> np.ndarray:
    """The convolution coefficients of the least-squares polynomial's deriv-th derivative at the window centre."""
    if deriv > order:
        return np.zeros(window)
    position = window // 2
    x = np.flip(np.arange(-position, window - position, dtype=np.float64))
    powers = np.arange(order + 1, dtype=np.float64).reshape(-1, 1)
    target = np.zeros(order + 1)
    target[deriv] = float(math.factorial(deriv)) / (delta ** deriv)
    matrix = x ** powers
    return lstsq(matrix, target, cond=np.finfo(np.float64).eps * max(matrix.shape))[0]


def _fit_edge(x, window_start, window_stop, interp_start, interp_stop, order, deriv, delta, y):
    """y[interp_start:interp_stop] from the polynomial fitted to x[window_start:window_stop]."""
    edge = x[window_start:window_stop].reshape(window_stop - window_start, -1)
    t = np.arange(0, window_stop - window_start, dtype=x.dtype)
    lhs = t[:, None] ** np.flip(np.arange(order + 1, dtype=x.dtype))[None, :]
    scale = np.sqrt(np.sum(lhs * lhs, axis=0))
    lhs /= scale
    coefficients = lstsq(lhs, edge, cond=t.shape[0] * np.finfo(x.dtype).eps)[0]
    coefficients = (coefficients.T / scale).T
    n = coefficients.shape[0]
    if 0 < deriv and n <= deriv:
        coefficients = np.zeros_like(coefficients[:1, ...])
    elif deriv > 0:
        derived = np.array(coefficients[:-deriv], copy=True)
        for k in range(deriv):
            derived *= np.arange(n - k - 1, deriv - k - 1, -1, dtype=coefficients.dtype).reshape(
                (n - deriv,) + (1,) * (coefficients.ndim - 1))
        coefficients = derived
    points = np.arange(interp_start - window_start, interp_stop - window_start,
                       dtype=coefficients.dtype).reshape(-1, 1)
    values = np.zeros_like(points)
    for j in range(coefficients.shape[0]):
        values = values * points + coefficients[j, ...]
    values = values / (delta ** deriv)
    y[interp_start:interp_stop] = values.reshape((interp_stop - interp_start, *y.shape[1:]))


def savgol_filter(x, window: int, order: int, deriv: int = 0, delta: float = 1.0) -> np.ndarray:
    """Savitzky-Golay filter of x (K, ...) along axis 0 with an odd window, edges by polynomial fits
    (scipy's mode="interp")."""
    x = np.asarray(x, dtype=np.float64)
    if window > x.shape[0]:
        raise ValueError("window must not be longer than x")
    y = convolve1d(x, savgol_coeffs(window, order, deriv, delta), axis=0, mode="constant")
    half = window // 2
    _fit_edge(x, 0, window, 0, half, order, deriv, delta, y)
    n = x.shape[0]
    _fit_edge(x, n - window, n, n - half, n, order, deriv, delta, y)
    return y

"""Accelerations by windowed polynomial fits, and parallel filtering (section 4).

The paper computes the acceleration "by fitting a polynomial to the suitably
windowed position-velocity pairs". A least-squares polynomial on a sliding
window is a Savitzky-Golay filter: the fitted polynomial's derivative at the
window centre is `savgol_filter(dq, window, order, deriv=1, delta=dt)`.
That fit is also a low-pass filter, so the SAME smoothing (deriv=0) is applied
to q, dq and tau (parallel filtering): every signal of eq. (1) then has the
same bandwidth and the same (zero) delay, and the torque-acceleration relation
is not biased by the filter.
"""
from __future__ import annotations

import numpy as np
from gfid_moo.data.joint_data import DataError
from gfid_moo.data.savitzky_golay import savgol_filter

DEFAULT_WINDOW = 21  # samples: 0.105 s at the paper's 5 ms sampling
DEFAULT_ORDER = 3
SOURCES = ("velocity", "position")


def _window(window: int, order: int, n_samples: int) -> tuple[int, int]:
    """Validated (window, order); a window longer than the record is shortened to fit."""
    window, order = int(window), int(order)
    if order < 1:
        raise DataError(f"filter order must be >= 1, got {order}")
    if window < 3 or window % 2 == 0:
        raise DataError(f"filter window must be an odd number of samples >= 3, got {window}")
    if window > n_samples:
        window = n_samples if n_samples % 2 else n_samples - 1
    if window < 3:
        raise DataError(f"need at least 3 samples to filter, got {n_samples}")
    if order >= window:
        order = window - 1
    return window, order


def smooth(x, window: int = DEFAULT_WINDOW, order: int = DEFAULT_ORDER) -> np.ndarray:
    """Savitzky-Golay low-pass of each column of x (K, p), edges by polynomial fit."""
    x = np.asarray(x, dtype=float)
    window, order = _window(window, order, x.shape[0])
    return savgol_filter(x, window, order)


def derivative(x, dt_s: float, window: int = DEFAULT_WINDOW, order: int = DEFAULT_ORDER,
               deriv: int = 1) -> np.ndarray:
    """d^deriv x / dt^deriv of each column of x (K, p) from windowed polynomial fits."""
    x = np.asarray(x, dtype=float)
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise DataError(f"dt_s must be > 0, got {dt_s!r}")
    window, order = _window(window, order, x.shape[0])
    if deriv > order:
        raise DataError(f"derivative {deriv} needs a polynomial order >= {deriv}, got {order}")
    return savgol_filter(x, window, order, deriv, dt_s)


def filter_and_differentiate(t_s, q, dq, tau, window: int = DEFAULT_WINDOW, order: int = DEFAULT_ORDER,
                             acceleration_from: str = "velocity", dt_s: float | None = None) -> dict[str, np.ndarray]:
    """Filtered q, dq, tau and the accelerations ddq, all (K, p), as a dict.

    ddq is the derivative of the windowed polynomial fit of dq (acceleration_from=
    "velocity", the default) or the second derivative of that of q ("position").
    q, dq and tau pass through the same Savitzky-Golay low-pass (parallel filtering).
    t_s must be uniformly sampled; its step is dt_s, or its median step if None.
    """
    if acceleration_from not in SOURCES:
        raise DataError(f"acceleration_from must be one of {SOURCES}, got {acceleration_from!r}")
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    arrays = {}
    for name, value in (("q", q), ("dq", dq), ("tau", tau)):
        value = np.asarray(value, dtype=float)
        if value.ndim != 2 or value.shape[0] != len(t_s):
            raise DataError(f"{name} must have shape ({len(t_s)}, p) like t_s, got {value.shape}")
        arrays[name] = value
    if len({a.shape[1] for a in arrays.values()}) != 1:
        raise DataError(f"q, dq, tau must have the same number of joints, got "
                        f"{[a.shape[1] for a in arrays.values()]}")
    if len(t_s) < 3:
        raise DataError(f"need at least 3 samples to estimate accelerations, got {len(t_s)}")
    dt_s = float(np.median(np.diff(t_s))) if dt_s is None else dt_s
    if acceleration_from == "velocity":
        ddq = derivative(arrays["dq"], dt_s, window, order, deriv=1)
    else:
        ddq = derivative(arrays["q"], dt_s, window, max(order, 2), deriv=2)
    out = {name: smooth(value, window, order) for name, value in arrays.items()}
    out["ddq"] = ddq
    return out

"""gfid_moo's Savitzky-Golay filter gives scipy.signal.savgol_filter's results to the bit."""
import numpy as np
import pytest
from scipy.signal import savgol_filter as scipy_savgol

from gfid_moo.data.savitzky_golay import savgol_filter


@pytest.mark.parametrize("window, order", [(3, 1), (5, 2), (15, 3), (21, 3), (21, 5), (31, 4), (7, 6)])
@pytest.mark.parametrize("deriv", [0, 1, 2])
def test_filter_is_scipys_to_the_bit(window, order, deriv):
    rng = np.random.default_rng(window * 10 + order)
    x = np.cumsum(rng.standard_normal((400, 3)), axis=0) * 0.01
    ours = savgol_filter(x, window, order, deriv, 0.005)
    theirs = scipy_savgol(x, window, order, deriv=deriv, delta=0.005, axis=0, mode="interp")
    np.testing.assert_array_equal(ours, theirs)


def test_one_dimensional_signal_and_a_window_of_the_whole_record():
    x = np.sin(np.linspace(0, 3, 21))
    np.testing.assert_array_equal(savgol_filter(x, 21, 3, 1, 0.1),
                                  scipy_savgol(x, 21, 3, deriv=1, delta=0.1, mode="interp"))


def test_derivative_above_the_order_is_zero_inside_and_refused_longer_windows():
    x = np.arange(50.0).reshape(25, 2)
    np.testing.assert_array_equal(savgol_filter(x, 5, 1, 2)[2:-2], 0.0)
    with pytest.raises(ValueError, match="window"):
        savgol_filter(x, 27, 3)

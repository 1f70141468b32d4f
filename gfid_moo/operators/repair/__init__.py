from .fourier_limits import FourierLimitRepair

__all__ = ["FourierLimitRepair"]

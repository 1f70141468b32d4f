from .sbx import SBX

__all__ = ["SBX"]

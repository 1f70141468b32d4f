from .expressed import ExpressedBitflipMutation, expressed_bits

__all__ = ["ExpressedBitflipMutation", "expressed_bits"]

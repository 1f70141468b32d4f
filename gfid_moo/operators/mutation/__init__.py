from .expressed import ExpressedBitflipMutation, born_fls, expressed_bits

__all__ = ["ExpressedBitflipMutation", "born_fls", "expressed_bits"]

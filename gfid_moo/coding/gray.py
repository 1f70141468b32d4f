"""Gray-coded binary chromosomes (section 3: binary coding without Hamming cliffs)."""
from __future__ import annotations

import numpy as np

from gfid_moo.compiled import cached_njit
from gfid_moo.errors import UsageError


@cached_njit(nogil=True)
def gray_to_integers(bits, n_genes, n_bits):
    """(N, n_genes) float integers of Gray-coded bits (N, n_genes n_bits), most significant bit first: each
    binary digit is the xor of the Gray digits up to it."""
    out = np.empty((bits.shape[0], n_genes))
    for row in range(bits.shape[0]):
        for gene in range(n_genes):
            value, digit = 0, 0
            for b in range(gene * n_bits, (gene + 1) * n_bits):
                digit ^= bits[row, b]
                value = 2 * value + digit
            out[row, gene] = value
    return out


class GrayCodec:
    """Maps real genes in [lower, upper] to `n_bits` Gray-coded bits each and back.

    Gene g takes the 2**n_bits values lower + k (upper - lower) / (2**n_bits - 1).
    Bits are stored most significant first, genes concatenated in order.
    """

    def __init__(self, lower, upper, n_bits):
        self.lower = np.atleast_1d(np.asarray(lower, dtype=float))
        self.upper = np.atleast_1d(np.asarray(upper, dtype=float))
        self.lower, self.upper = np.broadcast_arrays(self.lower, self.upper)
        self.n_bits = int(n_bits)
        if not 1 <= self.n_bits <= 52:
            raise UsageError(f"n_bits must be in [1, 52], got {n_bits}")
        if not np.all(np.isfinite(self.lower) & np.isfinite(self.upper)) or np.any(self.upper < self.lower):
            raise UsageError("GrayCodec needs finite bounds with lower <= upper for every gene")

    @property
    def n_genes(self) -> int:
        return self.lower.size

    @property
    def n_var(self) -> int:
        return self.n_genes * self.n_bits

    @property
    def levels(self) -> int:
        return 2**self.n_bits - 1

    def decode(self, bits) -> np.ndarray:
        """Bits (..., n_genes * n_bits) -> genes (..., n_genes)."""
        bits = np.asarray(bits, dtype=bool)
        if bits.shape[-1] != self.n_var:
            raise UsageError(f"expected {self.n_var} bits per chromosome, got {bits.shape[-1]}")
        rows = np.ascontiguousarray(bits.reshape(-1, self.n_var))
        integers = gray_to_integers(rows, self.n_genes, self.n_bits).reshape(bits.shape[:-1] + (self.n_genes,))
        return self.lower + integers / self.levels * (self.upper - self.lower)

    def encode(self, values) -> np.ndarray:
        """Genes (..., n_genes) -> bits of the nearest representable values."""
        values = np.asarray(values, dtype=float)
        span = np.where(self.upper > self.lower, self.upper - self.lower, 1.0)
        fraction = np.clip((values - self.lower) / span, 0.0, 1.0)
        integers = np.rint(fraction * self.levels).astype(np.int64)
        gray = integers ^ (integers >> 1)
        shifts = np.arange(self.n_bits - 1, -1, -1)
        bits = (gray[..., None] >> shifts) & 1
        return bits.reshape(values.shape[:-1] + (self.n_var,)).astype(bool)

from .grid import GridSampling, grid_genes

__all__ = ["GridSampling", "grid_genes"]

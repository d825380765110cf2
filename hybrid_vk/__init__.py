"""hybridvk: a benchmark of hybrid rendering (raster primary visibility + ray-traced soft shadows)."""

__version__ = "0.1.0"

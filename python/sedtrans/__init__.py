"""sedtrans: turbulent sediment transport from bed load to saltation.

A LIGGGHTS granular DEM coupled to a horizontally averaged RANS column with a
mixing-length closure (``fix rans/column``), after Durán, Andreotti & Claudin,
Phys. Fluids 24, 103306 (2012).
"""
__version__ = "0.1.0"

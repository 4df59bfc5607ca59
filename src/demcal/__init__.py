"""demcal: calibrate DEM contact parameters of grains.

Importing this package is cheap: no Numba kernel is compiled until a simulation
needs it. Subpackages:

- ``demcal.lab``       bench-test reductions (slip, drop, roll; grain figures)
- ``demcal.doe``       designs (Plackett-Burman, Box-Behnken, CCD, steepest ascent)
- ``demcal.analysis``  ANOVA, response surfaces, inverse solve, validation tests
- ``demcal.study``     the 2025 wheat study, recomputed from its raw runs
- ``demcal.dem``       the DEM engine (Hertz-Mindlin, multi-sphere bodies, walls)
- ``demcal.grain``     multi-sphere grain models
- ``demcal.imaging``   angle-of-repose extraction from states and photographs
- ``demcal.virtual``   virtual laboratory tests (repose, slip, drop, roll)
- ``demcal.campaign``  study files, SQLite store, executors, workflow, report
"""

__version__ = "0.1.0"

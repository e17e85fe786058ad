"""A lens that changes: calibrations of one lens at known settings (stations), and the lens between them.

settings.py (a station's focal length, focus distance and iris, as users write them), stations.py (a
station and the checks that stations are one lens), interpolate.py (a monotone spline per parameter
over zoom and focus, and its weights for carrying the uncertainty through), compare.py (two lenses
compared after the rotation that best re-aligns them), record.py (the library and its versioned JSON),
build.py (stations to a library: one model, the leave-one-station-out error), evaluate.py (the lens at
any setting inside the stations' range, as an ordinary Calibration), keys.py (every parameter as keys
over focal length and focus, for curve-keyed lens files), synthetic.py (a zoom lens for
tests and benchmarks).
"""

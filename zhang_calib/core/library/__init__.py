"""A lens that changes: calibrations of one lens at known settings (stations), and the lens between them.

settings.py (a station's focal length, focus distance and iris, as users write them), interpolate.py
(the grid the stations form, a monotone spline per parameter over zoom and focus, and its weights for
carrying the uncertainty through), profile.py (the radial coefficients as the distortion they make
across each station's frame: what the spline runs through), compare.py (two lenses compared after the
rotation that best re-aligns them), record.py (a station, the library and its versioned JSON), build.py
(stations to a library: one model, the checks that they are one lens, the leave-one-station-out error),
evaluate.py (the lens at any setting inside the stations' range, as an ordinary Calibration), keys.py
(every parameter as keys over focal length and focus, for curve-keyed lens files), synthetic.py (a zoom
lens for tests and benchmarks).
"""

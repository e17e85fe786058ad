"""`python -m zhang_calib library build|at|export|show`: a lens library of stations (docs/library.md).

    library build photos18/@focal=18mm photos35/@focal=35mm ... --pattern chessboard ... -o lens.json
    library at lens.json --focal 24mm [--focus 2m] -o cal24.json      an ordinary calibration
    library export lens.json --format ulens -o lens.ulens             Unreal's lens file
    library export lens.json --format opentrackio -o samples/ [--frames shot.csv]
    library export lens.json --format 3de-radial4 -o lens.txt          one 3DE lens file for the whole range
    library show lens.json
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from ..core.errors import InputError
from .outputs import add_force_argument

LIBRARY_KIND = "a zhang_calib.lens_library/1 file"
TDE_LIBRARY_FORMATS = ("3de-radial4", "3de-classic", "3de-fisheye8")
EXPORT_FORMATS = ("ulens", "opentrackio", *TDE_LIBRARY_FORMATS)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "library",
        description="A lens library: calibrations of one lens at known settings (stations), one model for all, a "
        "monotone spline per parameter between them with its uncertainty, and the lens at any setting inside "
        "their range as an ordinary calibration. docs/library.md says how to shoot one.")
    commands = p.add_subparsers(dest="library_command", metavar="build|at|export|show")
    commands.required = True
    _add_build(commands)
    _add_at(commands)
    _add_export(commands)
    show = commands.add_parser("show", help="the stations of a library and what was measured about them")
    show.add_argument("library", metavar="LENS.json")
    show.set_defaults(run=run_show)


def _add_build(commands) -> None:
    from .calibrate import add_calibration_arguments
    from .detect import add_detection_arguments
    from .pattern_options import add_pattern_arguments

    b = commands.add_parser(
        "build", help="calibrate every station and write the library",
        description="Each STATION is PATH@focal=35mm[,focus=2m][,iris=f/4]: PATH a folder of photos, a video, an "
        "observations file or a calibration file; a setting left out is read from the photos' EXIF "
        "(FocalLength, SubjectDistance, FNumber), and a station with no focal length either way is refused. "
        "Every station is calibrated with the same board and model (auto: the simplest adequate at every station).")
    b.add_argument("stations", nargs="+", metavar="STATION")
    b.add_argument("-o", "--output", required=True, metavar="LENS.json", help="where to write the library")
    b.add_argument("--name", help="the lens's name (default: the output's file name)")
    add_calibration_arguments(b)
    add_pattern_arguments(b)
    add_detection_arguments(b)
    add_force_argument(b)
    b.set_defaults(run=run_build)


def _add_at(commands) -> None:
    a = commands.add_parser(
        "at", help="the lens at one setting, as a calibration every command takes",
        description="Interpolate the library at a focal length (and focus distance, where its stations vary it) and "
        "write an ordinary calibration JSON for stmap, export, blend and build-scene. Settings outside the "
        "stations' range are refused: the interpolation does not extrapolate.")
    a.add_argument("library", metavar="LENS.json")
    a.add_argument("--focal", required=True, metavar="MM", help="the focal length, e.g. 24mm")
    a.add_argument("--focus", metavar="DISTANCE", help="the focus distance, e.g. 2m, 150cm, 6ft or inf")
    a.add_argument("-o", "--output", required=True, metavar="CAL.json")
    a.add_argument("--trust-px", type=float, metavar="PX", help="the trust threshold (default: the stations')")
    add_force_argument(a)
    a.set_defaults(run=run_at)


def _add_export(commands) -> None:
    e = commands.add_parser(
        "export", help="the library for Unreal (.ulens), as OpenTrackIO lens samples, or as one 3DE lens file",
        description="ulens: Unreal's lens file exchange JSON (focal length, image centre and distortion tables over "
        "focus and zoom, the spherical model). opentrackio: one OpenTrackIO lens sample per station, or per "
        "frame with --frames, written into the folder -o names. 3de-radial4, 3de-classic, 3de-fisheye8: one "
        "3DEqualizer lens file (.txt) whose distortion is keyed on focal length (3DE's dynamic distortion), "
        "or on focus distance for a library that varies focus at one focal length.")
    e.add_argument("library", metavar="LENS.json")
    e.add_argument("--format", required=True, choices=EXPORT_FORMATS)
    e.add_argument("-o", "--output", required=True, metavar="PATH")
    e.add_argument("--sensor-width", type=float, metavar="MM",
                   help="the sensor's width (default: what the stations' marked focal lengths imply)")
    e.add_argument("--fit-over", choices=("trusted", "frame"), default="trusted",
                   help="3DE: fit each key's coefficients over the trusted region (default) or the whole frame")
    e.add_argument("--frames", metavar="SHOT.csv",
                   help="opentrackio: one sample per line FRAME,FOCAL_MM[,FOCUS_M] of this file instead of per station")
    add_force_argument(e)
    e.set_defaults(run=run_export)


def _merge(given, found, where: str):
    """The settings given, each left out taken from EXIF; and where each came from."""
    from ..core.library.settings import LensSettings

    values, origin = {}, {}
    for name, mine, theirs in (("focal", given.focal_mm, found.focal_mm), ("focus", given.focus_m, found.focus_m),
                               ("iris", given.iris, found.iris)):
        if mine is not None:
            values[name], origin[name] = mine, "given"
        elif theirs is not None:
            values[name], origin[name] = theirs, "EXIF"
    if "focal" not in values:
        raise InputError(f"{where}: no focal length: its photos' EXIF records none; give it as PATH@focal=35mm")
    return LensSettings(values["focal"], values.get("focus"), values.get("iris")), origin


def _station(argument: str, args, options):
    """One StationInput from a STATION argument (detecting photos or a clip when it names them)."""
    from ..core.files import read_json
    from ..core.io import OBSERVATIONS_FORMAT, calibration_and_photos_from_json, observations_from_json
    from ..core.library.build import StationInput
    from ..core.library.settings import parse_station
    from ..detect.lens_settings import station_lens
    from .detect import detect_from_args

    path, given = parse_station(argument)
    where = f"station {argument}"
    observations = calibration = None
    if Path(path).suffix.lower() == ".json":
        data = read_json(path)
        if isinstance(data, dict) and data.get("format") == OBSERVATIONS_FORMAT:
            observations = observations_from_json(data, path)
            photos = list(observations.photos.values())
        else:
            calibration, found = calibration_and_photos_from_json(data, path)
            photos = list(found.values())
    else:
        if not os.path.exists(path):
            raise InputError(f"{where}: {path} does not exist")
        print(f"station {argument}:")
        observations = detect_from_args(args, [path], options).observations
        photos = list(observations.photos.values())
    lens = station_lens([p for p in photos if os.path.isfile(p)], where)
    settings, origin = _merge(given, lens.settings, where)
    return StationInput(path, settings, origin, observations, calibration, lens.camera)


def run_build(args: argparse.Namespace) -> int:
    from ..core.files import check_outputs
    from ..core.library.build import build_library
    from ..core.library.record import save_library
    from .calibrate import options_from_args

    options = options_from_args(args)
    paths = [a.rpartition("@")[0] or a for a in args.stations]
    check_outputs([(args.output, LIBRARY_KIND, "the library")], paths, args.force)
    inputs = [_station(a, args, options) for a in args.stations]
    name = args.name or Path(args.output).stem
    try:
        library = build_library(inputs, options, name)
    except InputError as error:
        from_exif = [s.name for s in inputs if s.settings_from.get("focus") == "EXIF"]
        if from_exif and ("grid" in str(error) or "focus distance while others" in str(error)):
            raise InputError(f"{error} (the focus of {', '.join(from_exif)} came from the photos' EXIF "
                             "SubjectDistance; give focus=... to set it)") from None
        raise
    save_library(library, args.output)
    print(library_table(library))
    _warn(library.warnings)
    print(f"wrote {args.output}: {len(library.stations)} stations, model {library.model}")
    return 0


def _warn(warnings) -> None:
    import sys

    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)


def _px(value) -> str:
    return "-" if value is None else f"{value:.3f}"


def library_table(library) -> str:
    """The stations: settings and where they came from, views, RMS, held-out RMS, leave-one-out error."""
    rows = [("station", "focal", "focus", "settings", "views", "rms px", "held-out px", "leave-one-out px (rms / max)")]
    for s in library.stations:
        focus = "-" if s.settings.focus_m is None else ("inf" if math.isinf(s.settings.focus_m) else f"{s.settings.focus_m:g} m")
        loo = "; ".join(f"{axis} {v['rms_px']:.3f} / {v['max_px']:.3f}" for axis, v in s.leave_one_out.items()) \
            or "end of the range"
        origin = ", ".join(f"{k} {v}" for k, v in s.settings_from.items()) or "-"
        rows.append((s.name, f"{s.settings.focal_mm:g} mm", focus, origin, str(len(s.calibration.views)),
                     _px(s.calibration.rms_px), _px(s.held_out_rms_px), loo))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


def run_show(args: argparse.Namespace) -> int:
    from ..core.library.record import load_library

    library = load_library(args.library)
    print(f"{args.library}: lens {library.name!r}, model {library.model}, {library.image_size[0]} x "
          f"{library.image_size[1]} px{f', {library.camera}' if library.camera else ''}")
    print(library_table(library))
    _warn(library.warnings)
    return 0


def run_at(args: argparse.Namespace) -> int:
    from ..core.files import check_outputs
    from ..core.io import save_calibration
    from ..core.library.evaluate import calibration_at
    from ..core.library.record import load_library
    from ..core.library.settings import parse_distance, parse_focal

    check_outputs([(args.output, "a zhang_calib.calibration/1 file", "the calibration")], [args.library], args.force)
    if args.trust_px is not None and not args.trust_px > 0:
        raise InputError(f"--trust-px must be a positive number of pixels, not {args.trust_px:g}")
    library = load_library(args.library)
    focal = parse_focal(args.focal, "--focal")
    focus = parse_distance(args.focus, "--focus") if args.focus is not None else None
    cal = calibration_at(library, focal, focus, args.trust_px, source=str(args.library))
    save_calibration(cal, args.output)
    print(cal.warnings[0])
    print(f"  fx {cal.fx:.2f} +/- {cal.std.get('fx', 0):.2f} px, principal point ({cal.cx:.2f}, {cal.cy:.2f}) px, "
          + ", ".join(f"{k} {v:.5g}" for k, v in cal.distortion.items()))
    q = cal.quality
    print(f"  interpolation error up to {q['interpolation']['max_error_px']:.3f} px; trusted "
          f"{100 * q['trusted']['fraction']:.1f}% of the frame (the lens known to {q['trusted']['threshold_px']:g} px)")
    _warn(cal.warnings[1:])
    print(f"wrote {args.output}")
    return 0


def _frames(path: str):
    """[(frame, focal_mm, focus_m | None)] from a FRAME,FOCAL_MM[,FOCUS_M] file (a header line may lead)."""
    from ..core.files import read_text
    from ..core.library.settings import parse_distance, parse_focal

    out = []
    for n, line in enumerate(read_text(path, "the frames file").splitlines(), 1):
        cells = [c.strip() for c in line.split(",")]
        if not line.strip() or (n == 1 and not cells[0].lstrip("-").isdigit()):
            continue
        if len(cells) not in (2, 3) or not cells[0].lstrip("-").isdigit():
            raise InputError(f"{path} line {n}: write FRAME,FOCAL_MM[,FOCUS_M], e.g. 1001,35,2; got {line.strip()!r}")
        focus = parse_distance(cells[2], f"{path} line {n}") if len(cells) == 3 and cells[2] else None
        out.append((int(cells[0]), parse_focal(cells[1], f"{path} line {n}"), focus))
    if not out:
        raise InputError(f"{path} lists no frames")
    return out


def run_export(args: argparse.Namespace) -> int:
    from ..core.files import check_outputs
    from ..core.library.record import load_library
    from ..exchange.ulens import write_ulens

    if args.format in TDE_LIBRARY_FORMATS:
        return _export_tde(args)
    library = load_library(args.library)
    sensor, note = _sensor(args, library)
    if args.format == "ulens":
        if args.frames:
            raise InputError("--frames is for --format opentrackio; a .ulens holds the whole range")
        if Path(args.output).suffix.lower() != ".ulens":
            raise InputError(f"{args.output}: Unreal reads lens files named .ulens")
        check_outputs([(args.output, "an Unreal lens file", "the lens file")], [args.library], args.force)
        rows = write_ulens(library, args.output, sensor)
        print(f"wrote {args.output}: {rows} rows over focus and zoom, sensor {sensor:.3f} mm wide{note}")
        return 0
    from ..core.library.evaluate import calibration_at
    from ..exchange.opentrackio import encoders, lens_sample, write_samples

    samples = []
    if args.frames:
        for frame, focal, focus in _frames(args.frames):
            cal = calibration_at(library, focal, focus)
            samples.append((f"frame{frame:06d}", lens_sample(cal, sensor, name=f"frame {frame}", focus_m=focus,
                                                             encoders=encoders(library, focal, focus),
                                                             lens_name=library.name, frame=frame)))
    else:
        for station in library.stations:
            cal = calibration_at(library, station.settings.focal_mm,
                                 station.settings.focus_m if library.grid().varies_focus else None)
            samples.append((station.name.replace("@", "_"), lens_sample(
                cal, sensor, name=station.name, focus_m=station.settings.focus_m,
                encoders=encoders(library, station.settings.focal_mm, station.settings.focus_m), lens_name=library.name)))
    written = write_samples(samples, args.output, [args.library, *([args.frames] if args.frames else [])], args.force)
    print(f"wrote {len(written)} OpenTrackIO lens samples to {args.output}, sensor {sensor:.3f} mm wide{note}")
    return 0


def _sensor(args, library):
    """(the sensor width in mm, a note on where it came from)."""
    from ..core.validation import check_sensor_mm
    from ..exchange.ulens import implied_sensor_mm

    if args.sensor_width is not None:
        return check_sensor_mm(args.sensor_width, "--sensor-width"), ""
    return implied_sensor_mm(library), " (what the marked focal lengths imply; --sensor-width sets it)"


def _export_tde(args) -> int:
    """One 3DE lens file keyed on focal length (exchange/tde_library.py)."""
    from ..core.files import check_outputs
    from ..core.library.record import load_library
    from ..exchange.formats import FORMATS, check_path
    from ..exchange.tde_library import write_library_lens

    if args.frames:
        raise InputError(f"--frames is for --format opentrackio; a {args.format} lens file holds the whole range")
    row = FORMATS[args.format]
    check_path(row, args.output)
    check_outputs([(args.output, row.kind, "the lens file")], [args.library], args.force)
    library = load_library(args.library)
    sensor, note = _sensor(args, library)
    built = write_library_lens(library, args.output, args.format, sensor, args.fit_over)
    keys = built.keys
    if keys[0].focus_m is not None and built.lens.dynamic != "DISTORTION_DYNAMIC_FOCAL_LENGTH":
        span = f"focus {keys[0].focus_m:g} to {keys[-1].focus_m:g} m at {keys[0].focal_mm:g} mm"
    else:
        span = f"from {keys[0].focal_mm:g} to {keys[-1].focal_mm:g} mm"
    print(f"wrote {args.output}: {built.lens.model.label}, {built.lens.dynamic}, {len(keys)} keys per parameter "
          f"{span}, filmback {sensor:.3f} mm wide{note}")
    worst = max(keys, key=lambda k: k.conversion.judged.worst)
    region = "the trusted region" if worst.conversion.trusted is not None else "the frame"
    at = f"{worst.focal_mm:.4g} mm" + (f", focus {worst.focus_m:.4g} m" if worst.focus_m is not None else "")
    print(f"  the 3DE model misses our lens by up to {worst.conversion.judged.worst:.3g} px over {region} "
          f"(at {at}; export --fidelity on `library at` of a setting gives the whole table)")
    if built.centre_miss_px > 0.01:
        _warn([f"3DE's lens has one lens centre and pixel aspect for the whole range; the library's principal point "
               f"moves, so 3DE's camera is up to {built.centre_miss_px:.3g} px off ours at some focal lengths, on top "
               "of the fit"])
    return 0

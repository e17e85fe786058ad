"""`python -m zhang_calib export CALIBRATION -o OUT [--format ...]`: convert between calibration files.

Reads ours or OpenCV's (YAML/JSON/XML) and writes ours, OpenCV's, or a text summary; so it also imports.
"""
from __future__ import annotations

import argparse

from ..exchange.load import FORMATS


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "export",
        help="convert a calibration to OpenCV YAML/JSON, our JSON, or a text summary (and back)",
        description="Read our calibration JSON or an OpenCV FileStorage file and write it in another "
        "format. The format follows the output's suffix (.yaml/.yml/.xml OpenCV, .json ours, .txt "
        "summary) unless --format says otherwise (needed for OpenCV JSON).",
    )
    parser.add_argument("calibration", help="our calibration .json, or an OpenCV .yaml/.yml/.json/.xml")
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--format", choices=FORMATS, help="the output format (default: from -o's suffix)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..exchange.load import load_any, save_as

    cal = load_any(args.calibration)
    fmt = save_as(cal, args.output, args.format)
    print(f"wrote {args.output} ({fmt})")
    return 0

"""The panel's names for what the command line calls by its flags.

The core's sentences are written for the command line ("calibrate with --robust to drop them"); the
panel shows the same sentence with its own controls ("... with Robust set to Huber or Cauchy ..."). One
table, applied to everything the panel shows of the core's (warnings, advice, detection notes, build
messages) and to every error an operator reports (reporting.py). A flag with no control in the panel
keeps its command-line form, said as such.
"""
from __future__ import annotations

import re

#: (regular expression, the panel's words), applied in order: a longer phrase before its parts.
PHRASES = (
    (r"calibrate with --robust", "calibrate with Robust set to Huber or Cauchy"),
    (r"try --robust", "try Robust set to Huber"),
    (r"with --robust", "with a Robust loss"),
    (r"--robust", "Robust"),
    (r"use --fix-principal-point", "tick Fix principal point"),
    (r"--fix-principal-point", "Fix principal point"),
    (r"--fix-aspect", "Fix aspect"),
    (r"\(--free-skew\)", "(Free skew)"),
    (r"--free-skew", "Free skew"),
    (r"calibrate with --model fisheye", "calibrate with Distortion: Fisheye"),
    (r"recalibrate with --model brown", "recalibrate with Distortion: Brown"),
    (r"--model auto", "Distortion: Auto"),
    (r",? ?and look at the (views|photos) with --debug-dir", r", and look at the \1 with Show Detection"),
    (r"\(--photos FOLDER on the command line, or Add Photos in the panel\)", "(Add Photos)"),
    (r"pattern options \(or --board\)", "pattern settings (or Load board.json)"),
    (r"\(or --board\)", "(or Load board.json)"),
    (r"--squares-x/--squares-y", "Columns/Rows"),
    (r"--cols/--rows", "Columns/Rows"),
    (r"--cols", "Columns"),
    (r"--rows", "Rows"),
    (r"\(--marker\)", "(Marker)"),
    (r"--marker", "Marker"),
    (r"--dictionary", "Dictionary"),
    (r"--legacy", "Legacy layout"),
    (r"--max-frames (\d+)", r"Max frames \1"),
    (r"--max-frames", "Max frames"),
    (r"give --format", "choose the Format"),
    (r"\(export --format colmap\)", "(the COLMAP format)"),
    (r"give --overscan explicitly", "untick Auto overscan and give the Overscan"),
    (r"--fix (?=\w+=)", "Fix "),  # the Model box's Fix field takes the same name=value
    (r"choose one with --camera NAME, e\.g\. --camera \S+", "build it with Build Rig from File (Rigs)"),
)
_COMPILED = tuple((re.compile(pattern), words) for pattern, words in PHRASES)
#: A command-line flag left in a sentence (the test of the panel's texts).
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z-]*")


def panel_words(sentence: str) -> str:
    """`sentence` with the command line's flags put as the panel's own controls."""
    for pattern, words in _COMPILED:
        sentence = pattern.sub(words, sentence)
    return sentence

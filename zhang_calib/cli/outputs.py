"""The --force option of every command that writes; core/files.py: check_outputs says what it allows."""
from __future__ import annotations

import argparse


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", action="store_true",
                        help="replace existing outputs that zhang_calib did not write (an input never is)")

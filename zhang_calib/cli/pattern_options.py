"""The pattern options every command shares, and the one function that turns them into a BoardSpec.

- chessboard and circle grids: ``--cols N --rows N --square L`` (chessboard counts inner corners);
- charuco: ``--squares-x N --squares-y N --square L --marker L --dictionary NAME [--legacy]``;
- or ``--board board.json``, the file ``python -m zhang_calib pattern`` writes beside the printed sheet,
  so the settings detection uses are the ones that were printed.

Lengths carry their unit: ``25mm``, ``2.5cm``, ``0.025m`` or ``1in``; a bare number is refused (millimetres
or metres?). In a board.json a number is metres.
"""
from __future__ import annotations

import argparse

from ..core.errors import InputError
from ..core.patterns import PATTERN_TYPES, BoardSpec, load_board_json, parse_length

#: attribute name on args -> the option users type, for messages.
_OPTION_NAMES = {
    "cols": "--cols",
    "rows": "--rows",
    "squares_x": "--squares-x",
    "squares_y": "--squares-y",
    "square": "--square",
    "marker": "--marker",
    "dictionary": "--dictionary",
    "legacy": "--legacy",
    "markers": "--markers",
}


def add_pattern_arguments(parser: argparse.ArgumentParser, *, type_positional: bool = False) -> None:
    """Add the pattern options to ``parser``.

    Args:
        type_positional: the pattern type is a positional argument (``pattern chessboard ...``) rather
            than ``--pattern chessboard``.
    """
    group = parser.add_argument_group("pattern")
    if type_positional:
        group.add_argument("pattern", choices=PATTERN_TYPES, help="the kind of pattern")
    else:
        group.add_argument("--pattern", choices=PATTERN_TYPES, help="the kind of pattern (or use --board)")
    group.add_argument("--board", metavar="board.json", help="read the pattern settings from this file")
    group.add_argument("--cols", type=int, help="chessboard: inner corners across; circle grids: circles per row")
    group.add_argument("--rows", type=int, help="chessboard: inner corners down; circle grids: rows of circles")
    group.add_argument("--squares-x", type=int, help="charuco: squares across")
    group.add_argument("--squares-y", type=int, help="charuco: squares down")
    group.add_argument("--square", metavar="LENGTH",
                       help="square side (circle grids: spacing), with its unit: 25mm, 2.5cm, 0.025m or 1in")
    group.add_argument("--marker", metavar="LENGTH",
                       help="charuco: marker side; circle grids: circle diameter; with its unit (e.g. 18mm)")
    group.add_argument("--dictionary", help="charuco: ArUco dictionary, e.g. DICT_5X5_100")
    group.add_argument("--legacy", action="store_true", default=None,
                       help="charuco: OpenCV's pre-4.6 layout (boards with an even number of rows)")
    group.add_argument("--markers", action="store_true", default=None,
                       help="chessboard: three marker dots in its middle (OpenCV's radon checkerboard), so that a "
                       "board larger than the frame is still numbered (a lens grid, docs/lens-grid.md)")


def _given(args: argparse.Namespace) -> dict:
    return {k: getattr(args, k, None) for k in _OPTION_NAMES if getattr(args, k, None) is not None}


def spec_from_args(args: argparse.Namespace, *, default_square: float | None = None) -> BoardSpec:
    """The BoardSpec the options describe.

    Args:
        default_square: the square to use when ``--square`` is absent (metres); None makes it required.
    Raises:
        InputError: missing options, options of another pattern type, or ``--board`` contradicted by an
            option given alongside it.
    """
    given = _given(args)
    if getattr(args, "board", None):
        spec = load_board_json(args.board)
        _check_agrees(spec, given, args.board, getattr(args, "pattern", None))
        return spec
    kind = getattr(args, "pattern", None)
    if kind is None:
        raise InputError("say which pattern: --pattern chessboard|charuco|circles|acircles, or --board board.json")
    if "square" not in given and default_square is not None:
        given["square"] = default_square
    return BoardSpec.from_fields(kind, given, _OPTION_NAMES)


def _check_agrees(spec: BoardSpec, given: dict, where: str, kind: str | None) -> None:
    """An option typed beside --board must say the same as the file: a user cannot type 8 where 9 was printed."""
    if kind is not None and kind != spec.type:
        raise InputError(f"--pattern {kind} contradicts {where}, which describes a {spec.type}")
    file_values = {
        "cols": spec.cols, "rows": spec.rows, "squares_x": spec.cols, "squares_y": spec.rows,
        "square": spec.square, "marker": spec.marker, "dictionary": spec.dictionary, "legacy": spec.legacy,
        "markers": spec.markers,
    }
    for key, value in given.items():
        if key in ("square", "marker"):
            value = parse_length(value)
            same = file_values[key] is not None and abs(value - file_values[key]) <= 1e-9
        else:
            same = value == file_values[key]
        if not same:
            option = _OPTION_NAMES.get(key, "--" + key)
            raise InputError(f"{option} {given[key]} contradicts {where}, which says {file_values[key]}")

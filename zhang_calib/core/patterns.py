"""The settings of a printed calibration pattern, and the board points they imply.

One ``BoardSpec`` describes a pattern everywhere: the ``pattern`` command prints it, ``board.json``
stores it, detection reads it, and ``Board.spec`` carries its ``to_json()`` into the observations.
Pure Python and numpy: no OpenCV here (the dictionary table below only names ArUco dictionaries).

Counting follows OpenCV (docs/detection.md):

- ``chessboard``: ``cols x rows`` **inner corners** (OpenCV's ``patternSize``); ``square`` is the
  side of one square. With ``markers``, three dots mark its middle as OpenCV's ``radon_checkerboard``
  pattern does (``marker_cells``), so that a view of part of it, larger than the frame, still says which
  corner is which (``findChessboardCornersSB`` with ``CALIB_CB_LARGER | CALIB_CB_MARKER``).
- ``circles``: ``cols x rows`` circles; ``square`` is the centre-to-centre spacing; ``marker`` the
  circle diameter.
- ``acircles``: OpenCV's asymmetric grid, ``cols`` circles per row and ``rows`` rows (4 x 11 in
  OpenCV's sample). Point (row i, column j) sits at ``((2 j + i % 2) square, i square)``, so circles in
  one row are ``2 square`` apart, as in OpenCV's ``calibration.cpp``; ``marker`` is the diameter.
- ``charuco``: ``cols x rows`` **squares** (OpenCV's ``CharucoBoard`` size, ``squares_x x
  squares_y``); ``marker`` is the ArUco marker side; the points are the ``(cols-1) x (rows-1)`` inner
  corners, with OpenCV's ids.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError
from .files import read_json, write_json
from .types import Board

BOARD_FORMAT = "zhang_calib.board/1"
PATTERN_TYPES = ("chessboard", "charuco", "circles", "acircles")

#: ArUco dictionary name (OpenCV's ``cv2.aruco.DICT_*``) -> how many markers it holds.
ARUCO_DICTIONARIES = {
    **{f"DICT_{n}X{n}_{m}": m for n in (4, 5, 6, 7) for m in (50, 100, 250, 1000)},
    "DICT_ARUCO_ORIGINAL": 1024,
    "DICT_APRILTAG_16h5": 30,
    "DICT_APRILTAG_25h9": 35,
    "DICT_APRILTAG_36h10": 2320,
    "DICT_APRILTAG_36h11": 587,
    "DICT_ARUCO_MIP_36h12": 250,
}
DEFAULT_DICTIONARY = "DICT_5X5_100"
#: Every setting a board can have (board.json's keys, the command line's options without the dashes).
BOARD_SETTINGS = frozenset({"cols", "rows", "squares_x", "squares_y", "square", "marker", "dictionary", "legacy",
                            "markers"})

_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
_LENGTH = re.compile(r"^\s*([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(mm|cm|m|in)?\s*$")
#: The lengths a printed pattern's square or marker can have, metres: a tenth of a millimetre (a
#: microscope target) to 10 m (a stage backdrop). Outside, the number is a typo or a unit mix-up.
SMALLEST_LENGTH, LARGEST_LENGTH = 1e-4, 10.0


def parse_length(text: str | float | int) -> float:
    """A length as users write it, in metres: ``"25mm"``, ``"2.5cm"``, ``"0.025m"``, ``"1in"``.

    Text must say its unit: ``"25"`` could be millimetres or metres, so it is refused. A number (from
    a board.json or the Blender panel) is metres.
    Raises:
        InputError: no unit, an unknown unit, or a length no printed pattern has.
    """
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        value = float(text)
    else:
        match = _LENGTH.match(str(text))
        if not match:
            raise InputError(f"cannot read the length {text!r}; write it with a unit, like 25mm, 2.5cm or 0.025m")
        if match.group(2) is None:
            raise InputError(f"the length {text!r} has no unit: say 25mm, 2.5cm, 0.025m or 1in")
        value = float(match.group(1)) * _UNITS[match.group(2)]
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"the length {text!r} must be positive")
    if not SMALLEST_LENGTH <= value <= LARGEST_LENGTH:
        raise InputError(
            f"the length {text!r} is {format_length(value)}; a printed pattern's squares are "
            f"{format_length(SMALLEST_LENGTH)} to {LARGEST_LENGTH:g} m: check the number and its unit"
        )
    return value


def format_length(metres: float) -> str:
    """A length for people: ``0.025`` -> ``"25 mm"`` (at most 3 decimals, trailing zeros dropped)."""
    return f"{metres * 1000:.3f}".rstrip("0").rstrip(".") + " mm"


@dataclass(frozen=True)
class BoardSpec:
    """A calibration pattern's settings (see the module docstring for how each type counts).

    Attributes:
        type: "chessboard", "charuco", "circles" or "acircles".
        cols, rows: inner corners (chessboard), circles (circle grids) or squares (charuco).
        square: square side or circle spacing, metres.
        marker: ArUco marker side (charuco, required) or circle diameter (circle grids, optional), metres.
        dictionary: ArUco dictionary name (charuco only), e.g. "DICT_5X5_100".
        legacy: OpenCV's legacy ChArUco layout (before 4.6, boards with an even number of rows start
            with a marker, not a black square); charuco only.
        markers: a chessboard with OpenCV's three marker dots in its middle (module docstring), which
            detection uses to number the corners of a view that holds only part of the board.
    """

    type: str
    cols: int
    rows: int
    square: float
    marker: float | None = None
    dictionary: str | None = None
    legacy: bool = False
    markers: bool = False

    def __post_init__(self):
        if self.type not in PATTERN_TYPES:
            raise InputError(f"unknown pattern {self.type!r}; choose one of {', '.join(PATTERN_TYPES)}")
        for name in ("cols", "rows"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value != int(value):
                raise InputError(f"{self._count_name(name)} must be a whole number, not {value!r}")
            object.__setattr__(self, name, int(value))
        smallest = 3 if self.type == "charuco" else 2
        if self.type == "circles":
            smallest = 3  # findCirclesGrid needs 3 x 3 at least to tell the grid from a line
        for name in ("cols", "rows"):
            if getattr(self, name) < smallest:
                raise InputError(
                    f"{self._count_name(name)} is {getattr(self, name)}; a {self.type} needs at least "
                    f"{smallest}"
                )
        object.__setattr__(self, "square", parse_length(self.square))
        if self.marker is not None:
            object.__setattr__(self, "marker", parse_length(self.marker))
        if self.type == "charuco":
            self._check_charuco()
        else:
            if self.dictionary is not None or self.legacy:
                raise InputError(f"a {self.type} has no ArUco dictionary or legacy layout; only charuco does")
            if self.type == "chessboard" and self.marker is not None:
                raise InputError("a chessboard has no marker length; only charuco and circle grids do")
            if self.marker is not None and self.marker >= self._circle_room():
                raise InputError(
                    f"circles of {format_length(self.marker)} overlap at a spacing of "
                    f"{format_length(self.square)}; make them smaller than {format_length(self._circle_room())}"
                )
        if self.markers and self.type != "chessboard":
            raise InputError(f"only a chessboard takes the marker dots (--markers), not a {self.type}")
        if self.markers and min(self.cols, self.rows) < 4:
            raise InputError("a chessboard with marker dots needs at least 4 x 4 inner corners")

    def _count_name(self, name: str) -> str:
        if self.type == "charuco":
            return {"cols": "squares x", "rows": "squares y"}[name]
        return name

    def _circle_room(self) -> float:
        # The closest two circle centres: a row step in a symmetric grid, a diagonal in an asymmetric one.
        return self.square * (math.sqrt(2) if self.type == "acircles" else 1.0)

    def _check_charuco(self):
        if self.marker is None:
            raise InputError("a charuco board needs a marker length (--marker), smaller than the square")
        if self.marker >= self.square:
            raise InputError(
                f"the marker ({format_length(self.marker)}) must be smaller than the square "
                f"({format_length(self.square)})"
            )
        if self.dictionary is None:
            object.__setattr__(self, "dictionary", DEFAULT_DICTIONARY)
        if self.dictionary not in ARUCO_DICTIONARIES:
            raise InputError(
                f"unknown ArUco dictionary {self.dictionary!r}; use one of {', '.join(ARUCO_DICTIONARIES)}"
            )
        needed = self.marker_count
        have = ARUCO_DICTIONARIES[self.dictionary]
        if needed > have:
            raise InputError(
                f"a {self.cols} x {self.rows} charuco board needs {needed} markers, but {self.dictionary} "
                f"has only {have}; pick a larger dictionary"
            )

    # ---- derived sizes -------------------------------------------------------------------------------

    @property
    def squares_x(self) -> int:
        """ChArUco squares across (OpenCV's ``squaresX``); same as ``cols``."""
        return self.cols

    @property
    def squares_y(self) -> int:
        """ChArUco squares down (OpenCV's ``squaresY``); same as ``rows``."""
        return self.rows

    @property
    def marker_count(self) -> int:
        """ArUco markers on a charuco board (one per white square): floor(cols * rows / 2)."""
        return (self.cols * self.rows) // 2 if self.type == "charuco" else 0

    @property
    def point_count(self) -> int:
        """How many points ``object_points()`` returns."""
        if self.type == "charuco":
            return (self.cols - 1) * (self.rows - 1)
        return self.cols * self.rows

    def marker_cells(self) -> dict[str, tuple[float, float]]:
        """With ``markers``: where OpenCV's three dots sit, as the centres of their squares in inner-corner
        coordinates (corner (c, r) is object point r * cols + c): "white dot", the black square next to
        the board's middle, and "black dots" (two), the white squares above it and to its right, an L
        that tells the board's orientation. OpenCV's ``meta`` calls them 3 and 4."""
        c, r = (self.cols + 1) // 2, (self.rows + 1) // 2  # a square near the middle (squares count from 0)
        if (c + r) % 2:  # square (c, r) is black when c + r is even (the corner square is black)
            c -= 1
        return {"white dot": (c - 0.5, r - 0.5), "black dots": ((c - 0.5, r - 1.5), (c + 0.5, r - 0.5))}

    @property
    def pattern_size(self) -> tuple[int, int]:
        """OpenCV's ``patternSize`` (points per row, rows) for chessboards and circle grids."""
        return (self.cols, self.rows)

    def object_points(self) -> np.ndarray:
        """The board points, (N, 2) float, metres, in row-major order: the order detection returns.

        Point id k is row ``k // width``, column ``k % width``, with width = cols (charuco: cols - 1).
        Chessboard: (c s, r s). ChArUco: OpenCV's ``getChessboardCorners``, ((c+1) s, (r+1) s), measured
        from the board's outer corner. Symmetric circles: (c s, r s). Asymmetric: ((2c + r % 2) s, r s).
        """
        s = self.square
        width, height = (self.cols - 1, self.rows - 1) if self.type == "charuco" else (self.cols, self.rows)
        r, c = np.divmod(np.arange(width * height), width)
        if self.type == "charuco":
            x, y = (c + 1) * s, (r + 1) * s
        elif self.type == "acircles":
            x, y = (2 * c + r % 2) * s, r * s
        else:
            x, y = c * s, r * s
        return np.column_stack([x, y]).astype(float)

    def board(self) -> Board:
        """A core ``Board`` with these points and this spec."""
        return Board(self.object_points(), self.to_json())

    def describe(self) -> str:
        """One line for sheets, tables and logs, e.g. ``chessboard 9 x 6 inner corners, square 25 mm``."""
        if self.type == "chessboard":
            text = f"chessboard {self.cols} x {self.rows} inner corners, square {format_length(self.square)}"
            return text + (", marker dots" if self.markers else "")
        if self.type == "charuco":
            text = (
                f"charuco {self.cols} x {self.rows} squares, square {format_length(self.square)}, "
                f"marker {format_length(self.marker)}, {self.dictionary}"
            )
            return text + (", legacy layout" if self.legacy else "")
        kind = "asymmetric circles" if self.type == "acircles" else "circles"
        text = f"{kind} {self.cols} x {self.rows}, spacing {format_length(self.square)}"
        return text + (f", diameter {format_length(self.marker)}" if self.marker else "")

    # ---- JSON ----------------------------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """The ``zhang_calib.board/1`` dict, with the same names as the command-line options.

        Lengths are in metres. ChArUco writes ``squares_x``/``squares_y``; the others ``cols``/``rows``.
        """
        out: dict[str, Any] = {"format": BOARD_FORMAT, "type": self.type}
        if self.type == "charuco":
            out.update(squares_x=self.cols, squares_y=self.rows, square=self.square, marker=self.marker,
                       dictionary=self.dictionary, legacy=bool(self.legacy))
        else:
            out.update(cols=self.cols, rows=self.rows, square=self.square)
            if self.marker is not None:
                out["marker"] = self.marker
            if self.markers:
                out["markers"] = True
        return out

    @classmethod
    def from_fields(cls, kind: str | None, fields: dict[str, Any], names: dict[str, str] | None = None) -> "BoardSpec":
        """The one builder: a spec from settings named as board.json and the command line name them.

        Args:
            kind: the pattern type.
            fields: {setting: value} of the settings given: ``cols``/``rows`` (``squares_x``/``squares_y``
                for charuco), ``square``, ``marker``, ``dictionary``, ``legacy``. Lengths are numbers
                (metres) or text with a unit.
            names: how to call each setting in messages (e.g. {"cols": "--cols"}); default its own name.
        Raises:
            InputError: an unknown type, a setting of another pattern type, a missing one, or values that
                make no pattern.
        """
        names = names or {}

        def called(key):
            return names.get(key, key)

        if kind not in PATTERN_TYPES:
            raise InputError(f"type must be one of {', '.join(PATTERN_TYPES)}, not {kind!r}")
        counts = ("squares_x", "squares_y") if kind == "charuco" else ("cols", "rows")
        applies = set(counts) | {"square", "marker", "dictionary", "legacy"}
        if kind != "charuco":
            applies -= {"dictionary", "legacy"} | ({"marker"} if kind == "chessboard" else set())
        if kind == "chessboard":
            applies |= {"markers"}
        unknown = sorted(set(fields) - BOARD_SETTINGS)
        if unknown:
            raise InputError(f"unknown setting(s) {', '.join(unknown)} for a {kind} board")
        wrong = [called(k) for k in fields if k not in applies]
        if wrong:
            other = {"squares_x", "squares_y", "cols", "rows"} & set(fields) - set(counts)
            hint = f"; it takes {called(counts[0])}/{called(counts[1])}" if other else ""
            raise InputError(f"{' '.join(wrong)} do(es) not apply to a {kind} pattern{hint}")
        needed = list(counts) + ["square"] + (["marker"] if kind == "charuco" else [])
        missing = [called(k) for k in needed if fields.get(k) is None]
        if missing:
            raise InputError(f"a {kind} pattern needs {', '.join(missing)}")
        return cls(kind, fields[counts[0]], fields[counts[1]], fields["square"], fields.get("marker"),
                   fields.get("dictionary"), bool(fields.get("legacy", False)), bool(fields.get("markers", False)))

    @classmethod
    def from_json(cls, data: Any, where: str = "board") -> "BoardSpec":
        """Read ``to_json()``'s dict back. Lengths may be numbers (metres) or strings like ``"25mm"``.

        Raises:
            InputError: not a board dict, or settings that do not make a pattern.
        """
        if not isinstance(data, dict):
            raise InputError(f"{where}: a board must be a JSON object, not {type(data).__name__}")
        if data.get("format", BOARD_FORMAT) != BOARD_FORMAT:
            raise InputError(f"{where} is not a {BOARD_FORMAT} file (its format is {data.get('format')!r})")
        fields = {k: v for k, v in data.items() if k not in ("format", "type")}
        try:
            return cls.from_fields(data.get("type"), fields)
        except InputError as error:
            raise InputError(f"{where}: {error}") from None


def save_board_json(spec: BoardSpec, path: str | os.PathLike) -> None:
    """Write ``spec`` to ``path`` (``board.json``) atomically."""
    write_json(path, spec.to_json())


def load_board_json(path: str | os.PathLike) -> BoardSpec:
    """Read a ``board.json`` written by ``save_board_json`` (or by hand).

    Raises:
        InputError: unreadable, not JSON, or not a valid board.
    """
    return BoardSpec.from_json(read_json(path, "the board file"), str(path))

"""Files, the one way we read and write them: never half a file, never a lost input, one clear error.

- **Atomic writes.** Every output goes to a temporary file in the target's own folder, named
  ``.<stem>.zhang-partial-<pid>-<token><suffix>`` (the suffix is kept, because OpenCV and Blender pick
  the format by it), and is moved over the target with ``os.replace`` only when it is complete. Any
  exception, Ctrl-C included, removes the temporary file. A process killed outright (SIGKILL) cannot
  clean up, so each later write into that folder first removes partial files of our naming whose
  process is gone.
- **Outputs checked before the work.** ``check_output`` refuses a path that is one of the inputs, two
  outputs that are one file, a missing or read-only folder, and an existing file of another kind (a
  photo, or an observations file about to become a calibration), before any long work starts.
- **JSON read** with one error for every way it can fail (missing, unreadable, not UTF-8, not JSON).
- **Sequence numbers**: the one rule for names like ``left07.jpg`` or ``frame_0012.png``.
"""
from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
from pathlib import Path
from typing import Any, Iterable, Iterator

from .errors import InputError

#: Marks our temporary files: ``.<stem>.zhang-partial-<pid>-<token><suffix>``.
PARTIAL_MARK = ".zhang-partial-"
_PARTIAL = re.compile(r"^\.(?P<stem>.*)" + re.escape(PARTIAL_MARK) + r"(?P<pid>\d+)-[0-9a-f]+(?P<suffix>\.[^.]*)?$")

#: A numbered file name: prefix, the digits, the extension (``left`` ``07`` ``.jpg``).
SEQUENCE_NAME = re.compile(r"^(.*?)(\d+)(\.[^.]+)$")


def sequence_parts(name: str) -> tuple[str, int, int, str] | None:
    """(prefix, number, digit count, extension) of a numbered file name, or None.

    ``left07.jpg`` -> ("left", 7, 2, ".jpg"); the last run of digits before the extension counts.
    """
    match = SEQUENCE_NAME.match(os.path.basename(name))
    if not match:
        return None
    return match.group(1), int(match.group(2)), len(match.group(2)), match.group(3)


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # someone else's live process, or a platform without signal 0: leave it alone
    return True


def remove_stale_partials(folder: str | os.PathLike) -> int:
    """Delete our temporary files (and folders: a frame sequence is built as one) in `folder` whose
    writing process no longer runs; returns how many."""
    removed = 0
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    for entry in entries:
        match = _PARTIAL.match(entry.name)
        if not match or _process_alive(int(match.group("pid"))):
            continue
        with contextlib.suppress(OSError):
            if entry.is_dir(follow_symlinks=False):
                import shutil  # here: only clearing a folder of ours needs it

                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
            removed += 1
    return removed


def partial_path(target: str | os.PathLike) -> Path:
    """A fresh temporary name beside `target`, with the same suffix."""
    target = Path(target)
    return target.with_name(f".{target.stem}{PARTIAL_MARK}{os.getpid()}-{secrets.token_hex(4)}{target.suffix}")


def check_folder_writable(path: str | os.PathLike, what: str = "the output") -> Path:
    """The folder `path` will be written into, or an InputError saying why it cannot be."""
    folder = Path(path).resolve().parent
    if not folder.exists():
        raise InputError(f"cannot write {what} {path}: the folder {folder} does not exist; create it first")
    if not folder.is_dir():
        raise InputError(f"cannot write {what} {path}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"cannot write {what} {path}: the folder {folder} is not writable")
    return folder


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path to write `target`'s content to; it becomes `target` when the block ends.

    The block writes the temporary file (with any writer: Python, OpenCV, Blender). On success it
    replaces `target` in one step; on any exception, Ctrl-C included, it is removed and `target` is
    left as it was.
    Raises:
        InputError: the folder is missing or not writable, or the block wrote nothing.
    """
    target = Path(target)
    folder = check_folder_writable(target)
    remove_stale_partials(folder)
    tmp = partial_path(target)
    try:
        yield tmp
        if not tmp.is_file():
            raise InputError(f"could not write {target}: nothing was written")
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _write_error(target: Path, error: OSError) -> InputError:
    return InputError(f"could not write {target}: {error.strerror or error}")


def write_text(target: str | os.PathLike, text: str) -> None:
    """Write `text` (UTF-8) to `target` atomically."""
    target = Path(target)
    try:
        with atomic_path(target) as tmp:
            tmp.write_text(text, encoding="utf-8")
    except OSError as error:
        raise _write_error(target, error) from None


def write_bytes(target: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `target` atomically."""
    target = Path(target)
    try:
        with atomic_path(target) as tmp:
            tmp.write_bytes(data)
    except OSError as error:
        raise _write_error(target, error) from None


def json_text(data: Any) -> str:
    """`data` as strict JSON (no NaN or infinity) that people can read and that is quick to write.

    Objects are spread over lines, one key a line, indented one space a level, and so are lists of
    objects; any other list is one line. A calibration's K is then one line and each view's residuals
    one line, not a line per number: those lists go through json's C encoder, which an indented dump
    cannot use (400 views' residuals: 1.85 s indented, a tenth of that so).
    """
    parts: list[str] = []
    _json_parts(data, "", parts)
    return "".join(parts)


#: json.dumps(allow_nan=False)'s encoder, made once (json.dumps makes one a call when given an option).
_STRICT = json.JSONEncoder(allow_nan=False)


def _strict_encode():
    """_STRICT.encode, or the same C encoder made once and called straight: encode() makes a new one for
    every value, and a calibration's JSON is some 1,200 values (each view's residuals, ids, flags, pose).
    It checks for no circular reference: our data have none."""
    from json import encoder

    if encoder.c_make_encoder is None:  # a Python without json's C speedups
        return _STRICT.encode
    make = encoder.c_make_encoder(None, _STRICT.default, encoder.encode_basestring_ascii, None, ": ", ", ",
                                  False, False, False)

    def encode(value: Any) -> str:
        if isinstance(value, str):
            return encoder.encode_basestring_ascii(value)
        return "".join(make(value, 0))

    return encode


_encode = _strict_encode()


class JSONText(str):
    """Text that is JSON already (`fixed_point_texts`): `json_text` writes it as it is."""


#: The three digits of every number below 1000, as the bytes of a little-endian uint32 (a fourth, 0).
_TRIPLES = None


def _digit_triples(values):
    """(N, 3) uint8: the three decimal digits (ASCII) of each of `values` (int64, 0 to 999)."""
    import numpy as np

    global _TRIPLES
    if _TRIPLES is None:
        i = np.arange(1000)
        _TRIPLES = ((48 + i // 100) | ((48 + i // 10 % 10) << 8) | ((48 + i % 10) << 16)).astype("<u4")
    return _TRIPLES[values].view(np.uint8).reshape(-1, 4)[:, :3]


def fixed_point_texts(blocks, decimals: int) -> list[JSONText]:
    """Each block, (n_i, k) numbers, as the JSON text of a list of n_i lists of k numbers, each written
    with `decimals` digits after the point: the nearest such decimal, so within half the last digit of
    the number (``[[0.012300, -1.250000], [...], ...]``; a number that rounds to zero is 0, unsigned).

    For derived figures written in bulk (a calibration's residuals, some 40,000 numbers at 150 views):
    json writes a float as the shortest text that reads back to the same double, a microsecond a number
    in Python; these are formatted as integers, all blocks' numbers at once, with numpy.

    Raises:
        ValueError: a NaN or an infinity, as json's strict encoder does.
    """
    import numpy as np

    blocks = [np.asarray(b, dtype=float) for b in blocks]
    filled = [b for b in blocks if b.size]
    if not filled:
        return [JSONText("[]") for _ in blocks]
    k = filled[0].shape[1] if filled[0].ndim == 2 else 0
    if k < 1 or any(b.ndim != 2 or b.shape[1] != k for b in filled):
        raise ValueError("fixed_point_texts takes blocks of rows of one length")
    blocks = [b if b.size else b.reshape(0, k) for b in blocks]
    rows = np.concatenate(blocks)
    n, unit = len(rows), 10 ** int(decimals)
    if not np.isfinite(rows).all():
        raise ValueError("Out of range float values are not JSON compliant")
    scaled = np.rint(rows * float(unit))
    if np.abs(scaled).max() >= 2.0 ** 53:  # beyond exact integers: json's own text of the rounded numbers
        return [JSONText(_encode(np.round(b, decimals).tolist())) for b in blocks]
    whole = np.abs(scaled).astype(np.int64)
    integer, fraction = np.divmod(whole, unit)
    digits = len(str(int(integer.max())))  # of the widest integer part
    fraction_groups = -(-int(decimals) // 3)
    # Each number in a fixed-width run of bytes: its opening bracket (a row's first number), sign,
    # integer digits, point, fraction digits (in groups of three), then ", " (between numbers), "], "
    # (at a row's end) or "]" and a line break (at a block's end). The bytes a number does not use (a
    # positive sign, leading zeros) are 0 and taken out of the text at once: few, as most numbers are
    # as wide as the widest.
    number = 2 + digits + 1 + 3 * fraction_groups + 3
    chars = np.empty((n, k, number), dtype=np.uint8)
    chars[:, 0, 0] = ord("[")
    chars[:, 1:, 0] = 0
    chars[:, :, 1] = np.where(scaled < 0, ord("-"), 0)  # a number rounded to 0 is not negative
    rest = integer
    for j in range(digits - 1, -1, -1):  # the least significant digit first
        rest, digit = np.divmod(rest, 10) if j else (rest, rest)
        chars[:, :, 2 + j] = digit
        chars[:, :, 2 + j] += ord("0")
    for j in range(digits - 1):  # a leading zero is no digit
        chars[:, :, 2 + j] *= integer >= 10 ** (digits - 1 - j)
    point = 2 + digits
    chars[:, :, point] = ord(".") if decimals > 0 else 0
    rest = fraction * 10 ** (3 * fraction_groups - int(decimals))
    for g in range(fraction_groups - 1, -1, -1):
        rest, three = np.divmod(rest, 1000) if g else (rest, rest)
        chars[:, :, point + 1 + 3 * g:point + 4 + 3 * g] = _digit_triples(three.reshape(-1)).reshape(n, k, 3)
    chars[:, :, point + 1 + int(decimals):point + 1 + 3 * fraction_groups] = 0
    tail = point + 1 + 3 * fraction_groups
    chars[:, :, tail:tail + 3] = np.frombuffer(b", \0", dtype=np.uint8)
    chars[:, -1, tail:tail + 3] = np.frombuffer(b"], ", dtype=np.uint8)
    sizes = [len(b) for b in blocks]
    ends = np.cumsum(sizes)[np.array(sizes) > 0] - 1
    chars[ends, -1, tail + 1:tail + 3] = np.frombuffer(b"\n\0", dtype=np.uint8)
    pieces = iter(chars.tobytes().replace(b"\0", b"").decode("ascii").split("\n"))
    return [JSONText("[" + next(pieces) + "]" if size else "[]") for size in sizes]


def repeated_texts(arrays) -> list[JSONText]:
    """Each array's JSON text (a list, as `json_text` writes it), made once for arrays that repeat: a
    calibration's views mostly share their point ids and their inlier flags."""
    import numpy as np

    made: dict = {}
    out = []
    for array in arrays:
        array = np.asarray(array)
        key = (array.dtype.str, array.shape, array.tobytes())
        text = made.get(key)
        if text is None:
            text = made[key] = JSONText(_encode(array.tolist()))
        out.append(text)
    return out


#: Each key's JSON text, made once: a calibration repeats a view's keys hundreds of times.
_KEYS: dict[str, str] = {}


#: Values written on one line as they are: no object inside, so no call of `_json_parts` of their own.
_LEAVES = (str, int, float, bool, type(None))


def _json_parts(value: Any, indent: str, parts: list[str]) -> None:
    inner = indent + " "
    if isinstance(value, dict) and value:
        first = True
        for key, item in value.items():
            if not isinstance(key, str):
                raise TypeError(f"JSON keys must be text, not {key!r}")
            text = _KEYS.get(key)
            if text is None:
                text = _KEYS[key] = json.dumps(key)
            parts.append(("{\n" if first else ",\n") + inner + text + ": ")
            first = False
            kind = type(item)
            if kind is JSONText:  # what the branches below would write, without the call (a result's
                parts.append(item)  # views are some 1,200 such values)
            elif kind in _LEAVES or (kind is list and not any(issubclass(k, dict) for k in set(map(type, item)))):
                parts.append(_encode(item))
            else:
                _json_parts(item, inner, parts)
        parts.append("\n" + indent + "}")
    elif isinstance(value, (list, tuple)) and any(issubclass(kind, dict) for kind in set(map(type, value))):
        # (the item types gathered first: a view's residuals are hundreds of items, none of them an object)
        for i, item in enumerate(value):
            parts.append(("[\n" if i == 0 else ",\n") + inner)
            _json_parts(item, inner, parts)
        parts.append("\n" + indent + "]")
    elif isinstance(value, JSONText):
        parts.append(value)
    else:
        parts.append(_encode(value))


def write_json(target: str | os.PathLike, data: Any) -> None:
    """Write `data` as strict, readable JSON (`json_text`) to `target` atomically."""
    write_text(target, json_text(data) + "\n")


def read_text(path: str | os.PathLike, what: str = "") -> str:
    """The UTF-8 text in `path`, or an InputError saying why it cannot be read (`what` names the
    file's role, e.g. "the observations")."""
    path = Path(path)
    label = f"{what} {path}" if what else str(path)
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise InputError(f"cannot read {label}: it is a folder, not a file") from None
    except OSError as error:
        raise InputError(f"cannot read {label}: {error.strerror or error}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputError(f"{label} is not a UTF-8 text file (byte {error.start} is not text)") from None


def read_json(path: str | os.PathLike, what: str = "") -> Any:
    """The JSON in `path`, or an InputError saying why it cannot be read (`what` names the file's role)."""
    label = f"{what} {path}" if what else str(path)
    text = read_text(path, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(f"{label} is not valid JSON (line {error.lineno}: {error.msg})") from None
    except RecursionError:
        raise InputError(f"{label} is nested too deeply to be a file of ours") from None


# ---- what kind of file is already there ----------------------------------------------------------

_IMAGE_MAGIC = (
    (b"\xff\xd8\xff", "a JPEG photo"),
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"II*\x00", "a TIFF image"),
    (b"MM\x00*", "a TIFF image"),
    (b"BM", "a BMP image"),
    (b"v/1\x01", "an OpenEXR image"),
    (b"RIFF", "a RIFF (WebP, AVI) file"),
    (b"BLENDER", "a .blend file"),
    (b"%PDF", "a PDF"),
)

#: The mark each of our writers leaves in the first 4 kB of a file of that kind (a JSON file of ours
#: is known by its "format"). An existing file of the kind being written is replaced without --force
#: only when it carries the mark: it is a file this program wrote.
OUR_MARKS = {
    "an OpenCV calibration file": b"zhang_calib_model",  # exchange/opencv_files.py writes the key
    "a Nuke script": b"#! nuke script written by zhang_calib",  # exchange/nuke.py
    "a 3DEqualizer lens file": b"zhang_calib ",  # exchange/tde.py: the lens name starts with it
    "a COLMAP text model file": b"# zhang_calib",  # exchange/colmap.py: cameras.txt's comment
    "an OpenCV stereo calibration file": b"zhang_calib_pair",  # exchange/stereo.py writes the key
    "an Unreal lens file": b"zhang_calib lens library",  # exchange/ulens.py: the writer in userMetadata
    "a calibration summary": b"zhang_calib calibration summary",  # exchange/summary.py
    "a web page": b'<meta name="generator" content="zhang_calib">',  # exchange/report.py
    "an SVG image": b"<!-- written by zhang_calib -->",  # targets/svg.py
    "a PDF": b"% written by zhang_calib",  # targets/pdf.py
    "a PNG image": b"tEXtSoftware\x00zhang_calib",  # targets/raster.py
}
#: Marks of .blend files (python -m zhang_calib blend, build-scene) lie anywhere in the file.
BLEND_MARK = b"zhang_calib_written_by"
_HEAD = 4096


def _text_kind(head: bytes) -> str | None:
    """The kinds of text file we write and recognise (other tools' too), from the first 4 kB."""
    first_line = head.split(b"\n", 1)[0]
    if head.startswith(b"#!") and b"nuke" in first_line.lower():
        return "a Nuke script"
    if head.startswith(b"zhang_calib calibration summary"):
        return "a calibration summary"
    if any(head.startswith(tag) for tag in (b"# Camera list with one line", b"# Image list with two lines",
                                            b"# 3D point list with one line", b"# Rig calib list with one line",
                                            b"# Frame list with one line")):
        return "a COLMAP text model file"
    lower = head.lstrip()[:200].lower()
    if lower.startswith(b"<!doctype html") or lower.startswith(b"<html"):
        return "a web page"
    if b"<svg" in head:
        return "an SVG image"
    if b"\n3DE4 " in head or b"\n3DE Classic LD Model" in head:
        return "a 3DEqualizer lens file"
    complete = head.splitlines() if len(head) < _HEAD else head.splitlines()[:-1]  # the last may be cut
    lines = [line.split() for line in complete if line.strip()]
    if lines and all(len(line) in (7, 8) and all(_is_number(x) for x in line) for line in lines):
        return "a Nuke .chan file"  # frame, translation, rotation (and focal length): numbers only
    return None


def _is_number(text: bytes) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def file_kind(path: str | os.PathLike) -> str | None:
    """What an existing file holds, as a phrase ("a JPEG photo", "a zhang_calib.observations/1 file"),
    or None when it is absent or not a kind we recognise."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            head = handle.read(_HEAD)
    except OSError:
        return None
    for magic, kind in _IMAGE_MAGIC:
        if head.startswith(magic):
            return kind
    if len(head) >= 8 and head[4:8] == b"ftyp":
        return "a video (MP4/MOV)"
    if head.startswith(b"\x1a\x45\xdf\xa3"):
        return "a video (Matroska)"
    stripped = head.lstrip()
    if b"zhang_calib_pair" in head:  # exchange/stereo.py's FileStorage file, in any of its formats
        return "an OpenCV stereo calibration file"
    if stripped.startswith(b"{"):
        match = re.search(rb'"format"\s*:\s*"([^"]{1,80})"', head)
        if match:
            return f"a {match.group(1).decode('utf-8', 'replace')} file"
        if b"camera_matrix" in head:
            return "an OpenCV calibration file"
        if b'"LensFile"' in head and b'"metadata"' in head:
            return "an Unreal lens file"
        if b'"OpenTrackIO"' in head and b'"protocol"' in head:
            return "an OpenTrackIO sample"  # no mark of who wrote it: replaced only with --force
    if stripped.startswith(b"%YAML") or stripped.startswith(b"<?xml"):
        if b"camera_matrix" in head:
            return "an OpenCV calibration file"
    return _text_kind(head)


def written_by_us(path: str | os.PathLike, kind: str | None = None) -> bool:
    """Whether the existing file at `path` is one this program wrote, by its format tag or our mark
    (OUR_MARKS); False for a file that carries no mark (an OpenEXR image, a .chan) or is absent."""
    kind = kind or file_kind(path)
    if kind is None:
        return False
    if kind.startswith("a zhang_calib."):
        return True
    try:
        with open(path, "rb") as handle:
            if kind == "a .blend file":
                return any(BLEND_MARK in chunk for chunk in _overlapping_chunks(handle, len(BLEND_MARK)))
            head = handle.read(_HEAD)
    except OSError:
        return False
    mark = OUR_MARKS.get(kind)
    return mark is not None and mark in head


def _overlapping_chunks(handle, overlap: int, size: int = 1 << 24) -> Iterator[bytes]:
    """The file in chunks of `size` bytes, each starting `overlap` bytes before the last one ended."""
    tail = b""
    while True:
        chunk = handle.read(size)
        if not chunk:
            return
        yield tail + chunk
        tail = chunk[-overlap:]


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True when two paths name one file (or one would-be file), however they are written: through
    symlinks (to files or to folders, dangling ones too) and hard links."""
    try:
        if os.path.samefile(a, b):
            return True
    except OSError:
        pass
    return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def _force_hint(kind: str) -> str:
    return f"pass --force to replace it with {kind}, or choose another name"


def check_output(output: str | os.PathLike, kind: str, inputs: Iterable[str | os.PathLike] = (),
                 other_outputs: Iterable[str | os.PathLike] = (), what: str = "the output",
                 force: bool = False) -> Path:
    """Refuse an output that would lose data, before any work is done.

    Args:
        output: the path to be written.
        kind: what will be written there, as `file_kind` words it (e.g. "a zhang_calib.calibration/1 file").
        inputs: the files (or folders) the command reads; the output may be none of them.
        other_outputs: the command's other outputs; no two may be one file (`check_outputs` checks a
            command's outputs all at once).
        what: the output's role, for messages ("the calibration", "--observations-out").
        force: replace an existing file that is not ours (never an input).
    Returns:
        The output path.
    Raises:
        InputError: the output is an input, another output, a folder, in a missing or read-only
            folder, or an existing file this program did not write (or of another kind) without `force`.
    """
    output = Path(output)
    for path in inputs:
        if same_file(output, path):
            raise InputError(f"{what} {output} is also an input; refusing to overwrite it: choose another name")
    for path in other_outputs:
        if path is not None and same_file(output, path):
            raise InputError(f"{what} {output} is also another output of this command; give each its own name")
    if output.is_dir():
        raise InputError(f"{what} {output} is a folder; give a file name")
    check_folder_writable(output, what)
    if force or not os.path.lexists(output):
        return output
    existing = file_kind(output)
    if existing is None:
        raise InputError(f"{output} exists and is not a file zhang_calib wrote; {_force_hint(kind)}")
    if existing != kind:
        raise InputError(f"{output} holds {existing}; refusing to replace it with {kind}: pass --force to "
                         "replace it, or choose another name")
    if not written_by_us(output, existing):
        unmarked = existing not in OUR_MARKS and existing != "a .blend file" and not existing.startswith("a zhang_calib.")
        why = "such files carry no mark of who wrote them" if unmarked else "zhang_calib did not write it"
        raise InputError(f"{output} holds {existing} and {why}; pass --force to replace it, or choose another name")
    return output


def check_outputs(outputs: Iterable[tuple[str | os.PathLike | None, str, str]],
                  inputs: Iterable[str | os.PathLike] = (), force: bool = False,
                  written_with_first: bool = False) -> None:
    """`check_output` for each of a command's outputs, given as (path, kind, what) (a None path is
    not written), after refusing any two that are one file, however named: all before any work.

    Args:
        written_with_first: the outputs after the first are written together with it (a Nuke script's
            ST maps, a report page's figures), so where the first is ours, they are ours too: an
            OpenEXR image carries no mark of its own.
    """
    given = [(Path(path), kind, what) for path, kind, what in outputs if path is not None]
    inputs = list(inputs)
    for i, (path, _, what) in enumerate(given):
        for other, _, other_what in given[:i]:
            if same_file(path, other):
                raise InputError(f"{what} {path} is also another output of this command ({other_what} "
                                 f"{other}); give each its own name")
    for i, (path, kind, what) in enumerate(given):
        check_output(path, kind, inputs, (), what, force)
        if i == 0 and written_with_first and os.path.lexists(path):
            force = force or written_by_us(path, kind)


def check_output_folder(folder: str | os.PathLike, files: Iterable[tuple[str | os.PathLike, str, str]],
                        inputs: Iterable[str | os.PathLike] = (), what: str = "the output folder",
                        force: bool = False) -> Path:
    """Refuse a folder to write into before any work: an input, a file, a parent that is a file or not
    writable (missing parents are made by the writer); and, when the folder exists, any of the `files`
    (path, kind, what) to be written in it that is there already and not ours (`check_outputs`, the
    first file vouching for the others). Files of others beside ours are left alone, so they are no
    reason to refuse.
    """
    folder = Path(folder)
    inputs = list(inputs)
    for path in inputs:
        if same_file(folder, path):
            raise InputError(f"{what} {folder} is also an input; refusing to write into it: choose another folder")
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{what} {folder} is a file; give a folder")
    missing = folder  # the outermost folder the writer would make, or the folder itself
    while not missing.parent.exists() and missing.parent != missing:
        missing = missing.parent
    check_folder_writable(missing, what)
    if folder.is_dir():
        check_outputs(files, inputs, force, written_with_first=True)
    return folder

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
import shutil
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


def write_json(target: str | os.PathLike, data: Any) -> None:
    """Write `data` as indented, strict JSON (no NaN or infinity) to `target` atomically."""
    write_text(target, json.dumps(data, indent=1, allow_nan=False) + "\n")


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


def file_kind(path: str | os.PathLike) -> str | None:
    """What an existing file holds, as a phrase ("a JPEG photo", "a zhang_calib.observations/1 file"),
    or None when it is absent or not a kind we recognise."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            head = handle.read(4096)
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
    if stripped.startswith(b"%YAML") or stripped.startswith(b"<?xml"):
        return "an OpenCV calibration file" if b"camera_matrix" in head else None
    if head.startswith(b"zhang_calib calibration summary"):
        return "a calibration summary"
    return None


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True when two paths name one file (or one would-be file), however they are written."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.normcase(os.path.abspath(a)) == os.path.normcase(os.path.abspath(b))


def check_output(output: str | os.PathLike, kind: str, inputs: Iterable[str | os.PathLike] = (),
                 other_outputs: Iterable[str | os.PathLike] = (), what: str = "the output") -> Path:
    """Refuse an output that would lose data, before any work is done.

    Args:
        output: the path to be written.
        kind: what will be written there, as `file_kind` words it (e.g. "a zhang_calib.calibration/1 file").
        inputs: the files (or folders) the command reads; the output may be none of them, nor inside a
            folder of photos being read as a file of it.
        other_outputs: the command's other outputs; no two may be one file.
        what: the output's role, for messages ("the calibration", "--observations-out").
    Returns:
        The output path.
    Raises:
        InputError: the output is an input, another output, a folder, in a missing or read-only
            folder, or an existing file of another kind.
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
    existing = file_kind(output)
    if existing is not None and existing != kind:
        raise InputError(
            f"{output} holds {existing}; refusing to replace it with {kind}: choose another name or delete it first"
        )
    return output

"""How every command ends, wherever it runs: one set of exit codes and one line on stderr.

`python -m zhang_calib`, `blender --command zhang_calib` and `blender -b --python zhang_calib/batch.py`
all run their work through `run_command`, so a user never sees a Python traceback:

| exit | meaning | what stderr says |
| --- | --- | --- |
| 0 | done | nothing (warnings, if any) |
| 1 | an unexpected failure: a bug, or a broken installation | `error: ...`, with the traceback only under ZHANG_CALIB_DEBUG=1 |
| 2 | a problem with the input or the options (argparse's usage errors too) | `error: ...`, one sentence naming it |
| 130 | cancelled with Ctrl-C | `cancelled` |
| 143 | terminated (SIGTERM) | `terminated` |

Files being written when Ctrl-C or SIGTERM arrives are removed (core/files.py), so nothing is left
half-written.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
from typing import Callable, Iterator

from ..core.errors import CalibrationError

EXIT_OK = 0
EXIT_UNEXPECTED = 1
EXIT_INPUT = 2
EXIT_CANCELLED = 130
EXIT_TERMINATED = 143


class Terminated(BaseException):
    """SIGTERM, raised where the program is, so `finally` blocks (partial files) run."""


def _say(line: str) -> None:
    with contextlib.suppress(Exception):
        print(line, file=sys.stderr, flush=True)


@contextlib.contextmanager
def _signals() -> Iterator[None]:
    """SIGTERM becomes an exception while the command runs (the main thread only; elsewhere, as is)."""
    try:
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    except (ValueError, OSError):  # not the main thread, or no such signal here
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _raise_terminated(signum, frame):
    raise Terminated


def _quiet_interrupts() -> None:
    """A second Ctrl-C while we say goodbye must not print a traceback of its own."""
    with contextlib.suppress(ValueError, OSError):
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_command(work: Callable[[], int | None]) -> int:
    """Run `work` and turn however it ends into an exit code and at most one line on stderr."""
    try:
        with _signals():
            return int(work() or 0)
    except CalibrationError as error:
        _say(f"error: {error}")
        return EXIT_INPUT
    except KeyboardInterrupt:
        _quiet_interrupts()
        _say("cancelled")
        return EXIT_CANCELLED
    except Terminated:
        _quiet_interrupts()
        _say("terminated")
        return EXIT_TERMINATED
    except SystemExit as stop:  # argparse: --help (0) and usage errors (2, already printed)
        code = stop.code
        return code if isinstance(code, int) else (EXIT_OK if code is None else EXIT_INPUT)
    except BrokenPipeError:  # `... | head` closed our stdout: nothing more to say to anyone
        with contextlib.suppress(Exception):
            sys.stdout = open(os.devnull, "w")
        return EXIT_OK
    except MemoryError:
        _say("error: out of memory; the input is too large for this machine (fewer photos, or smaller maps)")
        return EXIT_UNEXPECTED
    except ModuleNotFoundError as error:
        _say(f"error: this Python lacks the module {error.name!r}; install zhang_calib's dependencies "
             "(numpy, scipy, opencv-python-headless), or in Blender install the extension's zip, which bundles them")
        return EXIT_UNEXPECTED
    except Exception as error:  # noqa: BLE001  (the last line of defence: never a traceback)
        if os.environ.get("ZHANG_CALIB_DEBUG"):
            import traceback  # here: only a failure needs it

            traceback.print_exc()
        _say(f"error: unexpected failure ({type(error).__name__}: {error}); this is a bug in zhang_calib: "
             "please report it with the command you ran (ZHANG_CALIB_DEBUG=1 shows the traceback)")
        return EXIT_UNEXPECTED

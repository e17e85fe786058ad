"""The real-Blender tests run only when ZHANG_CALIB_BLENDER names a Blender binary (4.2+).

Without it every test here is reported as skipped, with the reason, in pytest's summary and in the
header; a laptop needs no root for the rest of the suite. .ci/run provisions Debian trixie's Blender
4.3.2 (scripts/provision-trixie-blender) and sets the variable, so CI never skips them.

Every test shares one user folder (BLENDER_USER_RESOURCES, a temporary folder) into which the session
installs the linux_x64 zip with `blender --command extension install-file`, as a user would.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "install"))
from extension_zip import linux_zip  # noqa: E402

BLENDER = os.environ.get("ZHANG_CALIB_BLENDER", "")
SKIP_REASON = ("ZHANG_CALIB_BLENDER is not set: the real-Blender tests (extension install-file, batch "
               ".blend, --command zhang_calib, UI screenshot) were SKIPPED. Set it to a Blender 4.2+ "
               "binary, or run .ci/run as root to provision Debian trixie's")


def pytest_report_header(config):
    return f"real Blender: {BLENDER}" if BLENDER else f"real Blender: {SKIP_REASON}"


def pytest_collection_modifyitems(config, items):
    """Every test here drives a real Blender binary (minutes, not seconds): each is marked slow, so
    `-m "not slow"` leaves them out; without a Blender each is skipped, saying why."""
    here = Path(__file__).parent
    for item in items:
        if here in Path(item.path).parents:
            item.add_marker(pytest.mark.slow)
            if not BLENDER:
                item.add_marker(pytest.mark.skip(reason=SKIP_REASON))


class Blender:
    """A Blender binary and the environment of the session's clean user folder."""

    def __init__(self, binary: str, user_dir: Path):
        self.binary = binary
        self.user_dir = user_dir
        # Build Scene's plate cache (upright copies, clip sequences) goes into the user folder too.
        self.env = dict(os.environ, BLENDER_USER_RESOURCES=str(user_dir), XDG_CACHE_HOME=str(user_dir / "cache"))
        for name in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "ZHANG_CALIB_ZIP"):
            self.env.pop(name, None)

    def run(self, *args: str, timeout: float = 600, cwd: Path | None = None, check: bool = True,
            prefix: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
        proc = subprocess.run([*prefix, self.binary, *args], capture_output=True, text=True, env=self.env,
                              timeout=timeout, cwd=cwd or self.user_dir, stdin=subprocess.DEVNULL)
        if check and proc.returncode != 0:
            pytest.fail(f"blender {' '.join(args)} exited {proc.returncode}:\n"
                        f"{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
        return proc


@pytest.fixture(scope="session")
def blender(tmp_path_factory) -> Blender:
    """The real Blender, with the extension zip installed and enabled in a clean user folder."""
    if not (os.path.isfile(BLENDER) and os.access(BLENDER, os.X_OK)) and not shutil.which(BLENDER):
        pytest.fail(f"ZHANG_CALIB_BLENDER={BLENDER} is not an executable file")
    zip_path = linux_zip(tmp_path_factory.mktemp("dist"))
    app = Blender(BLENDER, tmp_path_factory.mktemp("blender-user"))
    proc = app.run("--command", "extension", "install-file", "--repo", "user_default", "--enable", str(zip_path))
    assert "zhang_calib" in (proc.stdout + proc.stderr), proc.stdout
    return app


"""The linux_x64 extension zip the install tests install, built fresh from the working tree.

A stale dist/ zip would test last week's code, so by default the tests build their own into a
temporary folder with scripts/build-extension (about 1 s when wheels/ is cached, 15 s to download
it otherwise). ZHANG_CALIB_ZIP names an already-built zip instead (.ci/run builds once with
`make build` and passes it on).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SAMPLE_PHOTOS = REPO / "tests/data/opencv-left"
PLATFORM = "linux_x64"


def linux_zip(out_dir: Path) -> Path:
    """Path to a zhang_calib-*-linux_x64.zip: $ZHANG_CALIB_ZIP, or one built into out_dir."""
    given = os.environ.get("ZHANG_CALIB_ZIP")
    if given:
        path = Path(given).resolve()  # the tests run Blender in other folders
        if not path.is_file():
            raise FileNotFoundError(f"ZHANG_CALIB_ZIP={given} is not a file: run `make build` first")
        return path
    result = subprocess.run([sys.executable, str(REPO / "scripts/build-extension"), "--dist", str(out_dir)],
                            capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"scripts/build-extension failed:\n{result.stdout}\n{result.stderr}")
    zips = sorted(out_dir.glob(f"zhang_calib-*-{PLATFORM}.zip"))
    if len(zips) != 1:
        raise RuntimeError(f"expected one {PLATFORM} zip in {out_dir}, found {zips}")
    # The other platforms' zips (350 MB) are of no use to these tests.
    for other in out_dir.glob("zhang_calib-*.zip"):
        if other != zips[0]:
            other.unlink()
    return zips[0]

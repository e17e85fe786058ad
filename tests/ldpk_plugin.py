"""LDPK's own plugin classes, compiled with g++ from the vendored kit, for tests that check 3DE lenses with
3DE's model code (../shared/vendor/ldpk-1.9.2, header only; its SOURCE.md says where it is from).

`ldpk_model(header, cls)` compiles a small driver around `cls` (e.g. tde4_ldp_anamorphic_deg_4_rotate_squeeze_xy)
once per test session and returns a function `evaluate(parameters, points, direction)`: `parameters` are
LDPK's names (the model's own and the built-in tde4_focal_length_cm, tde4_filmback_width_cm, ...), `points`
(N, 2) 3DE unit coordinates, `direction` "undistort" or "distort"; it returns (N, 2) unit coordinates.
Nothing of the kit is copied into the repository: the driver includes the vendored headers.
"""
from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

LDPK = Path(__file__).resolve().parents[1].parent.parent / "shared" / "vendor" / "ldpk-1.9.2"
if not LDPK.is_dir():  # a worktree two levels below /work, or the repository beside ../shared
    LDPK = Path(__file__).resolve().parents[1].parent / "shared" / "vendor" / "ldpk-1.9.2"

_DRIVER = r"""
#include <cstdio>
#include <cstring>
#include <string>
#include <iostream>
#include <ldpk/ldpk_vec2d.h>
#include <ldpk/HEADER>

int main()
	{
	CLASS<ldpk::vec2d, ldpk::mat2d> concrete;
	tde4_ld_plugin& model = concrete;  // the plugin interface 3DE calls: public there, private in the class
	std::string line;
	bool ready = false;
	while(std::getline(std::cin, line))
		{
		if(line.rfind("param\t", 0) == 0)
			{
			size_t tab = line.find('\t', 6);
			std::string name = line.substr(6, tab - 6);
			double value = std::stod(line.substr(tab + 1));
			if(!model.setParameterValue(name.c_str(), value))
				{ std::cerr << "unknown parameter " << name << std::endl; return 2; }
			ready = false;
			continue;
			}
		if(!ready) { model.initializeParameters(); ready = true; }
		double x, y, xo, yo;
		char mode;
		if(std::sscanf(line.c_str(), "%c %lf %lf", &mode, &x, &y) != 3) { continue; }
		if(mode == 'u') { model.undistort(x, y, xo, yo); }
		else { model.distort(x, y, xo, yo); }
		std::printf("%.17g %.17g\n", xo, yo);
		}
	return 0;
	}
"""


def available() -> str | None:
    """None when the kit and g++ are here, else why not (for a skip that says so)."""
    if not (LDPK / "include" / "ldpk").is_dir():
        return f"LDPK is not at {LDPK}"
    if shutil.which("g++") is None:
        return "g++ is not installed"
    return None


def _compiled(source_text: str) -> Path:
    """The driver built from `source_text`, compiled once per machine: kept in the temporary folder under
    a hash of its source and of the kit's headers, renamed into place when whole."""
    headers = sorted((LDPK / "include" / "ldpk").glob("*.h"))
    digest = hashlib.sha256(source_text.encode() + b"".join(h.read_bytes() for h in headers)).hexdigest()[:16]
    program = Path(tempfile.gettempdir()) / f"zhang_calib-ldpk-{digest}"
    if program.is_file():
        return program
    folder = Path(tempfile.mkdtemp(prefix="ldpk-"))
    source = folder / "driver.cpp"
    source.write_text(source_text)
    built = folder / "driver"
    subprocess.run(["g++", "-std=c++11", "-O1", "-w", "-I", str(LDPK / "include"), str(source), "-o", str(built),
                    "-lpthread"], check=True, capture_output=True)
    os.replace(built, program)
    shutil.rmtree(folder, ignore_errors=True)
    return program


@functools.lru_cache(maxsize=None)
def ldpk_model(header: str, cls: str):
    """The evaluator of LDPK's plugin class `cls` from `header` (module docstring)."""
    program = _compiled(_DRIVER.replace("HEADER", header).replace("CLASS", cls))

    def evaluate(parameters: dict[str, float], points: np.ndarray, direction: str) -> np.ndarray:
        mode = {"undistort": "u", "distort": "d"}[direction]
        # repr of a Python float: numpy 2 writes its own scalars as "np.float64(...)", which C++ cannot read.
        lines = [f"param\t{name}\t{float(value)!r}" for name, value in parameters.items()]
        lines += [f"{mode} {x!r} {y!r}" for x, y in np.asarray(points, float).reshape(-1, 2).tolist()]
        done = subprocess.run([str(program)], input="\n".join(lines) + "\n", capture_output=True, text=True,
                              check=True)
        return np.array([[float(v) for v in row.split()] for row in done.stdout.splitlines()]).reshape(-1, 2)

    return evaluate

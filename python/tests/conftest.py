"""Shared fixtures: the command-line tool, to compare the package against."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _find_cli():
    env = os.environ.get("SWARMFLOW_BIN")
    if env:
        # Named explicitly (CI does): it must be there.
        assert pathlib.Path(env).is_file(), f"SWARMFLOW_BIN={env} does not exist"
        return env
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "swarmflow"
        if p.is_file():
            return str(p)
    return None


@pytest.fixture(scope="session")
def cli():
    """Runs the `swarmflow` binary; returns (exit code, stdout, stderr)."""
    path = _find_cli()
    if path is None:
        pytest.skip("no swarmflow binary: build it (cargo build --release) or set SWARMFLOW_BIN")

    def call(*args):
        p = subprocess.run([path, *args], capture_output=True, text=True)
        return p.returncode, p.stdout, p.stderr

    return call

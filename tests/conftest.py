"""Fixtures of the end-to-end tests."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def cli():
    """Path of the `arcade-cli` binary: $ARCADE_CLI, else a debug build of this checkout."""
    exe = os.environ.get("ARCADE_CLI")
    if exe:
        return exe
    subprocess.run(["cargo", "build", "-q", "-p", "arcade-cli"], cwd=ROOT, check=True)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    return str(target / "debug" / "arcade-cli")

"""Shared fixtures: the repository's committed policies and logs, and the `phaserl` CLI that the
tests compare against (PHASERL_BIN, or the one cargo built in target/)."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"


def _cli() -> Path | None:
    if os.environ.get("PHASERL_BIN"):
        return Path(os.environ["PHASERL_BIN"])
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "phaserl"
        if p.exists():
            return p
    found = shutil.which("phaserl")
    return Path(found) if found else None


@pytest.fixture(scope="session")
def cli():
    """Runs the `phaserl` CLI and returns its standard output (the test fails on a non-zero
    exit)."""
    exe = _cli()
    if exe is None:
        pytest.fail("no phaserl binary: build it (cargo build --release) or set PHASERL_BIN")

    def run(*args: str) -> str:
        r = subprocess.run([str(exe), *args], capture_output=True, text=True)
        assert r.returncode == 0, f"phaserl {' '.join(args)} failed: {r.stderr}"
        return r.stdout

    return run


@pytest.fixture(scope="session")
def cli_json(cli):
    """The CLI's JSON lines, parsed."""
    return lambda *args: [json.loads(line) for line in cli(*args).splitlines() if line.strip()]

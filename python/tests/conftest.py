"""Shared fixtures: the repository, the CLI binary (built if missing) and a paper run."""

import os
import pathlib
import signal
import subprocess

import pytest

import eventmimo

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session", autouse=True)
def ctrl_c_raises():
    """Ctrl-C raises KeyboardInterrupt, as in an interactive session, even when the tests run
    as a background job, which inherits SIGINT ignored: there `_thread.interrupt_main` does
    nothing and the Ctrl-C tests would wait on a run of hours."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """The `eventmimo` binary of this checkout (EVENTMIMO_BIN overrides)."""
    path = pathlib.Path(os.environ.get("EVENTMIMO_BIN", ROOT / "target" / "release" / "eventmimo"))
    if "EVENTMIMO_BIN" not in os.environ:
        subprocess.run(["cargo", "build", "--release", "-q"], cwd=ROOT, check=True)
    assert path.exists(), f"no eventmimo binary at {path}"
    return path


@pytest.fixture(scope="session")
def paper8() -> "eventmimo.Results":
    """The paper's experiment at 8 realizations per point."""
    return eventmimo.paper().run(runs=8)

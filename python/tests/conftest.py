"""Shared fixtures: the repository root and the command-line binary whose
outputs the package must equal."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def cli() -> Path:
    """`RENDEZVOUS_BIN`, else target/debug/rendezvous (built if missing)."""
    env = os.environ.get("RENDEZVOUS_BIN")
    if env:
        return Path(env)
    exe = ROOT / "target" / "debug" / "rendezvous"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--quiet", "--bin", "rendezvous"], cwd=ROOT, check=True)
    return exe


def run_cli(cli: Path, *args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([str(cli), *args], cwd=cwd, capture_output=True, text=True)

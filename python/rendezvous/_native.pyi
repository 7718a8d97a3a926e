"""Type stubs of the native module (the Rust half of the package)."""

from typing import Callable, List, Optional, Tuple

VERSION: str
REAL_METRICS: List[str]  # metrics that are real numbers
COUNT_METRICS: List[str]  # the other metrics: counts and flags

def validate(
    path: Optional[str],
    document: Optional[str],
    base: str,
    set: List[Tuple[str, str]],
) -> str: ...
def run(
    path: Optional[str],
    document: Optional[str],
    base: str,
    set: List[Tuple[str, str]],
    runs: Optional[int],
    seed: Optional[int],
    threads: Optional[int],
    trace: int,
    trace_runs: List[Tuple[int, int]],
    out: str,
    force: bool,
    progress: bool,
    command: List[str],
    report: Optional[Callable[[int, int], None]] = None,
) -> bool: ...
def fuse(path: Optional[str], text: Optional[str]) -> str: ...
def schema() -> str: ...

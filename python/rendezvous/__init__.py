"""rendezvous from Python: run, validate and replay experiments.

The simulation is the Rust core behind the ``rendezvous`` command line;
:func:`run` writes what ``rendezvous run`` writes (into a temporary folder
unless ``out=`` is given) and reads it back, so its values equal the
command line's exactly for the same experiment, seed and runs::

    import rendezvous
    r = rendezvous.run("experiments/thesis-3.1.1.json", runs=100, seed=1)
    r.summary["points"][0]["success_rate"]
    r.runs.head()            # pandas DataFrame
    r.summary_table          # one row per point and metric

Bad input raises :class:`InputError` (``.file``, ``.path``, ``.msg``).
"""

from __future__ import annotations

import csv
import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._errors import InputError

try:  # a dependency; should it be missing, tables are dicts of numpy arrays.
    import pandas as _pandas

    # Exact float parsing: pandas ≥ 3.1 always parses exactly (and deprecates
    # the option); before, only the round-trip converter does.
    _pandas_version = tuple(int(x) for x in re.findall(r"\d+", _pandas.__version__)[:2])
    _READ_CSV = {} if _pandas_version >= (3, 1) else {"float_precision": "round_trip"}
except ImportError:  # pragma: no cover - exercised by monkeypatching
    _pandas = None
    _READ_CSV = {}

__all__ = ["InputError", "Result", "fuse", "run", "schema", "validate", "__version__"]

__version__: str = _native.VERSION

Experiment = Union[str, "os.PathLike[str]", Mapping[str, Any]]
Table = Any  # pandas.DataFrame, or Dict[str, numpy.ndarray] without pandas

_ARGUMENTS = "arguments"


def _bad(path: str, msg: str, file: str = _ARGUMENTS) -> InputError:
    return InputError(f"{file}: at `{path}`: {msg}", file, path, msg)


def _json_default(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"{type(v).__name__} is not a JSON value")


def _dumps(v: Any, path: str, file: str) -> str:
    try:
        return json.dumps(v, default=_json_default, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise _bad(path, f"not a JSON value: {e}", file) from None


def _uint(name: str, v: Any, optional: bool = True) -> Optional[int]:
    if v is None and optional:
        return None
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise _bad(name, f"expected a non-negative integer, got {v!r}")
    v = int(v)
    if v < 0 or v >= 2**64:
        raise _bad(name, f"expected a non-negative integer below 2^64, got {v}")
    return v


def _source(experiment: Experiment) -> Tuple[Optional[str], Optional[str], str]:
    """(path, document JSON, base folder of a document's model paths)."""
    if isinstance(experiment, (str, os.PathLike)):
        return os.fspath(experiment), None, os.getcwd()
    if isinstance(experiment, Mapping):
        return None, _dumps(dict(experiment), "experiment", _ARGUMENTS), os.getcwd()
    raise _bad("experiment", f"expected a path or a dict, got {type(experiment).__name__}")


def _patches(set: Optional[Mapping[str, Any]]) -> List[Tuple[str, str]]:
    if set is None:
        return []
    if not isinstance(set, Mapping):
        raise _bad("set", f"expected a dict of dotted path -> value, got {type(set).__name__}")
    out = []
    for path, value in set.items():
        if not isinstance(path, str):
            raise _bad("set", f"expected dotted paths as keys, got {path!r}")
        out.append((path, _dumps(value, path, "set")))
    return out


def _column(cells: List[str]) -> np.ndarray:
    """A CSV column as the narrowest of int64, float64 (empty = NaN), bool, str."""
    if cells and all(c in ("true", "false") for c in cells):
        return np.array([c == "true" for c in cells], dtype=bool)
    if all(re.fullmatch(r"-?\d+", c) for c in cells):
        return np.array([int(c) for c in cells], dtype=np.int64)
    try:
        return np.array([float(c) if c != "" else np.nan for c in cells], dtype=np.float64)
    except ValueError:
        return np.array(cells, dtype=object)


_REAL = frozenset(_native.REAL_METRICS)
_COUNTS = frozenset(_native.COUNT_METRICS)


def _table(path: Path) -> Table:
    """A CSV output file as a DataFrame (floats parsed to round-trip), or as
    a dict of numpy arrays without pandas. Real-valued metrics are float64
    even when every value is an integer, undefined values NaN; counts are
    int64, or nullable Int64 (pandas.NA) when some are undefined."""
    if _pandas is not None:
        df = _pandas.read_csv(path, **_READ_CSV)
        for name in df.columns:
            if name in _REAL:
                df[name] = df[name].astype(np.float64)
            elif name in _COUNTS and df[name].dtype == np.float64:
                # A count with undefined values (read as float64 with NaN):
                # nullable Int64, every defined value exact (< 2^53).
                df[name] = df[name].astype("Int64")
        return df
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out = {}
    for i, name in enumerate(header):
        col = _column([r[i] for r in body])
        out[name] = col.astype(np.float64) if name in _REAL and col.dtype != object else col
    return out


_TRACE = re.compile(r"point(\d+)-run(\d+)(?:-(agents|rounds|tf|messages))?\.csv")


class Result:
    """What :func:`run` produced.

    Attributes:
        summary: summary.json as a dict (points, success rates, quantiles, perf).
        runs: runs.csv (one row per run: the metrics of docs/reference/metrics.md).
        metrics: metrics.csv (runs.csv plus the extended metrics).
        points: the resolved sweep points, one dict of swept path -> value each.
        traces: ``{(point, run): {"events", "agents", "rounds", "tf", "messages": table}}``
            for traced runs.
        summary_table: the summary in tidy form, one row per point and metric
            (see :attr:`Result.summary_table`).
        complete: whether every run finished.
        out: the output folder when ``out=`` was given, else None.
    """

    def __init__(self, folder: Path, complete: bool, out: Optional[Path]) -> None:
        with open(folder / "summary.json") as f:
            self.summary: Dict[str, Any] = json.load(f)
        self.runs: Table = _table(folder / "runs.csv")
        self.metrics: Table = _table(folder / "metrics.csv")
        self.points: List[Dict[str, Any]] = [p["params"] for p in self.summary["points"]]
        self.traces: Dict[Tuple[int, int], Dict[str, Table]] = {}
        traces = folder / "traces"
        if traces.is_dir():
            for p in sorted(traces.iterdir()):
                m = _TRACE.fullmatch(p.name)
                if m:
                    key = (int(m.group(1)), int(m.group(2)))
                    self.traces.setdefault(key, {})[m.group(3) or "events"] = _table(p)
        self.complete = complete
        self.out = out

    @property
    def summary_table(self) -> Table:
        """summary.json in tidy form: one row per point and metric, with the
        point's index and swept values, then ``metric``, ``n`` (runs in which
        it is defined), ``mean``, ``std``, ``min``, ``p05``, ``p50``, ``p95``,
        ``max`` and ``ci95_lo``/``ci95_hi`` (the Wilson interval, for the
        ``success`` row only). A point's ``success`` row comes first (its
        mean is the success rate, n its runs); statistics that are undefined
        — no run, or the metric defined in none — are NaN. The values are
        summary.json's, bit for bit."""
        nan = float("nan")
        stats = ("mean", "std", "min", "p05", "p50", "p95", "max")
        rows: List[Dict[str, Any]] = []
        for i, p in enumerate(self.summary["points"]):
            head = {"point": i, **p["params"]}
            ci = p.get("success_ci95") or [None, None]
            rate = p.get("success_rate")
            rows.append({**head, "metric": "success", "n": p["runs"],
                         "mean": nan if rate is None else rate,
                         **{k: nan for k in stats[1:]},
                         "ci95_lo": nan if ci[0] is None else ci[0],
                         "ci95_hi": nan if ci[1] is None else ci[1]})
            for name, m in p["metrics"].items():
                rows.append({**head, "metric": name, "n": m.get("n", 0),
                             **{k: nan if m.get(k) is None else m[k] for k in stats},
                             "ci95_lo": nan, "ci95_hi": nan})
        if _pandas is not None:
            return _pandas.DataFrame(rows)
        names = list(rows[0]) if rows else []
        return {k: np.array([r.get(k) for r in rows]) for k in names}

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"<rendezvous.Result {s.get('experiment')!r}: {len(self.points)} point(s) "
            f"x {s.get('runs')} run(s), complete={self.complete}>"
        )


def run(
    experiment: Experiment,
    *,
    runs: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    set: Optional[Mapping[str, Any]] = None,
    trace: int = 0,
    trace_runs: Optional[Sequence[Tuple[int, int]]] = None,
    progress: bool = False,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    force: bool = False,
) -> Result:
    """Runs an experiment (as ``rendezvous run``) and returns its results.

    Args:
        experiment: an experiment file's path, or the same document as a
            dict (its relative model paths resolve against the working
            directory).
        runs, seed: override the file's ``runs`` and ``seed``.
        threads: worker threads (default: every core); results do not
            depend on it.
        set: ``{dotted.path: value}`` patches, as ``--set``.
        trace: trace the first K runs of each point.
        trace_runs: exactly traced runs, as ``(point, run)`` pairs.
        progress: show progress: a ``tqdm.auto`` bar (a widget in Jupyter, a
            text bar in a terminal), or the command line's bar on the
            terminal when tqdm is not installed.
        out, force: keep the output folder (``--out``, ``--force``);
            without ``out`` the outputs go to a temporary folder.

    The GIL is released while the runs execute. Ctrl-C stops the batch
    within about a second (a run under way is abandoned) and raises
    KeyboardInterrupt with the runs finished so far attached as its
    ``result`` attribute (a :class:`Result` with ``complete`` False).
    """
    path, document, base = _source(experiment)
    patches = _patches(set)
    pairs: List[Tuple[int, int]] = []
    for k, pr in enumerate(trace_runs or []):
        try:
            p, r = pr
        except (TypeError, ValueError):
            raise _bad(f"trace_runs.{k}", f"expected a (point, run) pair, got {pr!r}") from None
        pairs.append((_uint(f"trace_runs.{k}", p, False), _uint(f"trace_runs.{k}", r, False)))
    command = ["rendezvous.run", repr(experiment if path is None else path)]
    for name, v in (("runs", runs), ("seed", seed), ("threads", threads), ("set", set)):
        if v is not None:
            command.append(f"{name}={v!r}")
    bar = _tqdm_bar() if progress else None
    args = dict(
        path=path,
        document=document,
        base=base,
        set=patches,
        runs=_uint("runs", runs),
        seed=_uint("seed", seed),
        threads=_uint("threads", threads),
        trace=_uint("trace", trace, False),
        trace_runs=pairs,
        force=bool(force),
        progress=bool(progress) and bar is None,
        command=command,
        report=bar.report if bar is not None else None,
    )
    try:
        if out is not None:
            folder = Path(os.fspath(out))
            return _run_into(folder, folder, args)
        with tempfile.TemporaryDirectory(prefix="rendezvous-") as tmp:
            return _run_into(Path(tmp), None, args)
    finally:
        if bar is not None:
            bar.close()


def _run_into(folder: Path, out: Optional[Path], args: Dict[str, Any]) -> Result:
    """Runs into ``folder``; an interruption (Ctrl-C, or an exception from
    the progress report) is re-raised with the runs finished so far as its
    ``result`` when the folder holds them."""
    try:
        complete = _native.run(out=str(folder), **args)
    except BaseException as e:
        if (folder / "summary.json").is_file() and not isinstance(e, InputError):
            try:
                e.result = Result(folder, False, out)  # type: ignore[attr-defined]
            except Exception:  # pragma: no cover - a half-written folder
                pass
        raise
    return Result(folder, complete, out)


class _TqdmBar:
    """A ``tqdm.auto`` bar fed by the native run's ``report(done, total)``."""

    def __init__(self, tqdm: Any) -> None:
        self._tqdm = tqdm
        self._bar: Any = None

    def report(self, done: int, total: int) -> None:
        if self._bar is None:
            self._bar = self._tqdm(total=total, unit="run", smoothing=0.1)
        self._bar.update(done - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _tqdm_bar() -> Optional[_TqdmBar]:
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return _TqdmBar(tqdm)


def validate(experiment: Experiment, set: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """Checks an experiment (and ``set`` patches) without running it;
    returns the resolved document with every default filled in (as
    ``rendezvous validate --print``)."""
    path, document, base = _source(experiment)
    return json.loads(_native.validate(path, document, base, _patches(set)))


def fuse(rounds: Union[str, "os.PathLike[str]", Mapping[str, Any]]) -> Dict[str, Any]:
    """Replays the fusion of recorded ETAs and delays (``rendezvous fuse``)
    from a rounds file's path or the same document as a dict."""
    if isinstance(rounds, (str, os.PathLike)):
        return json.loads(_native.fuse(os.fspath(rounds), None))
    if isinstance(rounds, Mapping):
        return json.loads(_native.fuse(None, _dumps(dict(rounds), "rounds", _ARGUMENTS)))
    raise _bad("rounds", f"expected a path or a dict, got {type(rounds).__name__}")


def schema() -> Dict[str, Any]:
    """The JSON Schema (draft 2020-12) of experiment and model files."""
    return json.loads(_native.schema())

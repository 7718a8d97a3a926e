"""Results from Python equal the command line's, value for value."""

import csv
import json
import math
import threading
import time

import numpy as np
import pandas as pd
import pytest

import rendezvous
from conftest import run_cli


def cli_table(path):
    """A CLI CSV file as {column: [python values]} (floats parsed exactly)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    cols = {}
    for i, name in enumerate(rows[0]):
        cells = [r[i] for r in rows[1:]]
        if all(c in ("true", "false") for c in cells):
            cols[name] = [c == "true" for c in cells]
        else:
            cols[name] = [float(c) if c else math.nan for c in cells]
    return cols


def assert_same(table, cli_cols):
    names = list(table.columns) if isinstance(table, pd.DataFrame) else list(table)
    assert names == list(cli_cols)
    for name, want in cli_cols.items():
        got = list(table[name])
        assert len(got) == len(want), name
        for k, (g, w) in enumerate(zip(got, want)):
            if isinstance(w, float) and math.isnan(w):
                # Undefined: NaN, or pandas.NA in a nullable count column.
                assert g is pd.NA or math.isnan(g), (name, k, g)
            else:
                # Exact: the same bits, not approximately.
                assert g == w, (name, k, g, w)


@pytest.mark.parametrize(
    "experiment,runs",
    [("experiments/thesis-3.1.1.json", 60), ("experiments/thesis-3.3.2-delay-sweep.json", 40)],
)
def test_values_equal_the_cli(root, cli, tmp_path, experiment, runs):
    out = tmp_path / "cli"
    p = run_cli(cli, "run", str(root / experiment), "--runs", str(runs), "--seed", "7",
                "--out", str(out), "--threads", "2")
    assert p.returncode == 0, p.stderr
    r = rendezvous.run(root / experiment, runs=runs, seed=7, threads=1)
    assert isinstance(r.runs, pd.DataFrame)
    assert_same(r.runs, cli_table(out / "runs.csv"))
    assert_same(r.metrics, cli_table(out / "metrics.csv"))
    want = json.loads((out / "summary.json").read_text())
    for k in ("experiment", "seed", "runs", "complete"):
        assert r.summary[k] == want[k]
    assert r.summary["points"] == want["points"]
    assert r.points == [p["params"] for p in want["points"]]
    assert len(r.runs) == runs * len(r.points)
    assert r.complete and r.out is None


def test_without_pandas_tables_are_numpy_arrays(root, cli, tmp_path, monkeypatch):
    out = tmp_path / "cli"
    p = run_cli(cli, "run", str(root / "experiments/thesis-3.1.1.json"), "--runs", "30",
                "--out", str(out))
    assert p.returncode == 0, p.stderr
    monkeypatch.setattr(rendezvous, "_pandas", None)
    r = rendezvous.run(root / "experiments/thesis-3.1.1.json", runs=30)
    assert isinstance(r.runs, dict)
    assert all(isinstance(v, np.ndarray) for v in r.runs.values())
    assert r.runs["success"].dtype == bool
    assert r.runs["arrival_spread"].dtype == np.float64  # real even when all 0
    assert r.runs["events"].dtype == np.int64
    assert_same(r.metrics, cli_table(out / "metrics.csv"))


def test_dict_and_set_equal_the_file_and_cli_set(root, cli, tmp_path, monkeypatch):
    path = root / "experiments/thesis-3.1.1.json"
    out = tmp_path / "cli"
    p = run_cli(cli, "run", str(path), "--runs", "25", "--set", "disturbance.sigma=0.05",
                "--set", "protocol.tf0=22", "--out", str(out))
    assert p.returncode == 0, p.stderr
    patch = {"disturbance.sigma": 0.05, "protocol.tf0": 22}
    by_file = rendezvous.run(path, runs=25, set=patch)
    # A dict's model paths resolve against the working directory.
    monkeypatch.chdir(path.parent)
    doc = json.loads(path.read_text())
    by_dict = rendezvous.run(doc, runs=25, set=patch)
    assert_same(by_file.runs, cli_table(out / "runs.csv"))
    pd.testing.assert_frame_equal(by_file.metrics, by_dict.metrics)
    # The patch changed something: without it the runs differ.
    plain = rendezvous.run(doc, runs=25)
    assert not plain.runs.equals(by_dict.runs)


def test_threads_do_not_change_results(root):
    path = root / "experiments/thesis-3.3.2-delay-sweep.json"
    one = rendezvous.run(path, runs=300, threads=1)
    two = rendezvous.run(path, runs=300, threads=2)
    pd.testing.assert_frame_equal(one.metrics, two.metrics)
    assert one.summary["points"] == two.summary["points"]


def test_the_gil_is_released_while_runs_execute(root):
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.001)

    t = threading.Thread(target=ticker)
    t.start()
    try:
        start = time.monotonic()
        rendezvous.run(root / "experiments/thesis-3.1.2-all-to-all.json", runs=20000, threads=1)
        end = time.monotonic()
    finally:
        stop.set()
        t.join()
    during = [x for x in ticks if start + 0.05 < x < end - 0.05]
    # Holding the GIL in native code would starve the ticker completely.
    assert end - start > 0.3, "run too short to tell"
    assert len(during) > 0.25 * (end - start - 0.1) / 0.0011, (len(during), end - start)


def test_traces_of_traced_runs(root, cli, tmp_path):
    path = root / "experiments/thesis-3.1.1.json"
    r = rendezvous.run(path, runs=4, trace_runs=[(0, 2)], trace=1)
    assert sorted(r.traces) == [(0, 0), (0, 2)]
    assert set(r.traces[(0, 2)]) == {"events", "agents", "rounds", "tf", "messages"}
    out = tmp_path / "cli"
    p = run_cli(cli, "run", str(path), "--runs", "4", "--trace-run", "0:2", "--trace", "1",
                "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert_same(r.traces[(0, 2)]["events"], cli_table(out / "traces/point0-run2.csv"))
    assert_same(r.traces[(0, 2)]["messages"], cli_table(out / "traces/point0-run2-messages.csv"))


def test_out_keeps_the_folder_and_force_replaces_it(root, tmp_path):
    path = root / "experiments/thesis-3.1.1.json"
    out = tmp_path / "kept"
    r = rendezvous.run(path, runs=3, out=out)
    assert r.out == out and (out / "runs.csv").exists()
    with pytest.raises(rendezvous.InputError) as e:
        rendezvous.run(path, runs=3, out=out)
    assert e.value.path == "out"
    # The remedy in Python's words, not the command line's.
    assert "force=True" in e.value.msg and "--force" not in e.value.msg
    rendezvous.run(path, runs=5, out=out, force=True)
    assert len(rendezvous.run(path, runs=5).runs) == 5


def test_validate_fuse_and_schema(root, cli, tmp_path):
    doc = rendezvous.validate(root / "experiments/thesis-3.1.1.json", set={"protocol.tf0": 21})
    assert doc["protocol"]["tf0"] == 21
    assert doc["protocol"]["t_freeze"] == 0.2  # defaults filled in
    p = run_cli(cli, "validate", str(root / "experiments/thesis-3.1.1.json"), "--print",
                "--set", "protocol.tf0=21")
    assert json.loads(p.stdout) == doc
    # The fusion replay (docs/reference/protocol.md, "Fusion").
    replay = {"topology": "central-unit", "rule": "min", "fallback": "previous-final-time",
              "h_max": 1.0, "initial_tf": 20.0,
              "rounds": [{"eta": [19.9982, 14.0863, 20.0015], "delay": [1.7243, 2.3702, 1.4989]},
                         {"eta": [16.0275, 19.9977, 37.8605], "delay": [0.0321, 1.0971, 0.6383]},
                         {"eta": [16.0283, 16.0280, 16.0277], "delay": [0.2711, 0.4884, 1.4527]}]}
    rounds = tmp_path / "rounds.json"
    rounds.write_text(json.dumps(replay))
    p = run_cli(cli, "fuse", str(rounds))
    assert p.returncode == 0, p.stderr
    assert rendezvous.fuse(rounds) == json.loads(p.stdout)
    assert rendezvous.fuse(replay) == json.loads(p.stdout)
    assert [r["tf"][0] for r in rendezvous.fuse(replay)["rounds"]] == [20.0, 16.0275, 16.0275]
    p = run_cli(cli, "schema")
    assert rendezvous.schema() == json.loads(p.stdout)


def test_progress_bar_does_not_change_results(root):
    path = root / "experiments/thesis-3.1.1.json"
    shown = rendezvous.run(path, runs=50, progress=True)
    plain = rendezvous.run(path, runs=50)
    pd.testing.assert_frame_equal(shown.metrics, plain.metrics)


def test_counts_with_undefined_values_are_nullable_integers(root):
    # Without actuator limits `infeasible_updates` is defined in no run, and
    # `messages_late_applied` only under late acceptance: both are counts.
    r = rendezvous.run(root / "experiments/thesis-3.3.2-delay-sweep.json", runs=10, seed=3)
    col = r.metrics["infeasible_updates"]
    assert str(col.dtype) == "Int64" and col.isna().all()
    assert r.metrics["events"].dtype == np.int64
    assert r.metrics["arrival_spread"].dtype == np.float64


def test_summary_table_is_tidy_and_equals_summary_json(root):
    r = rendezvous.run(root / "experiments/thesis-3.3.2-delay-sweep.json", runs=30, seed=5)
    t = r.summary_table
    assert isinstance(t, pd.DataFrame)
    pts = r.summary["points"]
    assert len(t) == sum(1 + len(p["metrics"]) for p in pts)
    for i, p in enumerate(pts):
        rows = t[t["point"] == i]
        first = rows.iloc[0]
        assert first["metric"] == "success"
        assert first["mean"] == p["success_rate"] and first["n"] == p["runs"]
        assert [first["ci95_lo"], first["ci95_hi"]] == p["success_ci95"]
        assert first["network.delay.mu"] == p["params"]["network.delay.mu"]
        for name, m in p["metrics"].items():
            row = rows[rows["metric"] == name].iloc[0]
            for k in ("n", "mean", "std", "min", "p05", "p50", "p95", "max"):
                want = m[k]
                if want is None:
                    assert math.isnan(row[k]), (i, name, k)
                else:
                    assert row[k] == want, (i, name, k, row[k], want)

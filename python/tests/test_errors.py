"""Bad input raises InputError with the command line's file, path and
message, and nothing else; Ctrl-C stops a batch promptly."""

import copy
import json
import signal
import threading
import time

import pytest

import rendezvous
from conftest import run_cli

#: A small valid experiment with every model inline (as tests/it/cli.rs).
BASE = {
    "name": "py-base",
    "seed": 3,
    "runs": 4,
    "dynamics": {"order": 3, "axes": 1},
    "target": {"position": [0], "velocity": [0]},
    "network": {"topology": "all-to-all",
                "delay": {"model": "folded-normal", "mu": 0, "sigma": 0.9}, "h_max": 1.0},
    "disturbance": {"model": "sporadic-multiplicative", "probability": 0.1, "sigma": 0.02},
    "protocol": {"tf0": 20, "control_period": 0.4, "comm_period": 4, "estimator": "history-fit",
                 "fusion": {"rule": "min", "fallback": "last-received"}},
    "agents": [{"position": [10]}, {"position": [15]}, {"position": [20]}],
}

DELETE = object()


def edited(path, value):
    doc = copy.deepcopy(BASE)
    keys = [int(k) if k.isdigit() else k for k in path.split(".")]
    cur = doc
    for k in keys[:-1]:
        cur = cur.setdefault(k, {}) if isinstance(cur, dict) else cur[k]
    if value is DELETE:
        del cur[keys[-1]]
    else:
        cur[keys[-1]] = value
    return doc


#: (edit path, value, the JSON path the error must name). A sample of the
#: command line's table of bad inputs (tests/it/cli.rs).
FILE_CASES = [
    ("protocol.tf0", -1, "protocol.tf0"),
    ("protocol.tf0", "20", "protocol.tf0"),
    ("protocol.tf0", 1e308, "protocol.t_max"),
    ("protocol.control_period", 0, "protocol.control_period"),
    ("protocol.comm_period", 1.2, "protocol.comm_period"),
    ("protocol.comm_period", DELETE, "protocol.comm_period"),
    ("protocol.t_max", 10, "protocol.t_max"),
    ("protocol.t_min", 0, "protocol.t_min"),
    ("protocol.estimator", "oracle", "protocol.estimator"),
    ("protocol.fusion.rule", "mode", "protocol.fusion.rule"),
    ("protocol.tff", 1, "protocol.tff"),
    ("dynamics.order", 5, "dynamics.order"),
    ("dynamics.order", 4, "protocol.estimator"),
    ("dynamics.axes", 0, "dynamics.axes"),
    ("network.h_max", 0, "network.h_max"),
    ("network.topology", "ring", "network.topology"),
    ("network.delay", {"model": "gamma"}, "network.delay.model"),
    ("network.delay", {"model": "uniform", "low": 0.5, "high": 0.1}, "network.delay.high"),
    ("network.delay.sigma", -0.9, "network.delay.sigma"),
    ("network.loss", {"model": "bernoulli", "p": 1.5}, "network.loss.p"),
    ("disturbance.probability", -0.1, "disturbance.probability"),
    ("agents", [], "agents"),
    ("agents.1.position", [15, 2], "agents.1.position"),
    ("agents.2.position.0", None, "agents.2.position.0"),
    ("success.max_spread", -1, "success.max_spread"),
    ("runs", 0, "runs"),
    ("name", "a/b", "name"),
    ("sweep", {"protocol.tf0": []}, "sweep.protocol.tf0"),
    ("sweep", {"network.h_max": [0.5, 7]}, "network.h_max"),
    ("foo", 1, "foo"),
]


@pytest.mark.parametrize("edit,value,path", FILE_CASES)
def test_bad_files_raise_input_error_like_the_cli(cli, tmp_path, edit, value, path):
    doc = edited(edit, value)
    f = tmp_path / "case.json"
    f.write_text(json.dumps(doc))
    out = tmp_path / "out"
    with pytest.raises(rendezvous.InputError) as e:
        rendezvous.run(f, out=out)
    assert e.value.path == path
    assert e.value.file.startswith(str(f))  # "(sweep)" for a swept value
    assert not out.exists()
    # The same message as the command line, word for word.
    p = run_cli(cli, "run", str(f), "--out", str(tmp_path / "cli"))
    assert p.returncode == 2
    assert p.stderr.strip() == f"error: {e.value}"
    # A dict gives the same path.
    with pytest.raises(rendezvous.InputError) as d:
        rendezvous.validate(doc)
    assert d.value.path == path


#: (keyword arguments, the path the error must name, its file).
ARG_CASES = [
    (dict(threads=0), "threads", "arguments"),
    (dict(threads=-1), "threads", "arguments"),
    (dict(threads=5000), "threads", "arguments"),
    (dict(runs=0), "runs", "arguments"),
    (dict(runs=-3), "runs", "arguments"),
    (dict(runs="ten"), "runs", "arguments"),
    (dict(runs=True), "runs", "arguments"),
    (dict(seed=2**64), "seed", "arguments"),
    (dict(trace=100000), "trace", "arguments"),
    (dict(trace_runs=[(5, 0)]), "trace_runs.(5, 0)", "arguments"),
    (dict(trace_runs=[(0, 99)]), "trace_runs.(0, 99)", "arguments"),
    (dict(trace_runs=[3]), "trace_runs.0", "arguments"),
    (dict(set={"protocl.tf0": 3}), "protocl", "set"),
    (dict(set={"agents.9.position": [1]}), "agents.9", "set"),
    (dict(set={"protocol.tf0": -3}), "protocol.tf0", "set"),
    (dict(set={"protocol.tf0": float("nan")}), "protocol.tf0", "set"),
    (dict(set={"protocol.tf0": object()}), "protocol.tf0", "set"),
    (dict(set={"sweep.x": 1}), "sweep.x", "set"),
    (dict(set=[("protocol.tf0", 3)]), "set", "arguments"),
]


@pytest.mark.parametrize("kwargs,path,file", ARG_CASES)
def test_bad_arguments_raise_input_error(tmp_path, kwargs, path, file):
    with pytest.raises(rendezvous.InputError) as e:
        rendezvous.run(BASE, out=tmp_path / "out", **kwargs)
    assert (e.value.path, e.value.file) == (path, file), str(e.value)
    assert not (tmp_path / "out").exists()


def test_other_inputs_raise_input_error(tmp_path):
    cases = [
        lambda: rendezvous.run(tmp_path / "missing.json"),
        lambda: rendezvous.run(42),
        lambda: rendezvous.validate(edited("dynamics", "no/such/model.json")),
        lambda: rendezvous.fuse({"topology": "central-unit", "h_max": 1, "initial_tf": 20,
                                 "rounds": [{"eta": [1, 2], "delay": [0.1]}]}),
        lambda: rendezvous.fuse(tmp_path / "missing.json"),
    ]
    (tmp_path / "bad.json").write_text('{"name": "x", ')
    cases.append(lambda: rendezvous.run(tmp_path / "bad.json"))
    for k, c in enumerate(cases):
        with pytest.raises(rendezvous.InputError):
            c()


def test_ctrl_c_stops_a_long_run_within_two_seconds(root):
    # A shell starting pytest in the background (`cmd &`) hands it SIGINT
    # ignored, and Python then installs no KeyboardInterrupt handler: put
    # the interactive default in place, as a user's terminal session has it.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    main = threading.main_thread().ident
    sent = []

    def interrupt():
        sent.append(time.monotonic())
        signal.pthread_kill(main, signal.SIGINT)

    timer = threading.Timer(1.0, interrupt)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            # Minutes of work on one thread if not interrupted.
            rendezvous.run(root / "experiments/thesis-3.1.2-all-to-all.json",
                           runs=5_000_000, threads=1)
        back = time.monotonic()
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert sent, "the interrupt was never sent"
    assert back - sent[0] < 2.0, back - sent[0]
    # The runs finished before the interrupt come with it.
    r = info.value.result
    assert r.complete is False and r.summary["complete"] is False
    assert 0 < len(r.runs) < 5_000_000
    assert len(r.runs) == r.summary["points"][0]["runs"]
    assert list(r.runs["run"]) == list(range(len(r.runs)))


class _Recorder:
    def __init__(self, stop_at=None):
        self.calls, self.closed, self.stop_at = [], False, stop_at

    def report(self, done, total):
        self.calls.append((done, total))
        if self.stop_at is not None and done >= self.stop_at:
            raise RuntimeError("stop here")

    def close(self):
        self.closed = True


def test_progress_reports_reach_the_total(root, monkeypatch):
    bar = _Recorder()
    monkeypatch.setattr(rendezvous, "_tqdm_bar", lambda: bar)
    r = rendezvous.run(root / "experiments/thesis-3.3.2-delay-sweep.json", runs=300,
                       threads=1, progress=True)
    assert r.complete and bar.closed
    total = 300 * len(r.points)
    assert bar.calls[-1] == (total, total)
    done = [d for d, _ in bar.calls]
    assert done == sorted(done) and len(set(done)) == len(done)


def test_an_exception_in_the_progress_report_stops_the_batch(root, monkeypatch):
    bar = _Recorder(stop_at=1)
    monkeypatch.setattr(rendezvous, "_tqdm_bar", lambda: bar)
    with pytest.raises(RuntimeError, match="stop here") as info:
        rendezvous.run(root / "experiments/thesis-3.1.2-all-to-all.json",
                       runs=5_000_000, threads=1, progress=True)
    assert bar.closed
    assert info.value.result.complete is False

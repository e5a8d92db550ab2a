"""The Dask backend's local cluster: where the warm-up lands, what it listens on, the first
task run while the cluster starts.

(The study's results on every backend, byte for byte, are checked in ``test_study.py``.)
"""

from __future__ import annotations

import json
import operator
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from hystctl.engine.backends import Dask, Serial, TaskFailed


def test_a_local_cluster_warms_the_tasks_copy_and_keeps_off_port_8787():
    """The warm-up runs on each worker's copy of the shared data, the one its tasks get (it
    marks the dict; every task reads the mark), the results come back as the serial backend
    gives them, and a second cluster on the machine (port 8787 taken) starts without a
    warning, serving its HTTP routes on the loopback only."""
    shared = {"plant": [1.0, 2.0]}
    warm = operator.methodcaller("setdefault", "warmed", "on the worker's copy")
    tasks = ["warmed", "plant", "warmed"]
    taken = socket.socket()
    try:
        try:
            taken.bind(("127.0.0.1", 8787))
            taken.listen()
        except OSError:  # another cluster of this machine holds it: taken all the same
            pass
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            with Dask("local:1", timeout=60) as dask:
                got = dict(dask.run(operator.getitem, shared, tasks, warm=warm))
                http = dask.cluster.scheduler.http_server.address
    finally:
        taken.close()
    assert not any(isinstance(r, TaskFailed) for r in got.values()), got
    assert "warmed" not in shared  # warmed there, not here
    assert got == dict(Serial().run(operator.getitem, dict(shared), tasks, warm=warm))
    assert got[0] == got[2] == "on the worker's copy" and got[1] == [1.0, 2.0]
    assert not [w for w in seen if "already in use" in str(w.message)]
    assert http == "127.0.0.1"



def _fatal_first(shared, task):
    """``(shared[task], pid)`` after 10 ms (a batch's time: the head start takes a few of them
    while the cluster starts, never all); the task ``"fatal"`` kills its own process (a plant
    that takes its worker down)."""
    if task == "fatal":
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.01)
    return shared[task], os.getpid()


_HEAD_START = """
import json, os, sys
sys.path.insert(0, sys.argv[1])
from test_backends import _fatal_first
from hystctl.engine.backends import Dask, TaskFailed
with Dask("local:1", timeout=60) as dask:
    got = dict(dask.run(_fatal_first, {"a": 1, "b": 2}, sys.argv[2].split(",")))
    workers = sorted(dask.client.run(os.getpid).values())
print(json.dumps({"got": {k: v.reason if isinstance(v, TaskFailed) else v
                          for k, v in got.items()}, "workers": workers, "me": os.getpid()}))
"""

#: tasks of the head-start tests: 200 x 10 ms, far more than a cluster's start takes
_TASKS = 200


@pytest.mark.parametrize("first", ["a", "fatal"])
def test_the_first_tasks_run_while_the_local_cluster_starts(first):
    """In a process that may fork (a fresh one: no other thread), the first tasks run in a
    process of its own, forked while the cluster starts, on the shared data as this process
    has it, until the cluster is ready; the cluster runs the others. When that process dies,
    its task fails with the reason and the others complete on the cluster."""
    names = [first] + ["b", "a"] * ((_TASKS - 1) // 2)
    out = subprocess.run([sys.executable, "-c", _HEAD_START, str(Path(__file__).parent),
                          ",".join(names)], capture_output=True, text=True, timeout=120,
                         check=False)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.splitlines()[-1])
    got, workers = res["got"], res["workers"]
    assert sorted(got, key=int) == [str(k) for k in range(len(names))]  # each one, once
    for k, name in enumerate(names[1:], 1):
        assert got[str(k)][0] == {"a": 1, "b": 2}[name]
    pids = [v[1] if isinstance(v, list) else None for _, v in sorted(got.items(),
                                                                     key=lambda kv: int(kv[0]))]
    if first == "a":
        head = pids[0]
        assert got["0"][0] == 1 and head not in [*workers, res["me"]]
        # the head start's tasks are the first ones, the cluster's the rest
        taken = pids.index(next(p for p in pids if p != head))
        assert taken >= 2, taken  # a cluster's start takes longer than two tasks
        assert set(pids[taken:]) <= set(workers), pids
    else:
        assert got["0"] == ("the process that ran it while the Dask cluster started died "
                            "unexpectedly (exit code SIGKILL(-9))")
        assert set(pids[1:]) <= set(workers)  # it took no other task

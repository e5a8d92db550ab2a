"""The CLI runs BLAS on one thread unless the user chose a number (docs/reproducibility.md)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from hystctl.cli import THREAD_VARS

PROBE = (
    "import json, os, numpy\n"
    "from threadpoolctl import threadpool_info\n"
    "before = [i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas']\n"
    "from hystctl.cli import one_blas_thread\n"
    "one_blas_thread()\n"
    "after = [i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas']\n"
    "from hystctl.cli import THREAD_VARS\n"
    "print(json.dumps({'before': before, 'after': after,\n"
    "                  'env': {v: os.environ.get(v) for v in THREAD_VARS}}))\n"
)


def _probe(**env_vars) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    env.update(env_vars)
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                          text=True, timeout=120, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_one_blas_thread_here_and_for_the_workers():
    # a BLAS already loaded with its default thread count (numpy imported first) is limited,
    # and the variables the worker processes inherit say 1
    got = _probe()
    assert got["before"] and got["after"] == [1] * len(got["after"])
    assert got["env"] == {v: "1" for v in THREAD_VARS}


def test_a_thread_count_the_user_chose_is_kept():
    got = _probe(OPENBLAS_NUM_THREADS="2")
    assert got["env"]["OPENBLAS_NUM_THREADS"] == "2"
    assert got["after"] == got["before"]  # numpy loaded it with the user's number
    assert got["env"]["OMP_NUM_THREADS"] == "1"

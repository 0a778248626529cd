"""Ctrl-C during an OMPL solve ends it through its termination condition (``planners.interrupt``):
PRM and PRMstar with ``--optimize`` aborted the process (SIGABRT, hostile report C2) when the
``KeyboardInterrupt`` unwound their C++ solve past its solution-checking thread."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import ompl.base as ob
import pytest

from planners.interrupt import stop_on_interrupt

ROOT = Path(__file__).resolve().parents[1]


def test_sigint_in_the_block_terminates_the_condition_and_raises_after_it():
    ptc = ob.timedPlannerTerminationCondition(60.0)
    reached_the_end = False
    with pytest.raises(KeyboardInterrupt):
        with stop_on_interrupt(ptc):
            assert not ptc()
            os.kill(os.getpid(), signal.SIGINT)
            sum(range(1000))  # Python runs the handler here: no exception inside the block
            assert ptc()
            reached_the_end = True
    assert reached_the_end
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    with stop_on_interrupt(ob.timedPlannerTerminationCondition(60.0)):
        pass  # no signal: nothing raised


def test_an_ignored_sigint_stays_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ptc = ob.timedPlannerTerminationCondition(60.0)
        with stop_on_interrupt(ptc):
            os.kill(os.getpid(), signal.SIGINT)
            sum(range(1000))
        assert not ptc()
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["PRM", "PRMstar"])
def test_ctrl_c_during_prm_optimize_is_one_line_and_status_130(tmp_path, planner):
    (tmp_path / "start").write_text(f"{-math.pi!r} 0 0 0 0 0\n")
    (tmp_path / "goal").write_text(f"{math.pi!r} 0 0 0 0 0\n")
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "scripts" / "plan.py"), "--scene", "benchmark", "--start", "start", "--goal",
         "goal", "--planner", planner, "--optimize", "--time", "120", "--out", "p.csv"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)}, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = b""
    while not re.findall(rb"([1-9]\d*|0\.[5-9])[.\d]*/120\.0 s", seen):  # half a second into the roadmap
        chunk = os.read(proc.stderr.fileno(), 4096)
        if not chunk:  # plan.py ended before it showed progress
            break
        seen += chunk
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    err = (seen + err).decode()
    assert proc.returncode == 130, err[-400:]
    assert "terminate called" not in err and "Traceback" not in err
    lines = [line for line in err.replace("\r", "\n").splitlines() if line.strip()]
    assert lines[-1] == "plan.py: interrupted; nothing written to p.csv"
    assert not (tmp_path / "p.csv").exists()

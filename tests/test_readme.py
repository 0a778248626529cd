"""Every code block of README.md runs as written, in order, in one scratch folder (issue 14).

The scratch folder looks like a checkout to the commands: ``scripts``, ``Makefile``, ``pyproject.toml``
and ``constraints.txt`` link to this repository, ``.venv/bin/python`` runs the interpreter of the
tests and ``.venv/bin/cellplan`` its ``-m cellplan``, so ``make demo`` and ``.venv/bin/cellplan ...``
run unchanged while everything they write stays in the scratch folder. Python blocks share one namespace (a later block uses what an earlier
one defined), bash blocks run line by line (continuations joined) with ``bash -e``, the TOML block is
loaded as the scene file it describes (with the airbox ``.RAW`` file as its ``environment.raw``).
Untagged blocks are program output, not code.

The commands that train, benchmark or compare run at the smallest sizes that still exercise them
(``QUICK_SIZES``: the README's own flags, smaller, and a few evaluation flags added), unless
``CELLPLAN_README_QUICK=0`` asks for every block exactly as written (about four times as long). Every
rewrite must match the README exactly once, so a changed command fails here rather than running at
full size unnoticed.

Lines not run, each for its reason: ``make test`` (it is this suite), ``--gui`` without a display
(and ``xvfb-run`` where it is not installed). A viewer that serves until Ctrl-C is started, must print
its URL, and is then stopped with SIGINT, as a user would.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


#: (as the README writes it, as the quick run runs it): the smallest sizes that still test each command.
QUICK_SIZES = [
    # 10 runs of 5 planners -> 2 runs: the log, database, JSON and plot are written the same way
    ("--runs 10 --time 5 --out out/bench/thesis", "--runs 2 --time 5 --out out/bench/thesis"),
    # SAC + HER: past learning_starts, two evaluations (best_model.zip, evaluations.csv), 2 episodes each
    ("--steps 4000 --eval-every 1000 --out models/reach",
     "--steps 300 --eval-every 150 --eval-episodes 2 --out models/reach"),
    ("--model models/reach --episodes 100", "--model models/reach --episodes 5"),
    # one held-out problem instead of three, every method still run on it
    ("--policy models/reach/best_model.zip --problems 3 --time 2", "--policy models/reach/best_model.zip --problems 1 --time 2"),
    ("--family shelf --problems 3 --seed 1 --json out/rollout_control.json",
     "--family shelf --problems 1 --seed 1 --json out/rollout_control.json"),
    ("--problems 2 --seed 1 --time 1 --json out/compare_shelf.json", "--problems 1 --seed 1 --time 1 --json out/compare_shelf.json"),
    ("--problems 2 --seed 1 --time 1 --json out/compare_reachin.json",
     "--problems 1 --seed 1 --time 1 --json out/compare_reachin.json"),
    # PPO: one rollout of 256 steps and one update; the final evaluation on 2 episodes
    ("--family shelf --steps 2048 --out models/policy", "--family shelf --steps 256 --eval-episodes 2 --out models/policy"),
    # reach from anywhere: one PPO rollout (256 batched envs x 32 steps) and its update; 3 evaluation episodes
    ("--steps 3000000 --max-minutes 29 --eval-every 200000 --out models/anywhere",
     "--steps 512 --max-minutes 29 --eval-every 200000 --eval-episodes 2 --out models/anywhere"),
    ("--model models/anywhere --episodes 100", "--model models/anywhere --episodes 3"),
    # the SB3 example: one rollout (n_steps=512) and one update instead of four
    ("model.learn(total_timesteps=2_048)", "model.learn(total_timesteps=512)"),
    # the planning profile, the whole-call table and plan_many: a few calls each, every column written
    ("profile-plan --runs 20", "profile-plan --runs 3"),
    ("--runs 10 --checker fast --no-ompl --out out/bench/whole", "--runs 3 --checker fast --no-ompl --out out/bench/whole"),
    ("bench-plan-many --queries 40", "bench-plan-many --queries 8"),
    ("stress-retime --count 20", "stress-retime --count 4"),
    # the Panda's published problems: one per family, the kernel timed on fewer configurations
    ("--checker fast --param range=1.0 --limit 2 --out out/mbm_fast.json",
     "--checker fast --param range=1.0 --limit 1 --kernel-configs 2000 --out out/mbm_fast.json"),
    ("--mbm-limit 2 --configs 200 --boundary 2", "--mbm-limit 1 --configs 50 --boundary 1"),
    ("compare-models --mbm published --limit 2 --configs 100", "compare-models --mbm published --limit 1 --configs 20"),
]


def quick(text: str) -> str:
    """``text`` with the quick sizes, unless CELLPLAN_README_QUICK=0."""
    if os.environ.get("CELLPLAN_README_QUICK", "1") == "0":
        return text
    for written, run in QUICK_SIZES:
        text = text.replace(written, run)
    return text


def blocks() -> list[tuple[int, str, str]]:
    """(line number, language, text) of every fenced block of the README, in order."""
    text = README.read_text()
    return [(text[:m.start()].count("\n") + 1, m.group(1), m.group(2)) for m in BLOCK.finditer(text)]


def commands(text: str) -> list[str]:
    """The commands of a bash block: continuation lines joined, comment-only and blank lines dropped."""
    out, current = [], ""
    for line in text.splitlines():
        if line.rstrip().endswith("\\"):
            current += line.rstrip()[:-1] + " "
            continue
        current += line
        if current.strip() and not current.strip().startswith("#"):
            out.append(current.strip())
        current = ""
    return out


def skip_reason(command: str) -> str | None:
    if re.match(r"make\s+test\b", command):
        return "make test is the test suite itself"
    if command.startswith("xvfb-run") and shutil.which("xvfb-run") is None:
        return "xvfb-run is not installed"
    if "--gui" in command and not command.startswith("xvfb-run") and not os.environ.get("DISPLAY"):
        return "no display"
    return None


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("readme")
    for name in ("scripts", "Makefile", "pyproject.toml", "constraints.txt"):
        (folder / name).symlink_to(ROOT / name)
    venv_bin = folder / ".venv" / "bin"
    venv_bin.mkdir(parents=True)
    python = venv_bin / "python"
    python.write_text(f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
    python.chmod(0o755)
    command = venv_bin / "cellplan"  # the console script, run by the tests' interpreter
    command.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m cellplan "$@"\n')
    command.chmod(0o755)
    (folder / ".venv" / ".installed").touch()  # make's stamp: the environment is this one
    return folder


def env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}


def run_command(command: str, cwd: Path) -> None:
    if ("scripts/view.py" in command or "cellplan view" in command) and "--record" not in command:
        serve_then_stop(command, cwd)
        return
    out = subprocess.run(["bash", "-e", "-c", command], cwd=cwd, env=env(), capture_output=True, text=True,
                         timeout=900)
    assert out.returncode == 0, f"{command}\nstdout: {out.stdout[-2000:]}\nstderr: {out.stderr[-4000:]}"


def serve_then_stop(command: str, cwd: Path) -> None:
    """Start a viewer that serves until Ctrl-C, wait for its URL, stop it with SIGINT."""
    proc = subprocess.Popen(["bash", "-c", "exec " + command], cwd=cwd, env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line, f"{command}: {line!r} {proc.stderr.read() if proc.poll() else ''}"
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, f"{command}: {err[-2000:]}"


def load_toml_block(text: str, cwd: Path) -> None:
    import scenes
    from envs import World

    (cwd / "my_cell.toml").write_text(text)
    shutil.copy(ROOT / "scenes" / "data" / "airbox.raw", cwd / "environment.raw")
    cell = scenes.load(str(cwd / "my_cell.toml"))
    assert [o.name for o in cell.objects] == ["floor", "pillar", "blender_export"]
    with World("irb140", cell) as world:
        assert world.is_valid([0.0] * 6)


@pytest.mark.slow
def test_every_code_block_of_the_readme_runs_as_written(scratch, monkeypatch):
    found = blocks()
    assert {lang for _, lang, _ in found} <= {"bash", "python", "toml", ""}, "a block of an unknown kind"
    monkeypatch.chdir(scratch)
    namespace: dict = {"__name__": "__readme__"}
    skipped = []
    for line, lang, text in found:
        started = time.perf_counter()
        if lang == "python":
            try:
                exec(compile(quick(text), f"README.md, block at line {line}", "exec"), namespace)
            except Exception as exc:  # say which block, then fail
                raise AssertionError(f"README.md, python block at line {line}: {type(exc).__name__}: {exc}") from exc
        elif lang == "toml":
            load_toml_block(text, scratch)
        elif lang == "bash":
            for command in commands(text):
                reason = skip_reason(command)
                if reason is not None:
                    skipped.append((line, command, reason))
                    continue
                command_started = time.perf_counter()
                run_command(quick(command), scratch)
                print(f"  {time.perf_counter() - command_started:6.1f} s  {command[:100]}")
        print(f"README.md block at line {line} ({lang or 'output'}): {time.perf_counter() - started:.1f} s")
    world = namespace.get("world")
    if world is not None:
        world.close()
    # What the blocks promise, checked on what they wrote.
    for name in ("out/validPath.csv", "out/trajectory.csv", "validPath.csv", "p.csv", "trajectory.csv",
                 "out/bench/thesis/cellplan.json", "models/shelf/sampler.pt", "models/policy/model.zip",
                 "out/compare_shelf.json", "out/compare_reachin.json", "run.viser", "run.html",
                 "models/small/library.npz", "out/small_retrieval.json", "out/check_cost.json", "out/check_cost.png"):
        assert (scratch / name).is_file(), name
    assert [c.split()[:2] for _, c, _ in skipped if c.startswith("make")] == [["make", "test"]]
    # the training and its evaluation ran at the sizes asked for (quick or as written)
    as_written = os.environ.get("CELLPLAN_README_QUICK", "1") == "0"
    rows = (scratch / "models/reach/evaluations.csv").read_text().splitlines()[1:]
    assert [r.split(",")[0] for r in rows] == (["1000", "2000", "3000", "4000"] if as_written else ["150", "300"])
    report = json.loads((scratch / "out/reach_eval.json").read_text())
    assert report["episodes"] == (100 if as_written else 5) and 0.0 <= report["success"] <= 1.0


def test_every_quick_size_rewrites_one_readme_command(monkeypatch):
    monkeypatch.setenv("CELLPLAN_README_QUICK", "1")
    text = README.read_text()
    for written, run in QUICK_SIZES:
        assert text.count(written) == 1, f"QUICK_SIZES: {written!r} is not in README.md exactly once"
        assert run != written
    assert quick("--runs 10 --time 5 --out out/bench/thesis") == "--runs 2 --time 5 --out out/bench/thesis"


def test_the_readme_blocks_are_found_and_split():
    found = blocks()
    assert sum(1 for _, lang, _ in found if lang == "python") >= 6
    assert commands("a \\\n  b\n# c\n\nd  # e\n") == ["a    b", "d  # e"]
    assert skip_reason("make test   # the suite") is not None and skip_reason("make demo") is None

"""What a hostile user found in the command lines (issue 23, ../shared/reports/hostile-2026-12-17.md):
unwritable outputs refused before the work (C5), one Ctrl-C and SIGTERM ending everywhere (C16, F1,
F1b), strict JSON (F2), a problem set with nothing valid (S10), a viewer address that cannot be
listened on (C13), unbounded sizes (C14)."""

from __future__ import annotations

import json
import math
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"


def _env(**extra) -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", **extra}


def cellplan(*args, cwd, timeout: float = 300, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cellplan", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env=_env(**env))


def one_sentence(r: subprocess.CompletedProcess, *words: str) -> None:
    """Status 1 and one line of error on stderr (progress bars aside) holding ``words``, no traceback."""
    lines = [x for x in r.stderr.replace("\r", "\n").splitlines() if x.strip() and "|" not in x]
    assert r.returncode == 1, r.stderr[-2000:]
    assert "Traceback" not in r.stderr and len(lines) == 1, r.stderr[-2000:]
    assert all(w in lines[0] for w in words), lines[0]


@pytest.fixture(scope="module")
def unwritable(tmp_path_factory) -> Path:
    """A folder in which no file can be made, for root too (sysfs is read-only to everyone)."""
    if os.geteuid() == 0:
        return Path("/sys")
    folder = tmp_path_factory.mktemp("ro")
    folder.chmod(0o555)
    return folder


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """start/goal files, a short path and its retimed trajectory, all valid."""
    from envs import Robot
    from planners.io import write_path_csv
    from planners.retiming import retime_path

    folder = tmp_path_factory.mktemp("files")
    (folder / "start").write_text(f"{-math.pi / 2!r} 0 0 0 0 0\n")
    (folder / "goal").write_text(f"{math.pi / 2!r} 0 0 0 0 0\n")
    states = [[-0.6 + 1.2 * k / 5, 0.2 * math.sin(k), 0.0, 0.2, 0.5, 0.0] for k in range(6)]
    write_path_csv(folder / "path.csv", states)
    retime_path(Robot.load("irb140"), np.array(states)).samples.save_csv(folder / "trajectory.csv")
    return folder


# ---------------------------------------------------------------------- C5: unwritable outputs
UNWRITABLE_CASES = {
    "plan": lambda f, ro: ["plan", "--scene", "table", "--start", f / "start", "--goal", f / "goal", "--out", ro / "x.csv"],
    "retime": lambda f, ro: ["retime", f / "path.csv", "--out", ro / "o.csv"],
    "retime-plots": lambda f, ro: ["retime", f / "path.csv", "--out", "o.csv", "--plots", ro / "p"],
    "export": lambda f, ro: ["export", f / "trajectory.csv", "--rapid", "ok.mod", "--ros", ro / "x.yaml"],
    "compare": lambda f, ro: ["compare", "--family", "table", "--problems", "1", "--time", "1", "--json", ro / "c.json"],
    "make-problems": lambda f, ro: ["make-problems", "--family", "box", "--problems", "1", "--seed", "0", "--out", ro / "xx"],
    "train-retrieval": lambda f, ro: ["train-retrieval", "--problem-set", f, "--problems", "1", "--out", ro / "r"],
    "demo": lambda f, ro: ["demo", "--out", ro / "d"],
    "benchmark": lambda f, ro: ["benchmark", "--scene", "table", "--start", f / "start", "--goal", f / "goal",
                                "--runs", "1", "--out", ro / "b"],
    "train-policy": lambda f, ro: ["train-policy", "--algo", "ppo", "--steps", "64", "--out", ro / "tp"],
}


@pytest.mark.parametrize("case", sorted(UNWRITABLE_CASES))
def test_an_unwritable_output_is_one_sentence_before_the_work(case, files, unwritable, tmp_path):
    started = time.perf_counter()
    r = cellplan(*UNWRITABLE_CASES[case](files, unwritable), cwd=tmp_path)
    one_sentence(r, "cannot write in the folder")
    assert os.listdir(tmp_path) == []  # nothing written (export's ok.mod included)
    assert time.perf_counter() - started < 120  # refused up front, not after the work


# ---------------------------------------------------------------------- signals
def start(args: list, cwd, **env) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cellplan", *map(str, args)], cwd=cwd, env=_env(**env),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def signal_when(proc: subprocess.Popen, marker: str, signum: int) -> tuple[int, str]:
    """Send ``signum`` once ``marker`` appears on the command's stdout or stderr; (status, stderr)."""
    seen, err = b"", b""
    streams = {proc.stdout.fileno(): "out", proc.stderr.fileno(): "err"}
    while marker.encode() not in seen:
        ready, _, _ = select.select(list(streams), [], [], 300)
        chunk = os.read(ready[0], 65536) if ready else b""
        if not chunk:
            break
        seen += chunk
        if streams[ready[0]] == "err":
            err += chunk
    proc.send_signal(signum)
    _, rest = proc.communicate(timeout=300)
    return proc.returncode, (err + rest).decode(errors="replace")


def last_lines(text: str) -> list[str]:
    return [x for x in text.replace("\r", "\n").splitlines() if x.strip()]


def test_ctrl_c_in_the_demo_is_one_line_and_status_130(tmp_path):
    proc = start(["demo", "--out", tmp_path / "d", "--samples", "20000"], cwd=tmp_path)
    status, err = signal_when(proc, "scene ", signal.SIGINT)
    assert status == 130, err[-2000:]
    assert "Traceback" not in err and last_lines(err)[-1] == "cellplan demo: interrupted; nothing more written"


def test_ctrl_c_in_make_problems_is_status_130_not_1(tmp_path):
    proc = start(["make-problems", "--family", "bookshelf_small", "--problems", "2000", "--seed", "0", "--out",
                  tmp_path / "p"], cwd=tmp_path)
    status, err = signal_when(proc, "problems", signal.SIGINT)
    assert status == 130, err[-2000:]
    assert "Traceback" not in err and last_lines(err)[-1].startswith("cellplan make-problems: interrupted")


def test_sigterm_while_rendering_leaves_no_temporary_folder_and_no_partial_video(files, tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "video"
    out.mkdir()
    proc = start(["render", files / "trajectory.csv", "--scene", "table", "--out", out / "r.mp4", "--fps", "200"],
                 cwd=tmp_path, TMPDIR=str(tmp))
    status, err = signal_when(proc, "rendering", signal.SIGTERM)
    assert status == 143, err[-2000:]
    assert "Traceback" not in err and last_lines(err)[-1] == "cellplan render: interrupted; no partial file was left"
    assert os.listdir(out) == [] and os.listdir(tmp) == []


def _children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as fh:
        return [int(x) for x in fh.read().split()]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except FileNotFoundError:
        return False


def test_sigterm_in_make_dataset_stops_its_pool_workers(tmp_path):
    proc = start(["make-dataset", "--family", "shelf", "--problems", "400", "--seed", "0", "--workers", "2",
                  "--out", tmp_path / "ds"], cwd=tmp_path)
    seen = b""
    while b"it/s" not in seen and b"s/it" not in seen and b"%|" not in seen:
        ready, _, _ = select.select([proc.stderr.fileno()], [], [], 300)
        chunk = os.read(proc.stderr.fileno(), 65536) if ready else b""
        if not chunk:
            break
        seen += chunk
    deadline = time.monotonic() + 120
    while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:  # the pool starts its workers on demand
        time.sleep(0.2)
    workers = _children(proc.pid)
    assert len(workers) >= 2, seen.decode(errors="replace")[-2000:]
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err.decode(errors="replace")[-2000:]
    deadline = time.monotonic() + 30
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(w) for w in workers)


# ---------------------------------------------------------------------- F2: strict JSON
def test_json_outputs_write_null_for_nan_and_infinity(tmp_path):
    import cellio
    from cellplan.common import write_json

    data = {"a": float("nan"), "b": [1.5, float("inf"), np.float64("nan")], "c": np.array([np.nan, 2.0])}
    for write, name in ((write_json, "x.json"), (cellio.write_json, "y.json")):
        write(str(tmp_path / name), data)

        def refuse(constant):
            raise ValueError(f"bare {constant} in the JSON")

        back = json.loads((tmp_path / name).read_text(), parse_constant=refuse)
        assert back == {"a": None, "b": [1.5, None, None], "c": [None, 2.0]}


def test_bench_retime_refuses_a_nan_gamma(tmp_path):
    one_sentence(cellplan("bench-retime", "--gamma", "nan", "--out", "b.json", cwd=tmp_path), "--gamma")
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------------- S10, C13, C14
def test_make_problems_with_nothing_valid_fails_and_writes_nothing(tmp_path):
    r = cellplan("make-problems", "--family", "box", "--problems", "3", "--seed", "0", "--placement", "5 0 0 0",
                 "--out", tmp_path / "far", cwd=tmp_path)
    one_sentence(r, "none of the 3 box problems", "nothing written")
    assert not (tmp_path / "far").exists()


def test_view_on_an_address_it_cannot_listen_on_says_so_and_does_not_hang(tmp_path):
    for host, words in (("999.1.1.1", "not a host name or address"), ("192.0.2.1", "an address of this machine")):
        one_sentence(cellplan("view", "--scene", "table", "--host", host, "--port", "0", cwd=tmp_path, timeout=60),
                     f"cannot listen on {host}", words)


SIZES = [
    (["plan", "--min-states", "100000000"], "--min-states"),
    (["plan", "--resolution", "100"], "--resolution"),
    (["retime", "--grid", "100000000"], "--grid"),
    (["retime", "--scale", "1e-9"], "--scale"),
    (["retime", "--dt", "1e-9"], "--dt"),
    (["demo", "--thesis", "--grid", "100000000"], "--grid"),
    (["demo", "--samples", "-1"], "--samples"),
]


@pytest.mark.parametrize("args,option", SIZES, ids=[" ".join(a) for a, _ in SIZES])
def test_an_unbounded_size_is_refused_before_anything_is_allocated(args, option, files, tmp_path):
    extra = {"plan": ["--scene", "table", "--start", files / "start", "--goal", files / "goal", "--out", "p.csv"],
             "retime": [files / "path.csv", "--out", "t.csv"], "demo": ["--out", "d"]}[args[0]]
    r = cellplan(args[0], *extra, *args[1:], cwd=tmp_path, timeout=120)
    one_sentence(r, option, "must be between")
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------------- export (S1, S6, C6, F3, F4)
def export(*args, capsys) -> tuple[int, str]:
    from cellplan.cli import run

    status = run("export", [str(a) for a in args])
    return status, capsys.readouterr().err


def refused_export(status: int, err: str, *words: str) -> None:
    lines = [x for x in err.splitlines() if x.strip()]
    assert status == 1 and len(lines) == 1 and "Traceback" not in err, err
    assert all(w in lines[0] for w in words), lines[0]


def edited(files: Path, tmp_path: Path, name: str, edit) -> Path:
    """The trajectory with ``edit(motion) -> motion`` applied, written to ``tmp_path / name``."""
    import trajopt

    out = tmp_path / name
    edit(trajopt.load_csv(files / "trajectory.csv")).save_csv(out)
    return out


def test_export_refuses_to_overwrite_its_input_or_write_two_outputs_to_one_file(files, tmp_path, capsys):
    source = tmp_path / "in.csv"
    source.write_bytes((files / "trajectory.csv").read_bytes())
    refused_export(*export(source, "--rapid", source, capsys=capsys), "--rapid", "is the input trajectory")
    assert source.read_bytes() == (files / "trajectory.csv").read_bytes()
    refused_export(*export(source, "--rapid", tmp_path / "x.mod", "--ros", tmp_path / "x.mod", capsys=capsys),
                   "--rapid and --ros both name")
    assert sorted(os.listdir(tmp_path)) == ["in.csv"]


def test_export_refuses_a_halved_time_column(files, tmp_path, capsys):
    from dataclasses import replace

    fast = edited(files, tmp_path, "f2x.csv", lambda m: replace(m, t=m.t * 0.5))
    status, err = export(fast, "--rapid", tmp_path / "f2x.mod", capsys=capsys)
    refused_export(status, err, "mean velocity", "times its limit")
    assert not (tmp_path / "f2x.mod").exists()


def test_export_refuses_a_jump_in_the_positions(files, tmp_path, capsys):
    from dataclasses import replace

    def jump(m):
        q = m.q.copy()
        q[len(q) // 2:, 1] += 0.5  # 28.6 deg within one 1 ms step
        return replace(m, q=q)

    refused_export(*export(edited(files, tmp_path, "jump.csv", jump), "--ros", tmp_path / "j.yaml", capsys=capsys),
                   "joint 2", "mean velocity")


def test_export_refuses_torque_columns_that_are_not_the_robots_dynamics(files, tmp_path, capsys):
    from dataclasses import replace

    zero = edited(files, tmp_path, "zero.csv", lambda m: replace(m, tau=np.zeros_like(m.tau)))
    refused_export(*export(zero, "--rapid", tmp_path / "z.mod", capsys=capsys), "tau", "the robot's dynamics give")


def test_export_recomputes_the_torques_of_a_file_without_torque_columns(files, tmp_path, capsys):
    from dataclasses import replace

    bare = edited(files, tmp_path, "bare.csv", lambda m: replace(m, tau=None))
    assert "tau1" not in bare.read_text().splitlines()[0]
    weak = tmp_path / "weak.toml"  # the IRB140 with joint 2's torque limit at 5 N m
    text = (ROOT / "envs" / "robot" / "data" / "irb140.toml").read_text()
    assert text.count("max_torque = 350.0") == 1
    weak.write_text(text.replace("max_torque = 350.0", "max_torque = 5.0"))
    refused_export(*export(bare, "--rapid", tmp_path / "w.mod", "--robot", weak, capsys=capsys),
                   "joint 2 needs a torque", "times its limit 5 N m")
    status, err = export(bare, "--rapid", tmp_path / "ok.mod", capsys=capsys)  # the real limits: exported
    assert status == 0 and (tmp_path / "ok.mod").is_file(), err


def test_export_refuses_moves_too_short_for_rapids_T(tmp_path, capsys):
    from envs import Robot
    from planners.retiming import retime_path

    tiny = np.array([[0.0] * 6, [1e-8, 0, 0, 0, 0, 0]])  # over in about 0.06 ms
    retime_path(Robot.load("irb140"), tiny).samples.save_csv(tmp_path / "tiny.csv")
    status, err = export(tmp_path / "tiny.csv", "--rapid", tmp_path / "tiny.mod", capsys=capsys)
    refused_export(status, err, "shorter than the 0.0001 s")
    assert not (tmp_path / "tiny.mod").exists()


def test_export_writes_odd_file_names_into_the_rapid_comment_as_ascii(files, tmp_path, capsys):
    for name in ("tråj.csv", "evil\nENDMODULE\nMODULE Pwn\n.csv"):
        source = tmp_path / name
        source.write_bytes((files / "trajectory.csv").read_bytes())
        status, err = export(source, "--rapid", tmp_path / "u.mod", capsys=capsys)
        assert status == 0, err
        text = (tmp_path / "u.mod").read_bytes().decode("ascii")
        lines = text.splitlines()
        assert [x for x in lines if x.startswith("MODULE")] == ["MODULE CellplanTrajectory"] and lines[-1] == "ENDMODULE"
        assert sum(x.strip() == "ENDMODULE" for x in lines) == 1


def test_ros_joint_names_read_back_as_the_same_strings():
    import yaml

    from trajopt.export import ros_trajectory, ros_trajectory_yaml

    names = ["yes", "1", "joint 1, base # axis", "it's", "null", "[a]"]
    q = np.zeros((2, 6))
    text = ros_trajectory_yaml(ros_trajectory(np.array([0.0, 1.0]), q, q, q, names))
    assert yaml.safe_load(text)["joint_names"] == names


# ---------------------------------------------------------------------- C7, C11, C12, C15, F5, F6
REFUSED_FIRST = [
    (["make-problems", "--family", "box", "--problems", "1", "--seed", "0", "--out", "afile"], "is a file"),
    (["make-problems", "--family", "box", "--problems", "1", "--seed", "0", "--robot", "nosuch", "--out", "p"],
     "nosuch"),
    (["demo", "--planner", "Foo", "--out", "d"], "unknown planner 'Foo'"),
    (["demo", "--time", "0", "--out", "d"], "--time"),
    (["demo", "--out", "afile"], "is a file"),
    (["survey-placements", "--family", "box", "--x", "nan", "--json", "s.json"], "--x"),
    (["survey-placements", "--family", "box", "--label-planner", "Nope", "--json", "s.json"], "--label-planner 'Nope'"),
    (["render-problem-sets", "--size", "0x0", "--out", "pictures"], "--size"),
    (["bench-world", "--out", "adir"], "is a folder"),
    (["evaluate-policy", "--model", "adir", "--episodes", "1", "--seed", "0", "--json", "adir"], "is a folder"),
    (["benchmark", "--scene", "table", "--start", "afile", "--goal", "afile", "--out", "b", "--name", "../../escaped"],
     "--name"),
    (["render", "afile", "--scene", "table", "--out", "nope/a.gif"], "does not exist"),
    (["view", "--scene", "table", "--record", "nope/x.viser"], "does not exist"),
]


@pytest.mark.parametrize("args,words", REFUSED_FIRST, ids=[" ".join(a[:1] + a[-2:]) for a, _ in REFUSED_FIRST])
def test_a_bad_argument_is_one_sentence_before_anything_is_written(args, words, tmp_path):
    (tmp_path / "afile").write_text("not a folder\n")
    (tmp_path / "adir").mkdir()
    one_sentence(cellplan(*args, cwd=tmp_path, timeout=120), words)
    assert sorted(os.listdir(tmp_path)) == ["adir", "afile"] and os.listdir(tmp_path / "adir") == []


@pytest.mark.slow
def test_ctrl_c_in_train_policy_before_its_first_evaluation_saves_the_model_and_exits_130(tmp_path):
    proc = start(["train-policy", "--algo", "ppo", "--steps", "100000", "--eval-every", "50000", "--no-progress",
                  "--out", tmp_path / "tp"], cwd=tmp_path)
    progress = tmp_path / "tp" / "progress.csv"  # SB3 adds a row after each rollout: training is under way
    while proc.poll() is None and not (progress.is_file() and len(progress.read_text().splitlines()) >= 2):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    out, err = (x.decode() for x in proc.communicate(timeout=300))
    assert proc.returncode == 130 and "Traceback" not in err, err[-2000:]
    assert last_lines(out)[-1].startswith("interrupted: trained PPO") and "not evaluated yet" in out
    assert (tmp_path / "tp" / "model.zip").is_file() and not (tmp_path / "tp" / "learning_curve.png").exists()


def test_make_problems_with_a_scene_alone_names_what_is_missing(tmp_path):
    # hostile report M9: --scene X.yaml alone said "family 'X' is not one of ..." (a family guessed from the name)
    (tmp_path / "X.yaml").write_text("name: X\n")
    r = cellplan("make-problems", "--scene", tmp_path / "X.yaml", "--problems", "1", "--seed", "0", "--out", tmp_path / "out",
                 cwd=tmp_path)
    one_sentence(r, "without --family, give --scene, --variation and --queries (missing --variation, --queries)")
    assert not (tmp_path / "out").exists()


def test_train_policy_into_an_earlier_training_folder_is_refused(tmp_path):
    # hostile report C4: a new training beside an old one's best_model.zip left a folder whose model
    # and config disagreed (evaluate-policy then failed with a TypeError)
    (tmp_path / "tpx").mkdir()
    (tmp_path / "tpx" / "best_model.zip").write_bytes(b"old")
    (tmp_path / "tpx" / "config.json").write_text("{}")
    r = cellplan("train-policy", "--algo", "ppo", "--env-id", "cellplan/IRB140ReachFlat-v1", "--steps", "64",
                 "--out", tmp_path / "tpx", cwd=tmp_path)
    one_sentence(r, "holds an earlier training (best_model.zip, config.json)")
    assert sorted(os.listdir(tmp_path / "tpx")) == ["best_model.zip", "config.json"]

"""The ``cellplan`` command (issue 19): one console entry point with a subcommand per job, the scripts
as thin wrappers of it, and one timed-motion type shared by the retimer, the export and the renderers."""

from __future__ import annotations

import ast
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cellplan.cli import COMMANDS, main, run

ROOT = Path(__file__).resolve().parents[1]
CELLPLAN = [sys.executable, "-m", "cellplan"]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def test_cellplan_help_lists_every_command_and_a_bad_name_is_one_sentence(capsys):
    assert main(["--help"]) == 0
    listed = capsys.readouterr().out
    assert all(f"  {name} " in listed for name, _, _ in COMMANDS)
    assert main([]) == 1  # no command: the list, and a non-zero status
    assert run("nosuch", []) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cellplan: error: no command 'nosuch'")


def test_every_command_is_a_module_with_main_and_a_three_line_script():
    modules = {module for _, module, _ in COMMANDS}
    assert modules == {p.stem for p in (ROOT / "cellplan" / "commands").glob("*.py")} - {"__init__"}
    assert modules == {p.stem for p in (ROOT / "scripts").glob("*.py")}
    for module in modules:
        tree = ast.parse((ROOT / "cellplan" / "commands" / f"{module}.py").read_text())
        mains = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "main"]
        assert mains and mains[0].args.args[0].arg == "argv", module
        script = (ROOT / "scripts" / f"{module}.py").read_text().splitlines()
        assert len(script) == 3 and script[2] == f'raise SystemExit(run("{module}", program="{module}.py"))'


def test_the_command_is_installed_as_a_console_script():
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["scripts"] == {"cellplan": "cellplan.cli:main"}


def test_a_usage_mistake_is_one_line_and_status_1_however_the_command_is_started(tmp_path):
    for argv, prog in ((CELLPLAN + ["retime", "--nosuch"], "cellplan retime"),
                       ([sys.executable, str(ROOT / "scripts" / "retime.py"), "--nosuch"], "retime.py")):
        out = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, env=_env())
        lines = out.stderr.strip().splitlines()
        assert out.returncode == 1 and lines[-1].startswith(f"{prog}: error: ")
        assert "Traceback" not in out.stderr


def test_cellplan_plan_writes_what_scripts_plan_writes(tmp_path):
    (tmp_path / "start").write_text(f"{-math.pi / 2!r} 0 0 0 0 0\n")
    (tmp_path / "goal").write_text(f"{math.pi / 2!r} 0 0 0 0 0\n")
    query = ["--scene", "table", "--start", "start", "--goal", "goal", "--seed", "3"]
    a = subprocess.run(CELLPLAN + ["plan", *query, "--out", "a.csv"], capture_output=True, text=True,
                       cwd=tmp_path, env=_env())
    b = subprocess.run([sys.executable, str(ROOT / "scripts" / "plan.py"), *query, "--out", "b.csv"],
                       capture_output=True, text=True, cwd=tmp_path, env=_env())
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert len((tmp_path / "a.csv").read_text().splitlines()) >= 21  # header + min_states 20


# ---------------------------------------------------------------------------------- one motion type
def test_one_motion_type_for_the_retimer_the_files_and_the_show_room(tmp_path):
    import cellio
    import trajopt
    from envs.show import motion, playback
    from envs import Robot
    from planners.retiming import retime_path

    assert trajopt.Samples is cellio.Motion and motion.Motion is cellio.Motion and playback.Motion is cellio.Motion
    states = np.array([[0.0, 0, 0, 0, 0, 0], [0.6, 0.2, -0.1, 0.3, 0.2, -0.4], [1.0, 0.0, 0.2, 0.0, 0.4, 0.0]])
    samples = retime_path(Robot.load("irb140"), states).samples
    assert isinstance(samples, cellio.Motion) and samples.tau is not None and samples.s is not None
    path = samples.save_csv(tmp_path / "t.csv")
    back = trajopt.load_csv(path)
    shown = playback.read_motion(path, 6)
    for a in (back, shown):
        np.testing.assert_array_equal(a.t, samples.t)
        np.testing.assert_array_equal(a.q, samples.q)
    np.testing.assert_array_equal(back.tau, samples.tau)
    assert shown.qd is None and back.source == str(path)
    mid = samples.duration * 0.37
    np.testing.assert_allclose(samples.at(mid), shown.at(mid), atol=0)  # playback of memory == of the file


def test_one_joint_csv_reader_words_every_file_error_the_same(tmp_path):
    import trajopt
    from cellio import CsvFileError
    from envs.show import playback

    bad = tmp_path / "bad.csv"
    bad.write_text("t,q1,q2,q3,q4,q5,q6,qd1,qd2,qd3,qd4,qd5,qd6,qdd1,qdd2,qdd3,qdd4,qdd5,qdd6\n" + "0," * 18 + "x\n")
    messages = set()
    for read in (trajopt.load_csv, lambda p: playback.read_motion(p, 6)):
        with pytest.raises(CsvFileError) as err:
            read(bad)
        messages.add(str(err.value))
    assert messages == {f"{bad}, line 2: column qdd6: 'x' is not a number"}


def test_the_demo_renders_the_trajectory_it_holds_not_a_file_read_back():
    source = (ROOT / "cellplan" / "commands" / "demo.py").read_text()
    assert "read_motion" not in source and "render_motion(world, retimed.samples" in source

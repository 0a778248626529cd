"""The ``cellplan`` command: ``cellplan <command> [options]``, one subcommand per job (the table
``COMMANDS``), each in ``cellplan.commands.<module>`` with ``main(argv) -> int``.

Every command ends the same way, however it is started (``cellplan plan ...``, ``python -m cellplan
plan ...`` or ``python scripts/plan.py ...``):

* 0 done; 1 a user mistake: one sentence on stderr, no traceback, nothing written (``UserError``
  raised anywhere in a command is printed that way too, and so is an ``OSError`` such as a full disk);
* 130 Ctrl-C and 143 SIGTERM: one line on stderr. SIGTERM is turned into the same exception as Ctrl-C
  (``Terminated``, a ``KeyboardInterrupt``), so every command's clean-up runs for both: temporary
  files and folders are removed, pool workers are stopped, and no partial output is left.
"""

from __future__ import annotations

import importlib
import signal
import sys
import threading
from typing import Sequence

from cellplan.common import UserError, one_line

#: (command, module in cellplan.commands, one line for ``cellplan --help``), in the order listed.
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("demo", "demo", "the whole job on the default cell: plan, retime, check, plots, video (make demo)"),
    ("plan", "plan", "plan a collision-free path from a start to a goal and write it as CSV"),
    ("retime", "retime", "retime a path into a time-optimal trajectory under the robot's limits"),
    ("export", "export", "a trajectory CSV to an ABB RAPID module or a ROS JointTrajectory"),
    ("benchmark", "benchmark", "benchmark OMPL planners on one query (the thesis' Table 4.1)"),
    ("bench-mbm", "bench_mbm", "plan MotionBenchMaker's published problems (e.g. the Panda's) in VAMP's columns"),
    ("bench-plan-many", "bench_plan_many", "plan_many's throughput over processes on random queries"),
    ("profile-plan", "profile_plan", "where a plan() call's time goes: OMPL, the collision kernels, Python"),
    ("render", "render", "render a trajectory or path to a video or contact sheet, or play it in a GUI"),
    ("view", "view", "an interactive 3-D view of a cell and trajectories in the browser"),
    ("make-problems", "make_problems", "MotionBenchMaker-style problem sets for a cellplan robot"),
    ("make-dataset", "make_dataset", "a dataset of solved planning problems in random scenes (resumable)"),
    ("train-sampler", "train_sampler", "train the conditional-VAE sampler on a dataset or problem set"),
    ("train-retrieval", "train_retrieval", "an experience library for retrieval planning from a problem set"),
    ("train-policy", "train_policy", "train an RL policy (SAC, TQC, PPO) on a reach env"),
    ("evaluate-policy", "evaluate_policy", "evaluate a trained policy on held-out seeds (JSON)"),
    ("compare", "compare", "learned against classical planning on held-out problems"),
    ("rollout-control", "rollout_control", "what a policy's rollout does on held-out problems, against controls"),
    ("race", "race", "a from-anywhere policy against planning on the same held-out position-goal queries"),
    ("survey-placements", "survey_placements", "valid problems of a MotionBenchMaker family per robot placement"),
    ("render-problem-sets", "render_problem_sets", "pictures of the MotionBenchMaker families with the robot"),
    ("compare-models", "compare_models", "two collision models of one robot (the Panda's meshes, VAMP's spheres) on MBM problems"),
    ("check-agreement", "check_agreement", "agreement of the fast collision backend with PyBullet"),
    ("search-contract", "search_contract", "adversarial search of both backends' contact contracts at edges and corners"),
    ("bench-world", "bench_world", "collision-checking speed of both backends (make bench)"),
    ("bench-ik", "bench_ik", "numerical inverse kinematics on random reachable poses: success rate, error, time"),
    ("bench-retime", "bench_retime", "retiming speed and quality beside toppra"),
    ("stress-retime", "stress_retime", "retime thousands of seeded random paths under every limit set"),
    ("bench-env", "bench_env", "speed and memory of the Gymnasium reach env"),
    ("bench-training", "bench_training", "RL training throughput on the reach env"),
    ("bench-dataset", "bench_dataset", "dataset generation with both collision backends"),
    ("bench-problem-sets", "bench_problem_sets", "every MotionBenchMaker family: train, compare, tabulate"),
    ("check-cost", "check_cost", "time to solution of classical and learned planners against the cost of a check"),
)

_MODULES = {name: module for name, module, _ in COMMANDS}


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C so that the same clean-up runs."""


def _usage() -> str:
    width = max(len(name) for name, _, _ in COMMANDS)
    rows = "\n".join(f"  {name:<{width}}  {line}" for name, _, line in COMMANDS)
    return ("usage: cellplan <command> [options]    (cellplan <command> --help for its options)\n\n"
            f"commands:\n{rows}\n")


_terminated = False


def _on_sigterm(signum, frame):  # noqa: ARG001 - signal API
    global _terminated
    _terminated = True
    raise Terminated()


def run(name: str, argv: Sequence[str] | None = None, program: str | None = None) -> int:
    """Run command ``name`` (a ``COMMANDS`` name or its module name) on ``argv`` (default
    ``sys.argv[1:]``) and return its exit status. ``program`` names it in messages and ``--help``
    (default ``cellplan <name>``; the ``scripts/*.py`` wrappers pass their file name)."""
    key = name.replace("_", "-")
    if key not in _MODULES:
        print(f"cellplan: error: no command {name!r}; the commands are: {', '.join(_MODULES)}", file=sys.stderr)
        return 1
    argv = list(sys.argv[1:] if argv is None else argv)
    label, program_was = program or f"cellplan {key}", sys.argv[0]
    sys.argv[0] = label  # argparse's prog and common.prog() name the command by it
    global _terminated
    _terminated = False
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        module = importlib.import_module(f"cellplan.commands.{_MODULES[key]}")
        status = module.main(argv)
    except SystemExit as exc:  # fail() and argparse exit this way; the status is returned, so tests can call run()
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
        status = 1 if isinstance(exc.code, str) else (exc.code or 0)
    except UserError as exc:
        print(f"{label}: error: {one_line(exc)}", file=sys.stderr)
        status = 1
    except Terminated:
        print(f"\n{label}: stopped (SIGTERM); nothing more written", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"\n{label}: interrupted; nothing more written", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `cellplan ... | head`: the reader went away
        return 1
    except OSError as exc:  # a file the system refused (disk full, permissions): one sentence, not a traceback
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{label}: error: {where}{exc.strerror or one_line(exc)}", file=sys.stderr)
        status = 1
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
        sys.argv[0] = program_was
    if status == 130 and _terminated:  # the command caught the interrupt itself (its own one line)
        return 143
    return int(status or 0)


def main(argv: Sequence[str] | None = None) -> int:
    """``cellplan <command> [options]``: the console entry point."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage(), end="")
        return 0 if argv else 1
    return run(argv[0], argv[1:])

"""``Plan``: what ``planners.plan`` returns (the path, the outcome, times, checks, states, notes)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planners.resolutions import PLANNING_RESOLUTION, VERIFY_RESOLUTION


@dataclass
class Plan:
    """The result of ``plan``. Angles in rad, times in s.

    ``path`` (N, 6): N >= ``min_states`` rows from exactly ``start`` to exactly the goal reached, every
    segment collision-free at ``verify_resolution``; empty (0, 6) when not solved. ``solved``: a verified
    exact solution is in ``path``. ``exact``: OMPL found an exact solution (it can be True while
    ``solved`` is False only if the dense re-check and the repair failed). ``status``: OMPL's status
    string ("Exact solution", "Approximate solution", "Timeout", ...). ``planning_time``: the
    ``solve`` call; ``simplify_time``: simplification steps + dense check + interpolation, split in
    ``step_times``. ``checks``: validity checks used by everything (the difference of the checker's
    ``checks``, plus the verifier's when one re-checked the path), split in ``checks_by_step``. ``length``: joint-space path length (sum of Euclidean segment
    lengths). ``states_before_simplify`` / ``states_after_simplify``: state counts of OMPL's
    solution and of the simplified path before interpolation (the thesis' Table 3.3). ``resolution``:
    motion-check step OMPL used (rad; ``resolution_fraction`` of the space extent). ``verifier``: who
    ran the dense re-check that passed (or rejected) the path: a backend name ("fast", "bullet") or the
    checker's class name.
    """

    path: np.ndarray
    solved: bool
    exact: bool
    status: str
    planner: str
    planning_time: float
    simplify_time: float = 0.0
    step_times: dict[str, float] = field(default_factory=dict)
    checks: int = 0
    checks_by_step: dict[str, int] = field(default_factory=dict)
    length: float = math.nan
    states_before_simplify: int = 0
    states_after_simplify: int = 0
    resolution: float = PLANNING_RESOLUTION
    resolution_fraction: float = math.nan
    verify_resolution: float = VERIFY_RESOLUTION
    seed: int | None = None
    time_limit: float = math.nan
    simplified: str = "none"
    notes: list[str] = field(default_factory=list)
    start: np.ndarray | None = None
    goal: np.ndarray | None = None
    params: dict[str, str] = field(default_factory=dict)
    sampler_calls: int = 0
    seeding: str = ""
    length_before_simplify: float = math.nan
    verifier: str = ""

    def report(self) -> str:
        """A few lines for people: outcome, times, checks, states, length."""
        lines = [
            f"planner {self.planner}: {self.status}"
            + ("" if self.solved else " -> no exact solution" if not self.exact else " -> rejected"),
            f"  planning time {self.planning_time:.4f} s (limit {self.time_limit:g} s), "
            f"{self.checks} validity checks ({self.checks_by_step.get('planning', 0)} while planning)",
            f"  motion-check resolution {self.resolution:.4g} rad ({self.resolution_fraction:.4%} of the extent), "
            f"re-checked at {math.degrees(self.verify_resolution):.2g} deg" + (f" by {self.verifier}" if self.verifier else ""),
        ]
        if self.exact:
            steps = ", ".join(f"{k} {v:.4f} s" for k, v in self.step_times.items())
            lines.append(
                f"  states {self.states_before_simplify} -> {self.states_after_simplify} after simplification "
                f"({self.simplified}) -> {len(self.path)} after interpolation; post-processing {self.simplify_time:.4f} s"
                + (f" ({steps})" if steps else "")
            )
        if self.solved:
            lines.append(f"  path length {self.length:.4f} rad (joint space)")
        if self.seeding:
            lines.append(f"  seeding: {self.seeding}; {self.sampler_calls} configurations drawn from the sampler")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


__all__ = ["Plan", "VERIFY_RESOLUTION"]

"""The observation encoder of the arm envs: joint state, previous action and the nearest obstacles'
boxes as one fixed-size float32 vector, beside the goals (a ``Dict`` for HER, or one ``Box``).

The layout (see ``ArmReachEnv``'s docstring for why):

- joint positions normalised to [-1, 1] over the joint limits (n),
- the previous (clipped) action (n joint steps, or 3 for the Cartesian action),
- for the ``n_obstacles`` scene objects nearest to the robot's shoulder (nearest first, ties by
  name), their axis-aligned bounding box as centre (3) and half-extents (3) in the base frame
  divided by ``OBSTACLE_SCALE`` and clipped to [-1, 1]; unused slots are zero; the floor is left out,
- in dynamic mode, the joint velocities divided by ``max_velocity`` (n),
- with ``observe_refused`` (v2), 1 if the previous step was refused, else 0 (1): without it a refused
  step leaves the observation as it was, so a deterministic policy repeats the refused action forever.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from envs.robot import Robot
from scenes import Scene

#: Obstacle encodings are divided by this (m) and clipped to [-1, 1].
OBSTACLE_SCALE = 2.0


class ObservationEncoder:
    """Builds the observation space and observations of an arm env.

    ``robot``: the arm; ``n_obstacles``: obstacle slots; ``dynamic``: append joint velocities;
    ``flat``: one ``Box`` (observation, achieved goal, desired goal concatenated) instead of a
    ``Dict``; ``goal_dim`` and ``goal_bound``: the task's goal vector length and bound;
    ``observe_refused``: end the observation with the previous step's refused flag."""

    def __init__(self, robot: Robot, n_obstacles: int, dynamic: bool, flat: bool, goal_dim: int, goal_bound: float,
                 action_dim: int | None = None, observe_refused: bool = False):
        self.robot = robot
        self.n = robot.dof
        self.action_dim = robot.dof if action_dim is None else int(action_dim)
        self.n_obstacles = int(n_obstacles)
        self.dynamic = bool(dynamic)
        self.flat = bool(flat)
        self.observe_refused = bool(observe_refused)
        self._mid = (robot.upper + robot.lower).astype(float) / 2.0
        self._half_range = (robot.upper - robot.lower).astype(float) / 2.0
        #: The point obstacles are ranked by (m, base frame): the shoulder at home.
        self.shoulder = robot.frames(robot.home, ["shoulder"])[0, :3, 3].astype(float)
        self.obs_dim = (self.n + self.action_dim + 6 * self.n_obstacles + (self.n if self.dynamic else 0)
                        + int(self.observe_refused))
        obs_space = spaces.Box(-1.0, 1.0, (self.obs_dim,), np.float32)
        goal_space = spaces.Box(-goal_bound, goal_bound, (goal_dim,), np.float32)
        if self.flat:
            low = np.concatenate([obs_space.low, goal_space.low, goal_space.low])
            self.observation_space: spaces.Space = spaces.Box(low, -low, dtype=np.float32)
        else:
            self.observation_space = spaces.Dict(
                {"observation": obs_space, "achieved_goal": goal_space, "desired_goal": goal_space}
            )
        self._obstacles = np.zeros(6 * self.n_obstacles, dtype=np.float32)

    def normalise(self, q: np.ndarray) -> np.ndarray:
        """Joint values (rad) mapped to [-1, 1] over the limits (not clipped)."""
        return (q - self._mid) / self._half_range

    def encode_scene(self, scene: Scene) -> np.ndarray:
        """Set (and return) the obstacle encoding of ``scene``, (6 * n_obstacles,) float32; the scene is
        static, so this runs once per scene, not per step."""
        k = self.n_obstacles
        enc = np.zeros((k, 6))
        shoulder = self.shoulder
        found = []
        for obj in scene.objects:
            if obj.role == "floor":
                continue
            lo, hi = obj.aabb()
            gap = np.maximum(0.0, np.maximum(lo - shoulder, shoulder - hi))
            found.append((float(np.linalg.norm(gap)), obj.name, (lo + hi) / 2.0, (hi - lo) / 2.0))
        found.sort(key=lambda item: (item[0], item[1]))
        for i, (_, _, centre, half) in enumerate(found[:k]):
            enc[i, :3], enc[i, 3:] = centre, half
        self._obstacles = np.clip(enc.reshape(-1) / OBSTACLE_SCALE, -1.0, 1.0).astype(np.float32)
        return self._obstacles

    def observation(self, q: np.ndarray, qd: np.ndarray, prev_action: np.ndarray, achieved: np.ndarray,
                    desired: np.ndarray, refused: bool = False):
        """The observation for joint positions ``q`` (rad), velocities ``qd`` (rad/s, used in dynamic
        mode), the previous action, the goals and whether the previous step was refused (read with
        ``observe_refused``): a ``Dict`` of float32 arrays, or one array if flat."""
        n, m = self.n, self.n + self.action_dim
        obs = np.empty(self.obs_dim, dtype=np.float32)
        obs[:n] = np.minimum(np.maximum((q - self._mid) / self._half_range, -1.0), 1.0)
        obs[n:m] = prev_action
        obs[m : m + self._obstacles.size] = self._obstacles
        if self.dynamic:
            obs[m + self._obstacles.size : m + self._obstacles.size + n] = np.clip(qd / self.robot.max_velocity, -1.0, 1.0)
        if self.observe_refused:
            obs[-1] = 1.0 if refused else 0.0
        if self.flat:
            return np.concatenate([obs, achieved, desired])
        return {"observation": obs, "achieved_goal": achieved.copy(), "desired_goal": desired.copy()}

"""The rapier Panda scenarios of ``microvalue`` as Gymnasium environments.

Importing this module registers

* ``microvalue/PandaReach-v0``: reach a goal drawn uniformly in the goal range, from the
  neutral pose; success within ``success_distance`` (0.05 m) of it;
* ``microvalue/PandaRegions4-v0``: four target regions A-D (radius 0.05 m, laid out by
  ``layout_seed``); episodes start at rest outside every region and end when the TCP
  enters one; entering the episode's target region is a success, or with
  ``task="A|B"`` (a region expression; also ``reset(options={"task": ...})``) entering any
  region the task accepts.

Both take ``reward_type="sparse"`` (-1 until success, then 0) or ``"dense"`` (minus the
distance to the goal, or to the nearest region the task accepts) and run for 50 steps
(``max_episode_steps``, Gymnasium's time limit). Observations are dicts as panda-gym has
them: ``observation`` (TCP position and linear velocity), ``achieved_goal`` (the TCP
position) and ``desired_goal`` (the goal, or the centre of the episode's target region);
an action moves the TCP by up to 0.05 m along each axis. It is the simulation the
``microvalue`` command line collects datasets in and evaluates models in.
"""
import gymnasium
import numpy as np
from gymnasium import spaces

from ._microvalue import MicrovalueError, PandaSim

__all__ = ["PandaEnv"]

# The bound of the observation's and the achieved goal's Boxes, panda-gym's: the TCP stays
# within a metre of the base and moves well under 10 m/s.
_BOUND = 10.0


class PandaEnv(gymnasium.Env):
    """A Panda scenario (``"reach"`` or ``"regions4"``) as a goal-conditioned environment.

    Args:
        scenario: ``"reach"`` or ``"regions4"``.
        task: in ``"regions4"``, a region expression (``"A|B"``, ``"A&!C"``) whose regions
            count as success instead of the episode's target region; None for the target
            region alone.
        reward_type: ``"sparse"`` or ``"dense"``.
        layout_seed: the seed of the region layout (the command line's ``--layout-seed``).
        render_mode: None; the environment does not render.

    Raises:
        MicrovalueError: an unknown scenario or reward type, or a task that does not parse,
            names a region beyond D or accepts none (any task in reach).
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario="reach", *, task=None, reward_type="sparse", layout_seed=0,
                 render_mode=None):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r}: the Panda environments do not render")
        self.render_mode = None
        # Gymnasium's TimeLimit truncates episodes, so that `max_episode_steps` of
        # `gymnasium.make` is the only limit.
        self.sim = PandaSim(scenario, reward=reward_type, max_episode_steps=None,
                            layout_seed=layout_seed)
        self.reward_type = reward_type
        self._centres = self.sim.region_centres
        self._radii = self.sim.region_radii
        # The goal radius compute_reward applies to any desired goal: reach's success
        # distance, or the radius the regions share.
        self.distance_threshold = (float(self._radii.max()) if self._radii.size
                                   else self.sim.success_distance)
        self._set_task(task)
        low, high = self.sim.goal_range
        self.observation_space = spaces.Dict({
            "observation": spaces.Box(-_BOUND, _BOUND, (6,), np.float32),
            "achieved_goal": spaces.Box(-_BOUND, _BOUND, (3,), np.float32),
            "desired_goal": spaces.Box(low, high, dtype=np.float32),
        })
        self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)

    @property
    def task(self):
        """The task in its canonical text, or None."""
        return self.sim.task

    def _set_task(self, task):
        self.sim.set_task(task)
        # The regions the task accepts, or None to judge the desired goal alone.
        self._task_regions = None if task is None else np.array(self.sim.accepted_regions)

    def reset(self, *, seed=None, options=None):
        """Starts an episode; the simulation's seed is drawn from ``np_random``.

        ``options={"task": ...}`` sets the task (None clears it) for this episode and the
        following ones.
        """
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"task"}
        if unknown:
            raise MicrovalueError(f"unknown reset options {sorted(unknown)}: expected 'task'")
        if "task" in options:
            self._set_task(options["task"])
        obs = self.sim.reset(int(self.np_random.integers(2**64, dtype=np.uint64)))
        reached, _ = self._judge(obs["achieved_goal"], obs["desired_goal"])
        return obs, {"is_success": bool(reached)}

    def step(self, action):
        """Applies ``action`` (3 numbers in [-1, 1], clipped) for one control period.

        ``info`` holds ``is_success``, ``distance`` (TCP to desired goal, m) and
        ``region_entered`` (the name of the region the TCP is in, or None).

        Raises:
            MicrovalueError: an action that is not 3 numbers.
        """
        return self.sim.step(action)

    def compute_reward(self, achieved_goal, desired_goal, info):
        """The reward of reaching ``achieved_goal`` when ``desired_goal`` is wanted, for a
        goal or a batch of them (the last axis holds the 3 coordinates), as float32.

        It is the reward ``step`` gives: sparse, 0 within ``distance_threshold`` of the
        desired goal and -1 elsewhere; dense, minus the distance. With a task, success is
        entering a region the task accepts and the dense reward is minus the distance to
        the nearest of them, whatever ``desired_goal`` says. ``info`` is not used.
        """
        reached, distance = self._judge(achieved_goal, desired_goal)
        if self.reward_type == "sparse":
            return reached.astype(np.float32) - np.float32(1.0)
        return -distance

    def _judge(self, achieved_goal, desired_goal):
        """Whether ``achieved_goal`` is a success, and its distance to what is wanted."""
        achieved = np.asarray(achieved_goal, dtype=np.float32)
        if self._task_regions is None:
            desired = np.asarray(desired_goal, dtype=np.float32)
            distance = np.linalg.norm(achieved - desired, axis=-1)
            return distance < self.distance_threshold, distance
        centres = self._centres[self._task_regions]
        to_centres = np.linalg.norm(achieved[..., None, :] - centres, axis=-1)
        reached = (to_centres < self._radii[self._task_regions]).any(axis=-1)
        return reached, to_centres.min(axis=-1)


def _register():
    steps = PandaSim().max_episode_steps
    for name, scenario in [("PandaReach-v0", "reach"), ("PandaRegions4-v0", "regions4")]:
        gymnasium.register(id=f"microvalue/{name}", entry_point=f"{__name__}:PandaEnv",
                           kwargs={"scenario": scenario}, max_episode_steps=steps)


_register()

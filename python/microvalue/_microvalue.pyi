"""Type stubs of the extension module ``microvalue._microvalue`` (see ``microvalue``)."""
from os import PathLike
from typing import Any, Literal, Sequence

import numpy as np
import numpy.typing as npt

__version__: str

_Floats = npt.ArrayLike
_Path = str | PathLike[str]

class MicrovalueError(ValueError):
    """A model blob, dataset, log or request microvalue refuses; the message says why."""

class Model:
    """A model blob: its controller, its networks and its description."""

    def __init__(
        self, source: _Path | bytes, reward: Literal["dense", "sparse", "learned"] = "dense"
    ) -> None: ...
    def act(
        self,
        observation: _Floats,
        goal: _Floats | None = None,
        task: str | None = None,
        seed: int | None = None,
        reset: bool = False,
    ) -> tuple[int, npt.NDArray[np.float32], float]:
        """Chooses an action: ``(index, action vector, value)``."""
    def run(self, network: str, inputs: Sequence[_Floats]) -> list[npt.NDArray[np.float32]]:
        """Runs one network of the blob on its inputs; returns its outputs."""
    def info(self) -> dict[str, Any]:
        """What ``microvalue inspect --json`` shows."""
    @property
    def observation_dim(self) -> int: ...
    @property
    def goal_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def action_table(self) -> npt.NDArray[np.float32]: ...

class Dataset:
    """A dataset (``.mvd``): metadata and read-only NumPy arrays, one row per transition."""

    def __init__(self, path: _Path) -> None: ...
    def write(self, path: _Path) -> None: ...
    def write_npz(self, path: _Path) -> None: ...
    def __len__(self) -> int: ...
    @property
    def observations(self) -> npt.NDArray[np.float32]: ...
    @property
    def next_observations(self) -> npt.NDArray[np.float32]: ...
    @property
    def actions(self) -> npt.NDArray[np.float32]: ...
    @property
    def action_indices(self) -> npt.NDArray[np.uint16]: ...
    @property
    def rewards(self) -> npt.NDArray[np.float32]: ...
    @property
    def terminals(self) -> npt.NDArray[np.bool_]: ...
    @property
    def timeouts(self) -> npt.NDArray[np.bool_]: ...
    @property
    def achieved_goals(self) -> npt.NDArray[np.float32]: ...
    @property
    def desired_goals(self) -> npt.NDArray[np.float32]: ...
    @property
    def episode_lengths(self) -> npt.NDArray[np.int64]: ...
    @property
    def action_table(self) -> npt.NDArray[np.float32]: ...
    @property
    def scenario(self) -> str: ...
    @property
    def behaviour(self) -> str: ...
    @property
    def observation_dim(self) -> int: ...
    @property
    def goal_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def goal_in_observation(self) -> list[int] | None: ...
    @property
    def goal_range(self) -> tuple[list[float], list[float]]: ...
    @property
    def success_distance(self) -> float: ...
    @property
    def goal_step(self) -> float: ...
    @property
    def max_episode_steps(self) -> int: ...
    @property
    def episodes(self) -> int: ...

def import_log(
    format: Literal["npz", "minari"],
    path: _Path,
    *,
    success_distance: float,
    out: _Path | None = None,
    action_table: str | None = None,
    goal_range: tuple[Sequence[float], Sequence[float]] | None = None,
    goal_step: float | None = None,
    goal_in_observation: Sequence[int] | None = None,
    achieved_in_observation: tuple[int, int] | None = None,
    desired_in_observation: tuple[int, int] | None = None,
    scenario: str | None = None,
    behaviour: str | None = None,
    split_goal_changes: bool = False,
) -> Dataset: ...
def main(args: Sequence[str], program: Sequence[str] | None = None) -> int:
    """Runs the ``microvalue`` command line in process; returns its exit status."""

class PandaSim:
    """The rapier Panda simulation of a scenario, stepped by ``microvalue.envs``.

    ``"reach"``: a fresh goal in the goal range each episode, success within
    ``success_distance`` of it. ``"regions4"``: four target regions A-D laid out by
    ``layout_seed``; entering any region ends the episode, entering the episode's target
    region (or with a task, one it accepts) is a success. Observations are dicts of float32
    arrays: ``observation`` (TCP position and linear velocity, 6), ``achieved_goal`` (the TCP
    position, 3) and ``desired_goal`` (the goal or the target region's centre, 3).
    """

    def __init__(
        self,
        scenario: Literal["reach", "regions4"] = "reach",
        *,
        reward: Literal["sparse", "dense"] = "sparse",
        max_episode_steps: int | None = 50,
        layout_seed: int = 0,
    ) -> None:
        """A simulation at the neutral pose; ``max_episode_steps=None`` never truncates."""
    def reset(self, seed: int) -> dict[str, npt.NDArray[np.float32]]:
        """Starts an episode drawn from ``seed`` (unsigned 64-bit); its first observation."""
    def step(
        self, action: _Floats
    ) -> tuple[dict[str, npt.NDArray[np.float32]], float, bool, bool, dict[str, Any]]:
        """Moves the TCP by ``action`` (3 numbers, clipped to [-1, 1]) times
        ``action_scale``: ``(observation, reward, terminated, truncated, info)``, ``info``
        holding ``is_success``, ``distance`` and ``region_entered`` (a name or None)."""
    def set_task(self, task: str | None) -> None:
        """Sets the region expression (``"A|B"``) whose regions count as success; None for
        the episode's target region alone. Raises ``MicrovalueError`` for a task that does
        not parse, names a missing region or accepts none, and for any task in reach."""
    @property
    def task(self) -> str | None: ...
    @property
    def accepted_regions(self) -> list[int]:
        """Indices of the regions whose entry is a success now."""
    @property
    def scenario(self) -> str: ...
    @property
    def reward(self) -> Literal["sparse", "dense"]: ...
    @property
    def max_episode_steps(self) -> int | None: ...
    @property
    def success_distance(self) -> float: ...
    @property
    def action_scale(self) -> float: ...
    @property
    def goal_range(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    @property
    def region_names(self) -> list[str]: ...
    @property
    def region_centres(self) -> npt.NDArray[np.float32]:
        """Shape ``(regions, 3)``."""
    @property
    def region_radii(self) -> npt.NDArray[np.float32]: ...

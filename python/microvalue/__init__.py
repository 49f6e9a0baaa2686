"""microvalue: value functions learned offline from robot logs, run on microcontrollers.

* :class:`Model` loads a model blob (``microvalue export``) and acts with it through the
  runtime's own controllers, the code the Cortex-M firmware runs;
* :func:`import_minari` and :func:`import_npz` turn logged goal-reaching data into a
  :class:`Dataset` the learners read; :class:`Dataset` shows a dataset's transitions as NumPy
  arrays;
* ``microvalue.envs`` (with Gymnasium installed) registers the rapier Panda scenarios as
  Gymnasium environments;
* :func:`cli` runs the ``microvalue`` command line (train, export, inspect, ...) in process;
  the package installs it as the ``microvalue`` command too.

Every refusal of the runtime or the importers raises :class:`MicrovalueError` (a
``ValueError``) with their message; files that cannot be read raise ``OSError``.
"""
import os

from . import _cli
from ._microvalue import Dataset, MicrovalueError, Model, __version__, import_log

__all__ = ["Dataset", "MicrovalueError", "Model", "cli", "import_minari", "import_npz",
           "__version__"]


def import_npz(path, *, success_distance, **options):
    """Imports a NumPy ``.npz`` log with D4RL-style keys as a :class:`Dataset`.

    The archive holds one row per transition: ``observations``, ``next_observations``,
    ``actions``, ``rewards``, ``terminals``, ``timeouts``, and ``achieved_goals`` /
    ``desired_goals`` (or name the observation columns that hold them with
    ``achieved_in_observation=(start, stop)`` / ``desired_in_observation=(start, stop)``).

    Args:
        path: the ``.npz`` file (``numpy.savez`` or ``savez_compressed``).
        success_distance: goal distance that counts as reached, in goal units (logs do not
            record it).
        out: where to write the dataset (``.mvd``, atomically); None keeps it in memory.
        action_table: ``"grid:K"`` (K values per axis over the action bounds, every
            combination) or a text file with one row per line; actions map to the nearest
            entry. Default: ``"grid:3"``.
        goal_range: goal-space bounds ``(min corner, max corner)``; default: the box of the
            data's goals.
        goal_step: largest move of the achieved goal along an axis per step and unit of
            action; default: estimated from the data.
        goal_in_observation: observation indices of the achieved goal; default: the columns
            equal to it.
        scenario, behaviour: names written into the dataset.
        split_goal_changes: an episode whose desired goal changes (a continuing task, as
            D4RL's mazes are logged) becomes one episode per goal, each part but the last
            marked truncated; default: such an episode is refused.

    Returns:
        the checked :class:`Dataset`.

    Raises:
        MicrovalueError: a missing key, a wrong shape, a non-finite number, an option that
            does not fit the data; the message names the array and the row.
    """
    return import_log("npz", path, success_distance=success_distance, **options)


def import_minari(path, *, success_distance, **options):
    """Imports a Minari dataset as a :class:`Dataset`.

    ``path`` is the dataset's directory (e.g. ``~/.minari/datasets/NAME``), its ``data``
    directory or its ``main_data.hdf5``, or a dataset id (``"panda/reach-v0"``) where no
    such path exists: it is then looked up where Minari keeps its datasets
    (``MINARI_DATASETS_PATH``, by default ``~/.minari/datasets``). Dict observations
    (``observation``, ``achieved_goal``, ``desired_goal``) are read as they are; flat ones
    need ``achieved_in_observation`` / ``desired_in_observation``. Goal and action bounds, the
    dataset id and the algorithm name come from its metadata unless given. The other
    arguments are those of :func:`import_npz`.
    """
    return import_log("minari", _minari_path(path), success_distance=success_distance,
                      **options)


def _minari_path(path):
    """``path`` when it exists, else the directory Minari gives the dataset id ``path``
    (else ``path`` again, for the importer to refuse by its own name)."""
    if os.path.exists(path):
        return path
    root = (os.environ.get("MINARI_DATASETS_PATH")
            or os.path.join(os.path.expanduser("~"), ".minari", "datasets"))
    stored = os.path.join(root, os.fspath(path))
    return stored if os.path.exists(stored) else path


def cli(args):
    """Runs the ``microvalue`` command line in this process and returns its exit status.

    ``args`` are the arguments without the program name (paths and numbers are turned into
    text), e.g. ``microvalue.cli(["train", "wvf", "--data", "maze.mvd", "--out", "bcq"])``;
    ``microvalue.cli(["--help"])`` lists the commands. Output goes to this process's stdout
    and stderr. The command runs to its end: for long work, the ``microvalue`` command the
    package installs (or ``python -m microvalue``) stops on Ctrl-C and resumes where it
    stopped.
    """
    return _cli.run(args)

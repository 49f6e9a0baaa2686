"""microvalue.Dataset and the importers: NumPy views of what the learners read."""
import numpy as np
import pytest

import microvalue
from conftest import run_cli


def test_the_imported_arrays_are_the_logged_ones(planar):
    dataset, logged = planar["dataset"], np.load(planar["npz"])
    assert len(dataset) == len(logged["rewards"]) == dataset.episode_lengths.sum()
    for key in ["observations", "next_observations", "actions", "rewards", "terminals",
                "timeouts", "achieved_goals", "desired_goals"]:
        assert np.array_equal(getattr(dataset, key), logged[key]), key
    # Each action's index names its nearest table entry (the collector acts on the table).
    assert np.array_equal(dataset.action_table[dataset.action_indices], dataset.actions)
    assert dataset.terminals.sum() + dataset.timeouts.sum() == dataset.episodes


def test_metadata_says_the_widths_and_the_goal(planar):
    dataset = planar["dataset"]
    assert (dataset.observation_dim, dataset.goal_dim, dataset.action_dim) == (4, 2, 2)
    assert dataset.goal_in_observation == [0, 1]
    assert dataset.success_distance == pytest.approx(0.05)
    assert dataset.action_table.shape == (9, 2)
    assert dataset.observations.dtype == np.float32 and dataset.action_indices.dtype == np.uint16


def test_arrays_are_read_only_views_built_once(planar):
    dataset = planar["dataset"]
    assert dataset.observations is dataset.observations
    with pytest.raises(ValueError):
        dataset.observations[0, 0] = 1.0


def test_the_written_file_is_what_the_command_line_writes(planar, tmp_path):
    cli_out = tmp_path / "cli.mvd"
    run_cli("import", "npz", planar["npz"], "--out", cli_out, "--success-distance", 0.05,
            "--goal-in-observation", "0,1")
    assert cli_out.read_bytes() == planar["data"].read_bytes()
    again = microvalue.Dataset(planar["data"])
    assert np.array_equal(again.observations, planar["dataset"].observations)
    copy = tmp_path / "copy.mvd"
    again.write(copy)
    assert copy.read_bytes() == planar["data"].read_bytes()


def test_every_option_reaches_the_dataset_as_on_the_command_line(planar, tmp_path):
    options = dict(goal_range=([-0.6, -0.6], [0.6, 0.6]), goal_step=0.07, scenario="puck",
                   behaviour="scripted", action_table="grid:5", goal_in_observation=[0, 1])
    dataset = microvalue.import_npz(planar["npz"], success_distance=0.04, out=tmp_path / "py.mvd",
                                    **options)
    assert dataset.goal_range == ([pytest.approx(-0.6)] * 2, [pytest.approx(0.6)] * 2)
    assert dataset.goal_step == pytest.approx(0.07)
    assert (dataset.scenario, dataset.behaviour) == ("puck", "scripted")
    assert dataset.action_table.shape == (25, 2)
    assert dataset.success_distance == pytest.approx(0.04)
    run_cli("import", "npz", planar["npz"], "--out", tmp_path / "cli.mvd", "--success-distance",
            0.04, "--goal-range=-0.6,-0.6:0.6,0.6", "--goal-step", 0.07, "--scenario", "puck",
            "--behaviour", "scripted", "--action-table", "grid:5", "--goal-in-observation", "0,1")
    assert (tmp_path / "py.mvd").read_bytes() == (tmp_path / "cli.mvd").read_bytes()


def test_a_continuing_log_is_split_at_its_goal_changes_when_asked(planar, tmp_path):
    logged = dict(np.load(planar["npz"]))
    ends = np.flatnonzero(logged["terminals"] | logged["timeouts"])
    # The first episode turns to the second episode's goal halfway, as a continuing task would.
    cut = (ends[0] + 1) // 2
    logged["desired_goals"][cut:ends[0] + 1] = logged["desired_goals"][ends[0] + 1]
    np.savez(tmp_path / "continuing.npz", **logged)
    with pytest.raises(microvalue.MicrovalueError,
                       match=f"episode 0: .* changes at step {cut} .*split_goal_changes=True"):
        microvalue.import_npz(tmp_path / "continuing.npz", success_distance=0.05)
    whole = microvalue.import_npz(planar["npz"], success_distance=0.05)
    split = microvalue.import_npz(tmp_path / "continuing.npz", success_distance=0.05,
                                  split_goal_changes=True, out=tmp_path / "py.mvd")
    assert split.episodes == whole.episodes + 1
    assert np.array_equal(split.episode_lengths[:2], [cut, ends[0] + 1 - cut])
    assert np.array_equal(split.observations, whole.observations)
    assert split.timeouts[cut - 1] and not split.terminals[cut - 1]
    run_cli("import", "npz", tmp_path / "continuing.npz", "--out", tmp_path / "cli.mvd",
            "--success-distance", 0.05, "--split-goal-changes")
    assert (tmp_path / "py.mvd").read_bytes() == (tmp_path / "cli.mvd").read_bytes()


def test_goals_can_come_from_observation_columns(planar, tmp_path):
    logged = dict(np.load(planar["npz"]))
    achieved, desired = logged.pop("achieved_goals"), logged.pop("desired_goals")
    # The desired goal rides along as two more observation columns.
    for key in ["observations", "next_observations"]:
        logged[key] = np.concatenate([logged[key], desired], axis=1)
    np.savez(tmp_path / "flat.npz", **logged)
    dataset = microvalue.import_npz(tmp_path / "flat.npz", success_distance=0.05,
                                    achieved_in_observation=(0, 2), desired_in_observation=(4, 6))
    assert dataset.observation_dim == 6 and dataset.goal_dim == 2
    assert np.array_equal(dataset.achieved_goals, achieved)
    assert np.array_equal(dataset.desired_goals, desired)


def test_minari_datasets_import_with_their_metadata(minari_root, tmp_path):
    dataset = microvalue.import_minari(minari_root / "point" / "reach-v0",
                                       success_distance=0.1, out=tmp_path / "m.mvd")
    assert (dataset.observation_dim, dataset.goal_dim, dataset.action_dim) == (4, 2, 2)
    assert dataset.episodes == 40
    assert dataset.scenario == "point/reach-v0"
    # The goal bounds are the desired_goal space of Minari's metadata.
    assert dataset.goal_range == ([-2.0, -2.0], [2.0, 2.0])
    assert microvalue.Dataset(tmp_path / "m.mvd").episodes == 40


def test_a_minari_dataset_id_is_found_where_minari_keeps_it(minari_root, tmp_path, monkeypatch):
    by_path = microvalue.import_minari(minari_root / "point" / "reach-v0", success_distance=0.1)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(minari_root))
    monkeypatch.chdir(tmp_path)  # no ./point/reach-v0 here: the id is looked up
    by_id = microvalue.import_minari("point/reach-v0", success_distance=0.1)
    assert np.array_equal(by_id.observations, by_path.observations)
    assert by_id.scenario == by_path.scenario
    with pytest.raises(microvalue.MicrovalueError, match="point/none-v0"):
        microvalue.import_minari("point/none-v0", success_distance=0.1)


def test_a_bad_log_is_refused_with_the_importer_message_and_nothing_written(planar, tmp_path):
    logged = dict(np.load(planar["npz"]))
    logged["observations"] = logged["observations"].copy()
    logged["observations"][7, 1] = np.nan
    bad = tmp_path / "nan.npz"
    np.savez(bad, **logged)
    out = tmp_path / "never.mvd"
    with pytest.raises(microvalue.MicrovalueError, match="observations") as error:
        microvalue.import_npz(bad, success_distance=0.05, out=out)
    assert "7" in str(error.value)
    assert not out.exists()
    del logged["rewards"]
    np.savez(bad, **logged)
    with pytest.raises(microvalue.MicrovalueError, match="rewards"):
        microvalue.import_npz(bad, success_distance=0.05)


def test_bad_options_and_missing_files_raise(planar, tmp_path):
    with pytest.raises(microvalue.MicrovalueError, match="grid"):
        microvalue.import_npz(planar["npz"], success_distance=0.05, action_table="grid:x")
    with pytest.raises(microvalue.MicrovalueError, match="achieved_in_observation"):
        microvalue.import_npz(planar["npz"], success_distance=0.05, achieved_in_observation=(2, 1))
    # The importer's messages name the keywords a Python caller gave, not command-line flags.
    with pytest.raises(microvalue.MicrovalueError, match=r"^goal_range: coordinate 0") as error:
        microvalue.import_npz(planar["npz"], success_distance=0.05, goal_range=([1, 0], [1, 1]))
    assert "--" not in str(error.value)
    with pytest.raises(microvalue.MicrovalueError, match="^success_distance: ") as error:
        microvalue.import_npz(planar["npz"], success_distance=-1.0)
    assert "--" not in str(error.value)
    with pytest.raises(FileNotFoundError):
        microvalue.Dataset(tmp_path / "missing.mvd")
    with pytest.raises(FileNotFoundError):
        microvalue.import_npz(tmp_path / "missing.npz", success_distance=0.05)

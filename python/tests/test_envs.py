"""microvalue.envs: the Panda scenarios as Gymnasium environments."""
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import microvalue.envs  # noqa: E402  (registers the environments)
from gymnasium.utils.env_checker import check_env  # noqa: E402
from microvalue import MicrovalueError  # noqa: E402

REACH = "microvalue/PandaReach-v0"
REGIONS = "microvalue/PandaRegions4-v0"


def toward(obs, point, scale=0.05):
    """A P-controller's action: the whole way to ``point`` if one step can go there."""
    return np.clip((np.asarray(point) - obs["achieved_goal"]) / scale, -1.0, 1.0).astype(np.float32)


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    trajectory = [obs]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        trajectory.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            break
    return trajectory


@pytest.mark.parametrize("env_id, kwargs", [
    (REACH, {}),
    (REACH, {"reward_type": "dense"}),
    (REGIONS, {}),
    (REGIONS, {"task": "A|B", "reward_type": "dense"}),
])
def test_check_env_passes_without_warnings(env_id, kwargs):
    env = gymnasium.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_spaces_and_registration_follow_panda_gym():
    env = gymnasium.make(REACH)
    assert env.spec.max_episode_steps == 50
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert {k: s.shape for k, s in env.observation_space.spaces.items()} == {
        "observation": (6,), "achieved_goal": (3,), "desired_goal": (3,)}
    obs, info = env.reset(seed=0)
    assert all(v.dtype == np.float32 for v in obs.values())
    np.testing.assert_array_equal(obs["observation"][:3], obs["achieved_goal"])
    assert info == {"is_success": False}
    # The module path form imports microvalue.envs itself.
    assert gymnasium.make(f"microvalue.envs:{REACH}").spec.id == REACH


def test_episodes_are_truncated_after_fifty_steps():
    env = gymnasium.make(REACH)
    obs, _ = env.reset(seed=1)
    away = np.sign(obs["achieved_goal"] - obs["desired_goal"]).astype(np.float32)
    away[2] = 0.0
    for step in range(1, 51):
        _, reward, terminated, truncated, _ = env.step(away)
        assert reward == -1.0 and not terminated
        assert truncated == (step == 50)


@pytest.mark.parametrize("env_id", [REACH, REGIONS])
def test_the_same_seed_gives_the_same_trajectory(env_id):
    actions = np.random.default_rng(0).uniform(-1, 1, (50, 3)).astype(np.float32)
    a, b = gymnasium.make(env_id), gymnasium.make(env_id)

    def flat(trajectory):
        observations = [trajectory[0]] + [step[0] for step in trajectory[1:]]
        return [np.concatenate(list(obs.values())) for obs in observations]

    first, again = rollout(a, 7, actions), rollout(b, 7, actions)
    np.testing.assert_array_equal(flat(first), flat(again))
    assert [s[1:4] for s in first[1:]] == [s[1:4] for s in again[1:]]
    # Seeding once fixes the following episodes too; another seed draws another episode.
    a.reset(seed=8), b.reset(seed=8)
    np.testing.assert_array_equal(a.reset()[0]["desired_goal"], b.reset()[0]["desired_goal"])
    other = rollout(a, 9, actions)
    assert not np.array_equal(flat(other)[0], flat(first)[0])


def test_a_p_controller_reaches_the_goal():
    # Goals are at most ~0.35 m from the neutral TCP (the goal range is 0.3 x 0.3 x 0.3 m
    # around the table's centre), 7 full steps of 0.05 m, and the tool-down IK reaches the
    # whole range: seeds 0-99 all succeed, the slowest in 9 steps. Allowing 15 leaves room
    # for the servos to settle differently without letting a controller that merely
    # drifts to the goal pass.
    env = gymnasium.make(REACH)
    steps = []
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        for step in range(1, 51):
            obs, reward, terminated, truncated, info = env.step(toward(obs, obs["desired_goal"]))
            if terminated or truncated:
                break
        assert info["is_success"] and terminated and reward == 0.0, (seed, info)
        assert info["distance"] < env.unwrapped.distance_threshold
        steps.append(step)
    assert max(steps) <= 15, steps


@pytest.mark.parametrize("env_id, kwargs", [
    (REACH, {}), (REACH, {"reward_type": "dense"}),
    (REGIONS, {}), (REGIONS, {"reward_type": "dense"}),
    (REGIONS, {"task": "B|!A"}), (REGIONS, {"task": "C", "reward_type": "dense"}),
])
def test_compute_reward_is_the_step_reward(env_id, kwargs):
    env = gymnasium.make(env_id, **kwargs)
    rng = np.random.default_rng(1)
    achieved, desired, rewards = [], [], []
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        for _ in range(50):
            # Mostly toward the goal, so that successes occur too.
            action = toward(obs, obs["desired_goal"]) + rng.normal(0, 0.5, 3).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            achieved.append(obs["achieved_goal"])
            desired.append(obs["desired_goal"])
            rewards.append(reward)
            single = env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
            assert single.shape == () and single == np.float32(reward)
            if terminated or truncated:
                break
    batch = env.unwrapped.compute_reward(np.array(achieved), np.array(desired), {})
    assert batch.dtype == np.float32
    np.testing.assert_array_equal(batch, np.array(rewards, dtype=np.float32))
    if kwargs.get("reward_type", "sparse") == "sparse":
        assert 0.0 in rewards and -1.0 in rewards


def drive(env, obs, point):
    """Steps a P-controller toward ``point`` until the episode ends; its last step's
    ``(region_entered, is_success, reward)``."""
    for _ in range(50):
        obs, reward, terminated, truncated, info = env.step(toward(obs, point))
        if terminated or truncated:
            break
    return info["region_entered"], info["is_success"], reward


def test_the_task_decides_which_region_counts():
    plain = gymnasium.make(REGIONS)
    sim = plain.unwrapped.sim
    names, centres = sim.region_names, sim.region_centres
    assert names == ["A", "B", "C", "D"] and centres.shape == (4, 3)
    for seed in range(20):
        obs, _ = plain.reset(seed=seed)
        target = sim.accepted_regions[0]
        np.testing.assert_array_equal(obs["desired_goal"], centres[target])
        other = (target + 1) % 4
        by_kwarg = gymnasium.make(REGIONS, task=names[other])
        by_option = gymnasium.make(REGIONS)
        starts = [plain.reset(seed=seed)[0], by_kwarg.reset(seed=seed)[0],
                  by_option.reset(seed=seed, options={"task": names[other]})[0]]
        ends = [drive(env, obs, centres[other])
                for env, obs in zip((plain, by_kwarg, by_option), starts)]
        if ends[0][0] != names[other]:
            continue  # the path crossed another region first
        assert ends[0] == (names[other], False, -1.0)
        assert ends[1] == ends[2] == (names[other], True, 0.0)
        assert by_kwarg.unwrapped.task == by_option.unwrapped.task == names[other]
        # The task stays for later episodes until an option clears it.
        by_option.reset(seed=seed)
        assert by_option.unwrapped.task == names[other]
        by_option.reset(seed=seed, options={"task": None})
        assert by_option.unwrapped.task is None
        return
    pytest.fail("no seed's path reached the other region first")


@pytest.mark.parametrize("task", ["A|", "a", "E", "A&!A", "A & E"])
def test_bad_tasks_raise(task):
    with pytest.raises(MicrovalueError):
        gymnasium.make(REGIONS, task=task)
    env = gymnasium.make(REGIONS)
    with pytest.raises(MicrovalueError):
        env.reset(options={"task": task})


def test_tasks_need_regions_and_options_are_checked():
    with pytest.raises(MicrovalueError, match="no regions"):
        gymnasium.make(REACH, task="A")
    with pytest.raises(MicrovalueError, match="unknown reset options"):
        gymnasium.make(REACH).reset(options={"goal": [0, 0, 0]})
    with pytest.raises(MicrovalueError):
        gymnasium.make(REACH, reward_type="shaped")
    with pytest.raises(ValueError, match="render"), pytest.warns(UserWarning, match="render_mode"):
        gymnasium.make(REACH, render_mode="rgb_array")


@pytest.mark.parametrize("action", [np.zeros(2), np.zeros((1, 3)), np.zeros(4), 0.5])
def test_bad_action_shapes_raise(action):
    env = gymnasium.make(REACH)
    env.reset(seed=0)
    with pytest.raises(MicrovalueError, match="3 numbers"):
        env.unwrapped.step(action)


def test_actions_are_clipped_and_accept_lists():
    a, b = microvalue.envs.PandaEnv(), microvalue.envs.PandaEnv()
    a.reset(seed=2), b.reset(seed=2)
    big = a.step([5.0, -5.0, 5.0])[0]
    unit = b.step(np.array([1.0, -1.0, 1.0]))[0]
    np.testing.assert_array_equal(big["achieved_goal"], unit["achieved_goal"])

"""Writes small Minari datasets for the importer's tests (sim-host/cli/tests/import_minari.rs).

    python make_minari.py ROOT EPISODES

ROOT/point/reach-v0: a planar point-mass reach (observation: position and velocity, goal: a
position) collected by Minari's DataCollector with a noisy scripted behaviour heading for
random goals; ROOT/reach.npz: the same transitions with D4RL-style keys, as the importer's
reference. ROOT/bad-*/data/main_data.hdf5: copies of the dataset, each damaged one way with
h5py, the expected error's text in ROOT/bad-*/expected.txt.
"""
import os
import shutil
import sys

import gymnasium as gym
import h5py
import numpy as np
from gymnasium import spaces

root, episodes = sys.argv[1], int(sys.argv[2])
os.environ["MINARI_DATASETS_PATH"] = root
import minari  # noqa: E402  (reads MINARI_DATASETS_PATH at import)
from minari import DataCollector  # noqa: E402


class PointReach(gym.Env):
    """A point that moves 0.1 per unit action in the plane, goals drawn in [-1, 1]^2."""

    def __init__(self):
        box = lambda n: spaces.Box(-2.0, 2.0, (n,), np.float64)
        self.observation_space = spaces.Dict(
            {"observation": box(4), "achieved_goal": box(2), "desired_goal": box(2)}
        )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.p = self.np_random.uniform(-1, 1, 2)
        self.v = np.zeros(2)
        self.g = self.np_random.uniform(-1, 1, 2)
        self.t = 0
        return self._obs(), {}

    def _obs(self):
        return {
            "observation": np.concatenate([self.p, self.v]),
            "achieved_goal": self.p.copy(),
            "desired_goal": self.g.copy(),
        }

    def step(self, action):
        self.v = 0.1 * np.clip(action, -1, 1).astype(np.float64)
        self.p = np.clip(self.p + self.v, -1.5, 1.5)
        self.t += 1
        reached = bool(np.linalg.norm(self.p - self.g) < 0.1)
        return self._obs(), 0.0 if reached else -1.0, reached, self.t >= 30, {}


env = DataCollector(PointReach())
rng = np.random.default_rng(0)
for episode in range(episodes):
    obs, _ = env.reset(seed=episode)
    while True:
        push = 5.0 * (obs["desired_goal"] - obs["achieved_goal"]) + rng.normal(0, 0.5, 2)
        obs, _, terminated, truncated, _ = env.step(np.clip(push, -1, 1).astype(np.float32))
        if terminated or truncated:
            break
dataset = env.create_dataset(dataset_id="point/reach-v0", algorithm_name="noisy")
main = os.path.join(root, "point", "reach-v0", "data", "main_data.hdf5")

# The reference: the same transitions as one row each.
keys = {k: [] for k in ["observations", "next_observations", "actions", "rewards",
                        "terminals", "timeouts", "achieved_goals", "desired_goals"]}
with h5py.File(main, "r") as f:
    for name in sorted(f, key=lambda n: int(n.split("_")[1])):
        e = f[name]
        o = e["observations/observation"][()]
        keys["observations"].append(o[:-1])
        keys["next_observations"].append(o[1:])
        keys["actions"].append(e["actions"][()])
        keys["rewards"].append(e["rewards"][()])
        keys["terminals"].append(e["terminations"][()])
        keys["timeouts"].append(e["truncations"][()])
        keys["achieved_goals"].append(e["observations/achieved_goal"][()][1:])
        keys["desired_goals"].append(e["observations/desired_goal"][()][:-1])
np.savez(os.path.join(root, "reach.npz"), **{k: np.concatenate(v) for k, v in keys.items()})


def damaged(name, expected, damage):
    """A copy of the dataset with `damage(file)` applied."""
    folder = os.path.join(root, f"bad-{name}", "data")
    os.makedirs(folder)
    shutil.copy(main, folder)
    with h5py.File(os.path.join(folder, "main_data.hdf5"), "r+") as f:
        damage(f["episode_1"])
    with open(os.path.join(root, f"bad-{name}", "expected.txt"), "w") as out:
        out.write(expected)


def replace(group, key, values):
    del group[key]
    group[key] = values


damaged("missing-rewards", "episode_1/rewards: missing from the episode", lambda e: e.__delitem__("rewards"))
damaged("ragged-actions", "episode_1/actions: has",
        lambda e: replace(e, "actions", e["actions"][()][:-1]))
damaged("text-actions", "episode_1/actions: holds",
        lambda e: replace(e, "actions", np.array([b"x"] * len(e["actions"]))))
damaged("no-end", "episode_1/terminations: the episode has no end",
        lambda e: (replace(e, "terminations", np.zeros(len(e["actions"]), bool)),
                   replace(e, "truncations", np.zeros(len(e["actions"]), bool))))



def huge(e):
    """A chunked dataset declaring 2e12 values with nothing stored."""
    del e["actions"]
    e.create_dataset("actions", shape=(10**12, 2), dtype="f4", chunks=(1024, 2))


damaged("huge-actions", "episode_1/actions: declares shape [1000000000000, 2] over 0 stored bytes", huge)


def poison(e):
    o = e["observations/observation"][()]
    o[2, 1] = np.nan
    replace(e, "observations/observation", o)


damaged("nan", "observations: episode 1, step 2: NaN is not finite", poison)
print(dataset.total_episodes, dataset.total_steps)

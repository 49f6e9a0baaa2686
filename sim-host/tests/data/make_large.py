"""Writes a large goal-reaching log for the import benchmark (sim-host/measure-import.sh).

    python make_large.py DIR EPISODES STEPS

DIR/large.npz (D4RL-style keys) and DIR/large/data/main_data.hdf5 (Minari's episode-group
layout, written with h5py) hold the same EPISODES x STEPS transitions of a noisy point
reaching random goals in 3-D: observation 6 (position, velocity), goal 3, action 3.
"""
import json
import os
import sys

import h5py
import numpy as np

out, episodes, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
rng = np.random.default_rng(0)
goal = rng.uniform(-0.15, 0.15, (episodes, 1, 3)).astype(np.float32)
actions = np.clip(rng.normal(0, 0.6, (episodes, steps, 3)), -1, 1).astype(np.float32)
start = rng.uniform(-0.15, 0.15, (episodes, 1, 3)).astype(np.float32)
position = np.concatenate([start, start + 0.05 * np.cumsum(actions, axis=1)], axis=1)
velocity = np.concatenate([np.zeros_like(start), 0.05 * actions / 0.04], axis=1)
observations = np.concatenate([position, velocity], axis=2)  # (E, T + 1, 6)
rewards = np.full((episodes, steps), -1.0, np.float32)
ends = np.zeros((episodes, steps), bool)
ends[:, -1] = True

os.makedirs(out, exist_ok=True)
np.savez(
    os.path.join(out, "large.npz"),
    observations=observations[:, :-1].reshape(-1, 6),
    next_observations=observations[:, 1:].reshape(-1, 6),
    actions=actions.reshape(-1, 3),
    rewards=rewards.reshape(-1),
    terminals=np.zeros(episodes * steps, bool),
    timeouts=ends.reshape(-1),
    achieved_goals=position[:, 1:].reshape(-1, 3),
    desired_goals=np.repeat(goal, steps, axis=1).reshape(-1, 3),
)
data = os.path.join(out, "large", "data")
os.makedirs(data, exist_ok=True)
with h5py.File(os.path.join(data, "main_data.hdf5"), "w") as f:
    for e in range(episodes):
        g = f.create_group(f"episode_{e}")
        o = g.create_group("observations")
        o["observation"] = observations[e].astype(np.float64)
        o["achieved_goal"] = position[e].astype(np.float64)
        o["desired_goal"] = np.repeat(goal[e], steps + 1, axis=0).astype(np.float64)
        g["actions"] = actions[e]
        g["rewards"] = rewards[e].astype(np.float64)
        g["terminations"] = np.zeros(steps, bool)
        g["truncations"] = ends[e]
with open(os.path.join(data, "metadata.json"), "w") as f:
    json.dump({"dataset_id": "large/point-v0", "algorithm_name": "noisy"}, f)

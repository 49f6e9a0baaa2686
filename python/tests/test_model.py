"""microvalue.Model: the runtime's controllers from Python, answering as `microvalue act`."""
import json
import os
import subprocess

import numpy as np
import pytest

import microvalue
from conftest import run_cli, states


def act_cli(script, blob, requests, reward="dense"):
    """The answers of `microvalue act` to `requests`, one JSON line each."""
    text = "".join(json.dumps(r) + "\n" for r in requests)
    done = subprocess.run([script, "act", "--model", str(blob), "--reward", reward],
                          input=text, capture_output=True, text=True, check=True)
    answers = [json.loads(line) for line in done.stdout.splitlines()]
    assert len(answers) == len(requests), done.stdout
    return answers


def test_widths_table_and_info_describe_the_blob(wvf_blob):
    model = microvalue.Model(wvf_blob)
    assert (model.observation_dim, model.goal_dim, model.action_dim) == (4, 2, 2)
    table = model.action_table
    assert table.shape == (9, 2) and table.dtype == np.float32
    info = model.info()
    assert info["dims"] == [4, 2, 2]
    assert info["goal_in_observation"] == [0, 1]
    assert [n["name"] for n in info["networks"]]


def test_act_answers_as_the_command_line_does(script, wvf_blob):
    model = microvalue.Model(wvf_blob)
    observations, goals = states(20)
    requests = [{"observation": o.tolist(), "goal": g.tolist()} for o, g in zip(observations, goals)]
    for answer, (o, g) in zip(act_cli(script, wvf_blob, requests), zip(observations, goals)):
        index, action, value = model.act(o, goal=g)
        # The same controller on the same float32 inputs: the same choice, bit for bit.
        assert index == answer["index"]
        assert action.tolist() == answer["action"]
        assert value == np.float32(answer["value"])
        assert np.array_equal(action, model.action_table[index])


def test_inputs_of_any_float_type_and_sequences_are_accepted(wvf_blob):
    model = microvalue.Model(wvf_blob)
    o, g = states(1)
    first = model.act(o[0], goal=g[0])
    for observation, goal in [(o[0].astype(np.float64), g[0].tolist()), (list(map(float, o[0])), tuple(g[0]))]:
        again = model.act(observation, goal=goal)
        assert again[0] == first[0] and again[2] == first[2]


def test_a_blob_from_bytes_is_the_blob_from_its_file(wvf_blob):
    o, g = states(1)
    from_file = microvalue.Model(wvf_blob).act(o[0], goal=g[0])
    from_bytes = microvalue.Model(wvf_blob.read_bytes()).act(o[0], goal=g[0])
    assert from_file[0] == from_bytes[0] and from_file[2] == from_bytes[2]


def test_run_gives_each_network_output_of_its_width(wvf_blob):
    model = microvalue.Model(wvf_blob)
    for net in model.info()["networks"]:
        inputs = [np.linspace(-1, 1, width, dtype=np.float32) for width in net["inputs"]]
        outputs = model.run(net["name"], inputs)
        assert [len(out) for out in outputs] == net["outputs"]
        assert all(np.isfinite(out).all() for out in outputs)
        # The runtime is deterministic: the same inputs give the same outputs.
        again = model.run(net["name"], inputs)
        assert all(np.array_equal(a, b) for a, b in zip(outputs, again))


def test_bad_requests_raise_with_the_runtime_message(wvf_blob):
    model = microvalue.Model(wvf_blob)
    o, g = states(1)
    with pytest.raises(microvalue.MicrovalueError, match="the observation has 3 numbers, the model needs 4"):
        model.act(o[0][:3], goal=g[0])
    with pytest.raises(microvalue.MicrovalueError, match="the goal has 3 numbers, the model needs 2"):
        model.act(o[0], goal=[0.0, 0.0, 0.0])
    with pytest.raises(microvalue.MicrovalueError, match="exactly one of"):
        model.act(o[0])
    with pytest.raises(microvalue.MicrovalueError, match="task"):
        model.act(o[0], task="A|")
    with pytest.raises(microvalue.MicrovalueError, match="network"):
        model.run("no such network", [])
    # A refused request leaves the model working.
    assert model.act(o[0], goal=g[0])[0] in range(9)


def test_a_damaged_or_foreign_blob_is_refused_on_load(wvf_blob, tmp_path):
    blob = bytearray(wvf_blob.read_bytes())
    blob[len(blob) // 2] ^= 0x40
    with pytest.raises(microvalue.MicrovalueError, match="damaged: CRC-32"):
        microvalue.Model(bytes(blob))
    with pytest.raises(microvalue.MicrovalueError, match="not a valid model blob"):
        microvalue.Model(b"not a blob")
    with pytest.raises(FileNotFoundError):
        microvalue.Model(tmp_path / "missing.mvb")
    with pytest.raises(microvalue.MicrovalueError, match="reward"):
        microvalue.Model(wvf_blob, reward="shaped")


def test_dvf_acts_as_the_command_line_with_every_reward(script, dvf_blob):
    observations, goals = states(6, seed=1)
    for reward in ["dense", "sparse", "learned"]:
        model = microvalue.Model(dvf_blob, reward=reward)
        # One episode: the first request resets, the DVF remembers the ones after it.
        requests = [{"observation": o.tolist(), "goal": goals[0].tolist(), "seed": t, "reset": t == 0}
                    for t, o in enumerate(observations)]
        for t, answer in enumerate(act_cli(script, dvf_blob, requests, reward)):
            index, _, value = model.act(observations[t], goal=goals[0], seed=t, reset=t == 0)
            assert (index, value) == (answer["index"], np.float32(answer["value"])), reward


def test_without_seeds_a_dvf_draws_the_step_numbers_as_the_command_line_does(script, dvf_blob):
    observations, goals = states(6, seed=2)
    model = microvalue.Model(dvf_blob)
    requests = [{"observation": o.tolist(), "goal": goals[0].tolist(), "reset": t in (0, 3)}
                for t, o in enumerate(observations)]
    for t, answer in enumerate(act_cli(script, dvf_blob, requests)):
        index, _, value = model.act(observations[t], goal=goals[0], reset=t in (0, 3))
        assert (index, value) == (answer["index"], np.float32(answer["value"])), t


def test_a_model_made_before_a_fork_refuses_to_act_in_the_child(wvf_blob):
    model = microvalue.Model(wvf_blob)
    o, g = states(1)
    read, write = os.pipe()
    child = os.fork()
    if child == 0:
        try:
            model.act(o[0], goal=g[0])
            os.write(write, b"acted")
        except RuntimeError as error:
            os.write(write, b"refused: " + str(error).encode())
        finally:
            os._exit(0)
    os.close(write)
    said = os.read(read, 1000).decode()
    os.waitpid(child, 0)
    assert said.startswith("refused: ") and "fork" in said, said
    # The parent's controller thread is untouched.
    assert model.act(o[0], goal=g[0])[0] in range(9)


def test_dvf_sampler_noise_follows_the_seed(dvf_blob):
    model = microvalue.Model(dvf_blob)
    o, g = states(1)
    values = {model.act(o[0], goal=g[0], seed=s, reset=True)[2] for s in range(8)}
    repeat = {model.act(o[0], goal=g[0], seed=s, reset=True)[2] for s in range(8)}
    assert values == repeat
    # Eight seeds draw eight sets of futures: their values are not all equal.
    assert len(values) > 1


def test_learned_reward_needs_the_reward_network(dvf_blob, planar):
    bare = planar["root"] / "dvf-bare.mvb"
    run_cli("export", "--checkpoint", planar["root"] / "dvf", "--mode", "f32", "--calibration",
            planar["data"], "--samples", 2, "--sampler-steps", 2, "--out", bare)
    with pytest.raises(microvalue.MicrovalueError, match="no learned reward network"):
        microvalue.Model(bare, reward="learned")
    o, g = states(1)
    assert microvalue.Model(bare, reward="sparse").act(o[0], goal=g[0])[0] in range(9)

"""What the package's tests share: data of the planar puck task (observation 4, goal 2, 9
actions) collected, imported and learned from once per session through the package itself,
and the ``microvalue`` script the package installed."""
import os
import subprocess
import sys
import sysconfig

import numpy as np
import pytest

import microvalue

HERE = os.path.dirname(os.path.abspath(__file__))
MAKE_MINARI = os.path.join(HERE, "..", "..", "sim-host", "tests", "data", "make_minari.py")


def run_cli(*args):
    """Runs the command line in process; a failure fails the test with its status."""
    status = microvalue.cli([str(a) for a in args])
    assert status == 0, f"microvalue {' '.join(map(str, args))}: exit status {status}"


@pytest.fixture(scope="session")
def script():
    """The ``microvalue`` command the package installed."""
    path = os.path.join(sysconfig.get_path("scripts"), "microvalue")
    assert os.path.exists(path), path
    return path


@pytest.fixture(scope="session")
def planar(tmp_path_factory):
    """Planar data (300 episodes) as the simulation wrote it and as ``import_npz`` read it."""
    root = tmp_path_factory.mktemp("planar")
    collected, npz, data = root / "collected.mvd", root / "planar.npz", root / "planar.mvd"
    run_cli("planar", "collect", "--episodes", 300, "--seed", 0, "--out", collected,
            "--npz", npz)
    dataset = microvalue.import_npz(npz, success_distance=0.05, goal_in_observation=[0, 1],
                                    out=data)
    return {"root": root, "npz": npz, "data": data, "dataset": dataset}


@pytest.fixture(scope="session")
def wvf_blob(planar):
    """A discrete-BCQ WVF trained briefly on the planar data, exported in w8a8."""
    root = planar["root"]
    run_cli("train", "wvf", "--algo", "bcq", "--data", planar["data"], "--out", root / "wvf",
            "--steps", 1000, "--batch", 128, "--quiet")
    blob = root / "wvf-w8a8.mvb"
    run_cli("export", "--checkpoint", root / "wvf", "--mode", "w8a8", "--calibration",
            planar["data"], "--out", blob)
    return blob


@pytest.fixture(scope="session")
def dvf_blob(planar):
    """A small DVF (2 futures, 2 sampler steps) with its learned reward, exported in f32."""
    root = planar["root"]
    run_cli("train", "dvf", "--data", planar["data"], "--out", root / "dvf", "--steps", 200,
            "--batch", 32, "--hidden", 16, "--quiet")
    blob = root / "dvf-f32.mvb"
    run_cli("export", "--checkpoint", root / "dvf", "--mode", "f32", "--calibration",
            planar["data"], "--samples", 2, "--sampler-steps", 2, "--learned-reward",
            "--out", blob)
    return blob


@pytest.fixture(scope="session")
def minari_root(tmp_path_factory):
    """A Minari dataset (point/reach-v0, 40 episodes) written by Minari's DataCollector."""
    root = tmp_path_factory.mktemp("minari")
    subprocess.run([sys.executable, MAKE_MINARI, str(root), "40"], check=True)
    return root


def states(count, seed=0):
    """Planar observations and goals inside the walls."""
    rng = np.random.default_rng(seed)
    observations = np.concatenate(
        [rng.uniform(-0.4, 0.4, (count, 2)), rng.uniform(-0.2, 0.2, (count, 2))], axis=1)
    return observations.astype(np.float32), rng.uniform(-0.4, 0.4, (count, 2)).astype(np.float32)


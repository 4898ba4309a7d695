"""Shared fixtures: the `arcade-cli` binary and small datasets made with it."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """Path of the `arcade-cli` binary: $ARCADE_CLI, else a debug build of this checkout."""
    exe = os.environ.get("ARCADE_CLI")
    if exe:
        return exe
    subprocess.run(["cargo", "build", "-q", "-p", "arcade-cli"], cwd=ROOT, check=True)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    return str(target / "debug" / "arcade-cli")


def make_demos(cli, out_dir, seeds, task="pick_and_place"):
    """Runs `arcade-cli demo` for each seed (in parallel); returns the files in seed order."""
    out_dir = pathlib.Path(out_dir)
    paths = [out_dir / f"{task}-{s}.mcap" for s in seeds]
    procs = [
        subprocess.Popen(
            [cli, "demo", "--task", task, "--seed", str(s), "-o", str(p)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for s, p in zip(seeds, paths)
    ]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    return paths


@pytest.fixture(scope="session")
def demo_file(cli, tmp_path_factory):
    """One built-in pick-and-place demonstration (AR, seed 3), written by the CLI."""
    return make_demos(cli, tmp_path_factory.mktemp("demo"), [3])[0]


@pytest.fixture(scope="session")
def bc_dataset(cli, tmp_path_factory):
    """20 pick-and-place demonstrations (seeds 0..19) merged into one dataset file."""
    import arcade

    d = tmp_path_factory.mktemp("bc")
    files = make_demos(cli, d, list(range(20)))
    episodes = []
    for i, f in enumerate(files):
        (demo,) = arcade.load_dataset(f).to_native()
        meta = demo.meta
        meta["id"] = f"demo-{i}"
        meta["role"] = "original" if i == 0 else "scaled"
        episodes.append(
            arcade.Demonstration(
                meta,
                demo.joint_names,
                demo.times_s,
                demo.joints,
                demo.ee_poses,
                demo.gripper_closed,
                demo.finger_opening_m,
            )
        )
    first = arcade.load_dataset(files[0])
    path = d / "bc.mcap"
    arcade.write_dataset(path, episodes, meta={**first.meta, "seed": None}, urdf=first.urdf)
    return path

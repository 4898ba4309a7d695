"""`arcade.generate` and `arcade.scale`: the native jobs from Python, checked against the files
they write (read back with the package's own loader) and their errors."""

import pytest

import arcade


def test_generate_writes_the_reported_candidates(tmp_path, demo_file):
    out = tmp_path / "cand.mcap"
    report = arcade.generate(demo_file, out, 3, seed=2)
    assert report["tried"] == 3
    ds = arcade.load_dataset(out)
    # The demonstration first (role original), then one episode per planned candidate.
    assert ds.episode_meta[0]["role"] == "original"
    assert len(ds.episode_meta) - 1 == report["planned"] >= 1
    for m in ds.episode_meta[1:]:
        assert m["source"] == "generated" and m["seed"] == 2
    assert report["phases"]["plan_s"] >= 0.0


def test_scale_from_python_equals_a_second_run(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    ra = arcade.scale(a, beta=1.05, task="reach", target=2, review_count=5)
    rb = arcade.scale(b, beta=1.05, task="reach", target=2, review_count=5)
    assert ra["report"]["progress"]["kept"] == rb["report"]["progress"]["kept"] == 2
    assert ra["report"]["stop"] == "target"
    assert "rule-based reviewer" in ra["accepted_desc"]
    da, db = arcade.load_dataset(a), arcade.load_dataset(b)
    assert list(da.roles) == list(db.roles)
    assert (da.joints == db.joints).all()
    assert list(da.roles).count("scaled") == 2


def test_bad_requests_raise_specific_errors(tmp_path, demo_file):
    with pytest.raises(arcade.InputError, match="beta"):
        arcade.scale(tmp_path / "x.mcap", beta=0.0)
    with pytest.raises(arcade.FileError):
        arcade.generate(tmp_path / "missing.mcap", tmp_path / "c.mcap")
    with pytest.raises(arcade.InputError, match="at least 1"):
        arcade.generate(demo_file, tmp_path / "c.mcap", 0)
    assert not (tmp_path / "x.mcap").exists() and not (tmp_path / "c.mcap").exists()


def test_the_arcade_command_dispatches_export(tmp_path, demo_file):
    import h5py

    from arcade.cli import main

    out = tmp_path / "demo.hdf5"
    assert main(["export", str(demo_file), "--format", "robomimic", "-o", str(out)]) == 0
    with h5py.File(out) as f:
        assert f["data"].attrs["total"] == f["data/demo_0"].attrs["num_samples"] > 0
    assert main(["juggle"]) == 2

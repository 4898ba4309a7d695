"""The BC trainer and the GaussianMLP: a short real run on 20 CLI demonstrations."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import arcade
from arcade.policy import GaussianMLP
from arcade.train import TrainConfig, main, make_config, train


@pytest.fixture(scope="module")
def run(bc_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    config = TrainConfig(
        data=str(bc_dataset),
        out=str(out),
        epochs=25,
        val_fraction=0.15,
        seed=0,
        checkpoint_every=10,
        progress=False,
        tensorboard=False,
    )
    return train(config)


def test_validation_loss_falls_and_files_are_written(run):
    h = run.history
    assert len(h) == 25 and run.epochs_run == 25
    assert h[-1]["val_loss"] < h[0]["val_loss"] - 0.2, (h[0], h[-1])
    assert h[-1]["train_loss"] < h[0]["train_loss"]
    assert h[-1]["val_nmse"] < h[0]["val_nmse"]
    for name in ("best.pt", "last.pt", "config.json", "metrics.jsonl"):
        assert (run.out / name).exists(), name
    lines = (run.out / "metrics.jsonl").read_text().splitlines()
    assert len(lines) == 25 and json.loads(lines[-1])["epoch"] == 25
    assert json.loads((run.out / "config.json").read_text())["epochs"] == 25
    assert run.best_val_loss == pytest.approx(min(r["val_loss"] for r in h))


def test_policy_reproduces_demonstrated_actions_better_than_untrained(run, bc_dataset):
    ds = arcade.load_dataset(bc_dataset)
    ckpt = torch.load(run.out / "best.pt", weights_only=True)
    val = ckpt["data"]["val_episodes"]
    assert val and set(val).isdisjoint(ckpt["data"]["train_episodes"])
    ep = ds[val[0]]  # a held-out demonstration
    trained = run.policy.act(ep.states, deterministic=True)
    torch.manual_seed(123)
    untrained = GaussianMLP(ds.state_dim, ds.state_dim)
    untrained.load_state_dict(
        {
            **untrained.state_dict(),
            **{k: v for k, v in run.policy.state_dict().items() if "_mean" in k or "_std" in k},
        }
    )
    raw = untrained.act(ep.states, deterministic=True)
    # The joint deltas (the gripper column is an impulse at the grasp and the release).
    err_trained = np.mean((trained - ep.actions)[:, :7] ** 2)
    err_untrained = np.mean((raw - ep.actions)[:, :7] ** 2)
    err_zero = np.mean(ep.actions[:, :7] ** 2)
    print(
        f"joint-delta MSE: trained {err_trained:.3e}, untrained {err_untrained:.3e}, "
        f"zero action {err_zero:.3e}"
    )
    # The demos carry simulated tracking noise, so even the best policy keeps part of the error
    # (averaging the other demos step by step gets 0.73 of the zero-action error).
    assert err_trained < 0.75 * err_untrained, (err_trained, err_untrained)
    assert err_trained < 0.75 * err_zero, (err_trained, err_zero)


def test_checkpoint_round_trip_and_sampling(run, tmp_path):
    policy = GaussianMLP.load(run.out / "best.pt")
    s = np.random.default_rng(0).normal(size=(16, 8))
    np.testing.assert_array_equal(
        policy.act(s, deterministic=True), run.policy.act(s, deterministic=True)
    )
    policy.save(tmp_path / "p.pt")
    again = GaussianMLP.load(tmp_path / "p.pt")
    np.testing.assert_array_equal(
        again.act(s[0], deterministic=True), policy.act(s[0], deterministic=True)
    )
    g1, g2 = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    a1, a2 = policy.act(s, generator=g1), policy.act(s, generator=g2)
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, policy.act(s, deterministic=True))
    t = policy.act(torch.zeros(8))
    assert isinstance(t, torch.Tensor) and t.shape == (8,)
    assert policy.config["state_names"][-1] == "gripper_closed"
    with pytest.raises(arcade.InputError, match="shape"):
        policy.act(np.zeros(5))
    with pytest.raises(arcade.InputError, match="non-finite"):
        policy.act(np.full(8, np.nan))
    with pytest.raises(arcade.FileError):
        GaussianMLP.load(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(arcade.FileError):
        GaussianMLP.load(tmp_path / "junk.pt")


def test_resume_from_a_periodic_checkpoint_matches_an_uninterrupted_run(bc_dataset, tmp_path):
    base = {
        "data": str(bc_dataset),
        "hidden": [32],
        "progress": False,
        "tensorboard": False,
        "seed": 4,
        "epochs": 4,
        "checkpoint_every": 2,
    }
    full = train(TrainConfig(**base, out=str(tmp_path / "full")))
    periodic = sorted(p.name for p in (tmp_path / "full" / "checkpoints").iterdir())
    assert periodic == ["epoch_0002.pt", "epoch_0004.pt"]
    # Resume the same run from its epoch-2 checkpoint, in a new directory.
    resumed = train(
        TrainConfig(**base, out=str(tmp_path / "resumed")),
        resume=tmp_path / "full" / "checkpoints" / "epoch_0002.pt",
    )
    assert [r["epoch"] for r in resumed.history] == [1, 2, 3, 4]
    end_full = torch.load(tmp_path / "full" / "last.pt", weights_only=True)["policy"]["state_dict"]
    end_resumed = torch.load(tmp_path / "resumed" / "last.pt", weights_only=True)["policy"][
        "state_dict"
    ]
    for k in end_full:
        torch.testing.assert_close(end_resumed[k], end_full[k], rtol=1e-5, atol=1e-6)
    assert resumed.history[-1]["train_loss"] == pytest.approx(
        full.history[-1]["train_loss"], rel=1e-5
    )


def test_cli_with_config_file_and_overrides(bc_dataset, tmp_path, capsys):
    cfg = tmp_path / "train.toml"
    cfg.write_text("[train]\nepochs = 50\nhidden = [16]\nseed = 1\nprogress = false\n")
    out = tmp_path / "cli"
    rc = main(
        [
            "--data",
            str(bc_dataset),
            "--out",
            str(out),
            "--config",
            str(cfg),
            "--epochs",
            "2",
            "--no-tensorboard",
        ]
    )
    assert rc == 0
    assert "trained 2 epochs" in capsys.readouterr().out
    resolved = json.loads((out / "config.json").read_text())
    assert resolved["epochs"] == 2 and resolved["hidden"] == [16] and resolved["seed"] == 1
    # --resume picks up OUT/last.pt; with the target reached it trains no more epochs.
    assert (
        main(
            [
                "--data",
                str(bc_dataset),
                "--out",
                str(out),
                "--config",
                str(cfg),
                "--epochs",
                "3",
                "--resume",
                "--no-tensorboard",
            ]
        )
        == 0
    )
    assert torch.load(out / "last.pt", weights_only=True)["epoch"] == 3
    jcfg = tmp_path / "train.json"
    jcfg.write_text(json.dumps({"epochs": 1, "hidden": [8], "progress": False}))
    assert make_config({"data": "x", "out": "y"}, str(jcfg)).hidden == [8]


def test_bad_training_inputs(bc_dataset, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("epochs = 3\nlearning_rate = 3\n")
    with pytest.raises(arcade.InputError, match="unknown setting"):
        make_config({}, str(bad))
    bad.write_text("epochs = [\n")
    with pytest.raises(arcade.InputError, match="malformed TOML"):
        make_config({}, str(bad))
    assert main(["--data", str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "o")]) == 2
    assert "missing.mcap" in capsys.readouterr().err
    assert main(["--data", str(bc_dataset), "--out", str(tmp_path / "o"), "--epochs", "0"]) == 2
    assert "epochs must be >= 1" in capsys.readouterr().err
    if not torch.cuda.is_available():
        with pytest.raises(arcade.InputError, match="CUDA is not available"):
            train(TrainConfig(data=str(bc_dataset), out=str(tmp_path / "o"), device="cuda"))
    GaussianMLP(8, 8).save(tmp_path / "p.pt")
    with pytest.raises(arcade.InputError, match="policy only"):
        train(
            TrainConfig(
                data=str(bc_dataset),
                out=str(tmp_path / "o2"),
                epochs=1,
                progress=False,
                tensorboard=False,
            ),
            resume=tmp_path / "p.pt",
        )

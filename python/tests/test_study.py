"""The study end to end in --quick mode (generation, training, rollouts, statistics, plot,
tables), its resumption and its refusal to mix settings."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("arcade.sim", exc_type=ImportError)
pytest.importorskip("statsmodels")
pytest.importorskip("matplotlib")

from arcade import study

POLICY_IDS = [p[0] for p in study.POLICIES]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "quick"
    assert study.main(["--quick", "--out", str(out), "--quiet"]) == 0
    return out


def test_quick_study_writes_every_number(quick):
    res = json.loads((quick / "results.json").read_text())
    cfg = res["config"]
    assert cfg["quick"] and cfg["beta"] == 0.95
    n = cfg["rollouts"]
    assert res["rollout_seeds"] == [cfg["rollout_seed0"] + k for k in range(n)]
    assert set(res["tce"]) == set(study.TCE_TASKS)
    for task, per in res["tce"].items():
        assert list(per) == POLICY_IDS
        for pid, r in per.items():
            assert len(r["values_m"]) == n and r["seeds"] == res["rollout_seeds"]
            assert all(v >= 0 for v in r["values_m"])
            # The summary is the summary of the per-rollout values.
            assert r["mean_m"] == pytest.approx(sum(r["values_m"]) / n)
            assert len(r["noise_sweep_mean_m"]) == len(cfg["noise_sweep"])
            expected = 1 if pid.endswith("_1") else None
            if expected is not None:
                assert r["demos"] == 1
            else:
                assert 1 <= r["demos"] <= cfg["target"]
        st = res["statistics"][task]
        if st["anova"] is not None:
            effects = [row["effect"] for row in st["anova"]]
            assert effects == ["method", "set size", "method x set size", "residual"]
            assert st["anova"][-1]["df"] == 4 * n - 4
            assert len(st["tukey"]) == 6  # every pair of the four policies
    p = res["pouring"]
    assert p["trials"] == n and len(p["per_trial"]) == n
    assert p["success_rate"] == pytest.approx(sum(p["per_trial"]) / n)
    for key in ("reach/ar", "reach/kinesthetic", "pouring/ar"):
        g = res["generation"][key]
        assert g["beta"] == 0.95 and g["tried"] >= g["kept"] >= 1
    md = (quick / "results.md").read_text()
    assert "| Push | ARCADE (Xi_scale) |" in md and "Tukey" in md and "Pouring-Water" in md
    assert (quick / "study_tce.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_quick_study_resumes_and_refuses_other_settings(quick, capsys):
    before = json.loads((quick / "results.json").read_text())
    assert study.main(["--quick", "--out", str(quick)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("done before") == 33
    after = json.loads((quick / "results.json").read_text())
    assert after["tce"] == before["tce"] and after["statistics"] == before["statistics"]
    assert study.main(["--quick", "--out", str(quick), "--rollouts", "4", "--quiet"]) == 2
    assert "other settings" in capsys.readouterr().err


def test_bad_settings_are_errors(tmp_path, capsys):
    assert study.main(["--quick", "--out", str(tmp_path / "x"), "--tasks", "fly"]) == 2
    assert "unknown study task" in capsys.readouterr().err
    assert study.main(["--quick", "--out", str(tmp_path / "y"), "--beta", "-1"]) == 2

"""arcade.review: the browser review's server API from Python, and the rule-based reviewer."""

import json
import subprocess
import threading
import urllib.error
import urllib.request

import numpy as np
import pytest

import arcade
from arcade import review as rv


@pytest.fixture(scope="module")
def files(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("review")
    demo, cands = d / "demo.mcap", d / "candidates.mcap"
    subprocess.run([cli, "demo", "--task", "reach", "--seed", "2", "-o", demo], check=True)
    subprocess.run(
        [cli, "generate", demo, "-n", "4", "--seed", "5", "-o", cands],
        check=True,
        capture_output=True,
    )
    return demo, cands


def with_bad_candidates(cands, out):
    """The candidates plus two bad ones: a joint jump and a detour of the end effector."""
    data = arcade.load_dataset(cands)
    # Candidates only: without the demonstration (role original) `generate` writes first.
    natives = [e for e in data.to_native() if e.meta["role"] != "original"]
    base = natives[0]
    joints = np.array(base.joints)
    mid = len(joints) // 2
    joints[mid, 0] += 0.5
    ee = np.array(base.ee_poses)
    detour = ee.copy()
    n = len(ee)
    detour[n // 4 : 3 * n // 4, 2, 3] += 0.25
    extra = []
    for suffix, j, p in [("jump", joints, ee), ("detour", np.array(base.joints), detour)]:
        meta = dict(base.meta)
        meta["id"] = f"{meta['id']}-{suffix}"
        extra.append(
            arcade.Demonstration(
                meta,
                base.joint_names,
                base.times_s,
                j,
                p,
                base.gripper_closed,
                base.finger_opening_m,
            )
        )
    arcade.write_dataset(out, natives + extra, meta=data.meta, urdf=data.urdf)
    return [e.meta["id"] for e in natives + extra]


def test_auto_review_rejects_with_reasons_and_writes_the_accepted(files, tmp_path):
    demo, cands = files
    mixed = tmp_path / "mixed.mcap"
    ids = with_bad_candidates(cands, mixed)
    out = tmp_path / "auto.mcap"
    report = rv.auto_review(mixed, out, demo)
    verdicts = {v["id"]: v["verdict"] for v in report["verdicts"]}
    assert list(verdicts) == ids
    jump, detour = verdicts[ids[-2]], verdicts[ids[-1]]
    assert not jump["accepted"]
    assert any("a joint jumps" in r for r in jump["reasons"]), jump["reasons"]
    assert not detour["accepted"]
    assert any("departs from the demo" in r for r in detour["reasons"]), detour["reasons"]
    accepted = [i for i in ids if verdicts[i]["accepted"]]
    assert report["accepted"] == len(accepted) >= 1
    written = arcade.load_dataset(out)
    assert [e.meta["id"] for e in written.episodes][1:] == accepted
    assert written.episodes[0].meta["role"] == "original"
    # A looser jump rule lets the jump through (the threshold is the rule's, not fixed).
    loose = rv.auto_review(mixed, tmp_path / "loose.mcap", demo, joint_step_ratio=20.0)
    jump = {v["id"]: v["verdict"] for v in loose["verdicts"]}[ids[-2]]
    assert not any("a joint jumps" in r for r in jump["reasons"]), jump["reasons"]
    with pytest.raises(TypeError, match="path_ration"):
        rv.auto_review(mixed, out, demo, path_ration=2.0)
    with pytest.raises(arcade.InputError, match="path_ratio"):
        rv.auto_review(mixed, out, demo, path_ratio=-1.0)


def test_arcade_review_auto_command_prints_why(files, tmp_path, capsys):
    demo, cands = files
    mixed = tmp_path / "mixed.mcap"
    ids = with_bad_candidates(cands, mixed)
    out = tmp_path / "auto.mcap"
    from arcade.cli import main

    assert main(["review", str(mixed), "--demo", str(demo), "-o", str(out), "--auto"]) == 0
    lines = capsys.readouterr().out.splitlines()
    jump = next(line for line in lines if ids[-2] in line)
    assert "rejected" in jump and "a joint jumps" in jump, jump
    assert lines[-1].startswith(f"wrote {out}")
    assert main(["review", str(mixed), "-o", str(out), "--auto"]) == 2
    assert "--demo" in capsys.readouterr().err


def request(url, body=None, ctype="application/json"):
    data = (
        None if body is None else (body if isinstance(body, bytes) else json.dumps(body).encode())
    )
    req = urllib.request.Request(url, data=data, method="GET" if data is None else "POST")
    if data is not None:
        req.add_header("Content-Type", ctype)
    try:
        with urllib.request.urlopen(req, timeout=20) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_review_server_from_python(files, tmp_path):
    demo, cands = files
    out = tmp_path / "accepted.mcap"
    urls, result = [], {}

    def run():
        result["report"] = rv.review(cands, out, demo, on_url=urls.append)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    for _ in range(200):
        if urls:
            break
        t.join(0.05)
    (url,) = urls
    status, session = request(url + "api/session")
    assert status == 200
    assert session["counts"] == {"total": 4, "decided": 0, "accepted": 0}
    assert "table" in [o["name"] for o in session["scene"]["objects"]]
    status, cand = request(url + "api/candidates/1")
    assert status == 200 and len(cand["poses"]) == len(cand["times_s"])
    # Malformed requests are refused and change nothing.
    assert request(url + "api/decision", b"{bad json")[0] == 400
    assert request(url + "api/decision", {"index": 9, "decision": "accepted"})[0] == 404
    assert request(url + "api/decision", {"index": 0, "decision": "yes"})[0] == 400
    assert (
        request(url + "api/decision", {"index": 0, "decision": "accepted"}, "text/plain")[0] == 415
    )
    assert request(url + "api/finish", {})[0] == 409
    assert request(url + "../../etc/passwd")[0] == 404
    for i, d in enumerate(["rejected", "accepted", "accepted", "rejected"]):
        status, v = request(url + "api/decision", {"index": i, "decision": d})
        assert status == 200, v
    status, v = request(url + "api/finish", {})
    assert status == 200, v
    t.join(20)
    assert not t.is_alive()
    assert result["report"]["accepted"] == 2
    ids = [
        e.meta["id"] for e in arcade.load_dataset(cands).episodes if e.meta["role"] != "original"
    ]
    written = arcade.load_dataset(out)
    assert [e.meta["id"] for e in written.episodes][1:] == [ids[1], ids[2]]
    assert all(e.meta["role"] == "accepted" for e in written.episodes[1:])


def test_review_refuses_remote_addresses_without_the_flag(files, tmp_path):
    demo, cands = files
    with pytest.raises(arcade.InputError, match="--allow-remote"):
        rv.review(cands, tmp_path / "a.mcap", demo, host="0.0.0.0", on_url=None)
    with pytest.raises(arcade.InputError, match="not an IP address"):
        rv.review(cands, tmp_path / "a.mcap", demo, host="localhost:80", on_url=None)

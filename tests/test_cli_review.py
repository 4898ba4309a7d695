"""`arcade-cli review` end to end, without a browser: Ctrl-C with decisions pending keeps them
and writes nothing, reopening resumes, Ctrl-C with all decided writes the output; `--auto` prints
why each candidate was rejected; remote addresses need --allow-remote."""

import json
import signal
import subprocess
import urllib.request

import pytest

import arcade


@pytest.fixture(scope="module")
def files(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("cli-review")
    demo, cands = d / "demo.mcap", d / "candidates.mcap"
    subprocess.run([cli, "demo", "--task", "push", "--seed", "4", "-o", demo], check=True)
    subprocess.run(
        [cli, "generate", demo, "-n", "3", "--seed", "1", "-o", cands],
        check=True,
        capture_output=True,
    )
    return demo, cands


def start(cli, demo, cands, out):
    p = subprocess.Popen(
        [cli, "review", cands, "--demo", demo, "-o", out],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    url = p.stdout.readline().strip()
    assert url.startswith("http://127.0.0.1:"), p.stderr.read() if p.poll() is not None else url
    return p, url


def post(url, body):
    req = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(req, timeout=20) as r:
        return json.loads(r.read())


def get(url):
    with urllib.request.urlopen(url, timeout=20) as r:
        return json.loads(r.read())


def stop(p):
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=20)
    return p.returncode, out, err


def test_ctrl_c_keeps_decisions_and_writes_only_when_all_are_decided(cli, files, tmp_path):
    demo, cands = files
    out = tmp_path / "accepted.mcap"
    p, url = start(cli, demo, cands, out)
    post(url + "api/decision", {"index": 2, "decision": "accepted"})
    code, _, err = stop(p)
    assert code == 2, err
    assert "undecided" in err and "resume" in err, err
    assert not out.exists()
    assert (tmp_path / "accepted.mcap.review.json").exists()

    p, url = start(cli, demo, cands, out)
    session = get(url + "api/session")
    assert session["counts"] == {"total": 3, "decided": 1, "accepted": 1}
    assert [c["decision"] for c in session["candidates"]] == [None, None, "accepted"]
    post(url + "api/decision", {"index": 0, "decision": "rejected"})
    post(url + "api/decision", {"index": 1, "decision": "accepted"})
    code, stdout, err = stop(p)
    assert code == 0, err
    assert "2 of 3 candidates accepted" in stdout
    ids = [
        e.meta["id"] for e in arcade.load_dataset(cands).episodes if e.meta["role"] != "original"
    ]
    written = arcade.load_dataset(out)
    assert [e.meta["id"] for e in written.episodes][1:] == [ids[1], ids[2]]
    assert [e.meta["role"] for e in written.episodes] == ["original", "accepted", "accepted"]


def test_auto_prints_why_and_writes_the_accepted(cli, files, tmp_path):
    demo, cands = files
    out = tmp_path / "auto.mcap"
    # A clearance of 30 cm, with no exemption where the demo itself comes as close, cannot be
    # kept on a table-top task: every candidate is rejected as hazardous, and each line says
    # which link came close to what.
    strict = ["--clearance-m", "0.3", "--contact-radius-m", "0", "--contact-window-s", "0"]
    r = subprocess.run(
        [cli, "review", cands, "--demo", demo, "-o", out, "--auto", *strict],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    lines = [line for line in r.stdout.splitlines() if line.startswith("candidate")]
    assert len(lines) == 3
    assert all("rejected: " in line and "hazardous motion" in line for line in lines), lines
    assert "0 of 3" in r.stdout and "fewer than 2 accepted" in r.stderr
    assert len(arcade.load_dataset(out).episodes) == 1
    # The defaults accept these candidates.
    r = subprocess.run(
        [cli, "review", cands, "--demo", demo, "-o", out, "--auto"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    accepted = r.stdout.count(": accepted")
    assert len(arcade.load_dataset(out).episodes) == 1 + accepted


def test_bad_requests_of_the_command(cli, files, tmp_path):
    demo, cands = files
    out = tmp_path / "x.mcap"
    r = subprocess.run(
        [cli, "review", cands, "--demo", demo, "-o", out, "--host", "0.0.0.0"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 2 and "--allow-remote" in r.stderr, r.stderr
    # Candidates without their demonstration (no episode of role original) need --demo.
    data = arcade.load_dataset(cands)
    bare = tmp_path / "bare.mcap"
    arcade.write_dataset(
        bare,
        [e for e in data.to_native() if e.meta["role"] != "original"],
        meta=data.meta,
        urdf=data.urdf,
    )
    r = subprocess.run(
        [cli, "review", bare, "-o", out], capture_output=True, text=True, check=False, timeout=60
    )
    assert r.returncode == 2 and "--demo" in r.stderr, r.stderr
    assert "panicked" not in r.stderr
    missing = tmp_path / "missing.mcap"
    r = subprocess.run(
        [cli, "review", missing, "-o", out], capture_output=True, text=True, check=False
    )
    assert r.returncode == 2 and str(missing) in r.stderr, r.stderr
    r = subprocess.run(
        [cli, "review", cands, "--demo", demo, "-o", cands],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 2 and "candidates file itself" in r.stderr, r.stderr

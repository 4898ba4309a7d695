"""End to end: `arcade-cli collect` driven like the HoloLens app drives it.

The client here is written from the ROS-TCP-Endpoint protocol description (length-prefixed
destination and payload frames, ROS 1 serialisation); the demonstration's end-effector path
is replayed as palm goals at 100 Hz, the terminal keys go to the process's stdin, and the
saved file is read back with the package's reader.
"""

import json
import queue
import re
import socket
import struct
import subprocess
import threading
import time

import numpy as np

import arcade


def frame(dest, payload=b""):
    d = dest.encode()
    return struct.pack("<I", len(d)) + d + struct.pack("<I", len(payload)) + payload


def ros_string(s):
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def quat_xyzw(r):
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    t = np.trace(r)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0] * 4
        q[i] = s / 4
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        q[3] = (r[k, j] - r[j, k]) / s
    return np.array(q) / np.linalg.norm(q)


def ee_pose_goals(seq, pose):
    """relaxed_ik_ros1/EEPoseGoals with one pose from a 4x4 matrix."""
    x, y, z = pose[:3, 3]
    qx, qy, qz, qw = quat_xyzw(pose[:3, :3])
    b = struct.pack("<III", seq, 0, 0) + ros_string("base_link")
    b += struct.pack("<I7d", 1, x, y, z, qx, qy, qz, qw)
    b += struct.pack("<I6d", 1, *([0.0] * 6))
    return b


def recv_exact(s, n):
    b = b""
    while len(b) < n:
        chunk = s.recv(n - len(b))
        if not chunk:
            raise ConnectionError("closed")
        b += chunk
    return b


def recv_frame(s):
    (n,) = struct.unpack("<I", recv_exact(s, 4))
    dest = recv_exact(s, n).decode()
    (m,) = struct.unpack("<I", recv_exact(s, 4))
    return dest, recv_exact(s, m)


def joint_state_positions(p):
    """(seq, positions) of a ROS 1 sensor_msgs/JointState."""
    seq, _, _ = struct.unpack_from("<III", p, 0)
    off = 12
    (n,) = struct.unpack_from("<I", p, off)
    off += 4 + n
    (k,) = struct.unpack_from("<I", p, off)
    off += 4
    for _ in range(k):
        (n,) = struct.unpack_from("<I", p, off)
        off += 4 + n
    (m,) = struct.unpack_from("<I", p, off)
    pos = struct.unpack_from(f"<{m}d", p, off + 4)
    return seq, list(pos)


class Proc:
    """arcade-cli collect with its stderr read on a thread."""

    def __init__(self, cli, *args):
        self.p = subprocess.Popen(
            [cli, "collect", *map(str, args)],
            stdin=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            text=True,
        )
        self.lines = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stderr:
            self.lines.put(line.rstrip("\n"))

    def wait_line(self, pattern, timeout=30):
        deadline = time.time() + timeout
        seen = []
        while time.time() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                if self.p.poll() is not None:
                    break
                continue
            seen.append(line)
            m = re.search(pattern, line)
            if m:
                return m
        raise AssertionError(f"no line matching {pattern!r}; got {seen}")

    def key(self, k):
        self.p.stdin.write(k + "\n")
        self.p.stdin.flush()


def test_collect_records_a_replayed_hand_path_and_saves_it(cli, tmp_path):
    demo = tmp_path / "reach.mcap"
    r = subprocess.run(
        [cli, "demo", "--task", "reach", "-o", demo], check=False, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    source = next(iter(arcade.DatasetReader(demo)))
    poses = source.ee_poses[::2]  # the 30 Hz demo's path, sent at 100 Hz: a quick hand
    out = tmp_path / "collected.mcap"
    proc = Proc(cli, "-o", out, "--port", 0, "--task", "reach")
    try:
        host, port = proc.wait_line(r"listening on ([\d.]+):(\d+)").groups()
        s = socket.create_connection((host, int(port)))
        s.settimeout(10)
        dest, payload = recv_frame(s)
        assert dest == "__handshake"
        assert json.loads(payload)["version"] == "v0.7.0"
        sub = {
            "topic": "/relaxed_ik/joint_angle_solutions",
            "message_name": "sensor_msgs/JointState",
        }
        s.sendall(frame("__subscribe", json.dumps(sub).encode()))
        proc.key("r")
        proc.wait_line(r"recording")
        answers = {}
        t0 = time.time()
        for i, pose in enumerate(poses):
            delay = t0 + i / 100.0 - time.time()
            if delay > 0:
                time.sleep(delay)
            s.sendall(frame("/relaxed_ik/ee_pose_goals", ee_pose_goals(i, pose)))
        while len(answers) < len(poses):
            dest, payload = recv_frame(s)
            if dest == "/relaxed_ik/joint_angle_solutions":
                seq, q = joint_state_positions(payload)
                answers[seq] = q
        proc.key("w")
        proc.wait_line(r"saved episode 1")
        proc.key("q")
        assert proc.p.wait(timeout=30) == 0
        s.close()
    finally:
        if proc.p.poll() is None:
            proc.p.kill()
    episodes = list(arcade.DatasetReader(out))
    assert len(episodes) == 1
    e = episodes[0]
    assert e.meta["source"] == "ar"
    assert len(e) == len(poses)
    np.testing.assert_array_equal(e.joints, np.array([answers[i] for i in range(len(poses))]))
    # The twin followed the hand: the recorded gripper path is the demo's path.
    err = np.linalg.norm(e.ee_poses[:, :3, 3] - poses[:, :3, 3], axis=1)
    assert np.median(err) < 2e-3, np.median(err)


def test_collect_bad_input_is_one_line_and_exit_2(cli, tmp_path):
    out = tmp_path / "x.mcap"
    r = subprocess.run(
        [cli, "collect", "-o", out, "--bind", "not-an-ip"],
        check=False,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "not-an-ip" in r.stderr and "panicked" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = subprocess.run(
        [cli, "collect", "-o", out, "--task", "juggle"], check=False, capture_output=True, text=True
    )
    assert r.returncode == 2 and "juggle" in r.stderr
    # The port is taken.
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        r = subprocess.run(
            [cli, "collect", "-o", out, "--port", str(port)],
            check=False,
            capture_output=True,
            text=True,
        )
    assert r.returncode == 2 and "cannot listen" in r.stderr
    assert not out.exists()


def test_webxr_page_loads_and_reports_webxr_unavailable(cli, tmp_path):
    """The WebXR page in headless Chromium: it draws the twin, its WebSocket connects,
    it says cleanly that immersive AR is not available there, and its buttons drive the
    recording."""
    from playwright.sync_api import sync_playwright

    out = tmp_path / "collected.mcap"
    proc = Proc(cli, "-o", out, "--port", 0, "--webxr", "--webxr-port", 0, "--task", "reach")
    try:
        url = proc.wait_line(r"WebXR page at (http://\S+)").group(1)
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path="/usr/bin/chromium",
                args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"],
            )
            page = browser.new_page()
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.wait_for_selector("body[data-xr]", timeout=30_000)
            page.wait_for_selector("body[data-ws='open']", timeout=30_000)
            assert page.evaluate("document.body.dataset.xr") == "unavailable"
            assert "not available" in page.inner_text("#xr-status")
            assert page.is_disabled("#start-ar")
            page.wait_for_function("Number(document.body.dataset.frames) > 3", timeout=30_000)
            page.click("#record")
            page.wait_for_selector("#rec[data-recording='yes']", timeout=10_000)
            page.click("#stop")
            page.wait_for_selector("#rec[data-recording='no']", timeout=10_000)
            browser.close()
        assert errors == [], errors
        proc.key("q")
        assert proc.p.wait(timeout=30) == 0
    finally:
        if proc.p.poll() is None:
            proc.p.kill()
    assert not out.exists(), "nothing was recorded, so nothing is written"

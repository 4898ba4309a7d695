"""End to end: `arcade-cli demo`, `import`, `keyposes`, `inspect` on real files.

Bags are written with the official ROS 2 MCAP writer (`mcap_ros2.writer`), as a
robot's `ros2 bag record /joint_states` would be; datasets are read back with
the official reader.
"""

import json
import math
import subprocess

import pytest
from mcap_ros2.reader import read_ros2_messages
from mcap_ros2.writer import Writer

ARM = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "upperarm_roll_joint",
    "elbow_flex_joint",
    "forearm_roll_joint",
    "wrist_flex_joint",
    "wrist_roll_joint",
]
OTHERS = ["l_wheel_joint", "r_wheel_joint", "torso_lift_joint", "head_pan_joint", "head_tilt_joint"]
FINGERS = ["l_gripper_finger_joint", "r_gripper_finger_joint"]
SEP = "=" * 80
JOINT_STATE_DEF = "\n".join(
    [
        "std_msgs/Header header",
        "string[] name",
        "float64[] position",
        "float64[] velocity",
        "float64[] effort",
        SEP,
        "MSG: std_msgs/Header",
        "builtin_interfaces/Time stamp",
        "string frame_id",
        SEP,
        "MSG: builtin_interfaces/Time",
        "int32 sec",
        "uint32 nanosec",
    ]
)


def run(cli, *args):
    return subprocess.run([cli, *map(str, args)], check=False, capture_output=True, text=True)


def arm_q(t):
    """A smooth arm motion that stays inside the Fetch limits."""
    return [0.3 * math.sin(0.8 * t + j) * (0.5 if j in (1, 3, 5) else 1.0) for j in range(7)]


def write_bag(path, steps, rate=100.0, topic="/joint_states", mutate=None):
    """A bag with the whole Fetch joint list per message, the order rotating."""
    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        for k in range(steps):
            t = k / rate
            names = OTHERS + ARM + FINGERS
            pos = [0.0, 0.0, 0.2, 0.0, 0.0] + arm_q(t) + [0.05, 0.05]
            rot = k % len(names)
            names, pos = names[rot:] + names[:rot], pos[rot:] + pos[:rot]
            stamp_ns = 1_000_000_000 + int(round(t * 1e9))
            msg = {
                "header": {
                    "stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9},
                    "frame_id": "",
                },
                "name": names,
                "position": pos,
                "velocity": [],
                "effort": [],
            }
            if mutate:
                msg = mutate(k, msg)
            w.write_message(topic, schema, msg, log_time=stamp_ns, publish_time=stamp_ns)
        w.finish()


def test_builtin_demos_write_datasets_the_official_reader_opens(cli, tmp_path):
    for task in ["reach", "push", "pick_and_place", "pouring"]:
        for source in ["ar", "kinesthetic"]:
            out = tmp_path / f"{task}-{source}.mcap"
            r = run(cli, "demo", "--task", task, "--source", source, "-o", out)
            assert r.returncode == 0, r.stderr
            states = [m.ros_msg for m in read_ros2_messages(str(out), topics=["/joint_states"])]
            assert len(states) > 150
            assert list(states[0].name[:7]) == ARM
            info = json.loads(run(cli, "inspect", out, "--json").stdout)
            assert info["episodes"][0]["source"] == source
            assert info["episodes"][0]["steps"] == len(states)
            assert info["meta"]["task"] == task
            assert info["meta"]["extra"]["held_joints"] == {"torso_lift_joint": 0.15}


def test_keyposes_explain_each_choice(cli, tmp_path):
    out = tmp_path / "pp.mcap"
    assert run(cli, "demo", "--task", "pick_and_place", "-o", out).returncode == 0
    r = run(cli, "keyposes", out, "--json")
    assert r.returncode == 0, r.stderr
    keys = json.loads(r.stdout)["key_poses"]
    reasons = [k["reason"] for k in keys]
    assert reasons.count("grasp") == 1 and reasons.count("release") == 1
    for k in keys:
        if k["reason"] == "corner":
            assert k["angle_rad"] < math.radians(135) and k["density_m"] < 0.02
    # The grasp happens at the cube (0.68, 0.18) on the table.
    grasp = next(k for k in keys if k["reason"] == "grasp")
    assert abs(grasp["xyz"][0] - 0.68) < 0.02 and abs(grasp["xyz"][1] - 0.18) < 0.02
    table = run(cli, "keyposes", out)
    assert "grasp: the gripper closes" in table.stdout
    # The stored key poses are the detector's, each step once.
    info = json.loads(run(cli, "inspect", out, "--json").stdout)
    assert info["episodes"][0]["key_poses"] == len({k["index"] for k in keys})


def test_a_bag_from_the_official_writer_imports(cli, tmp_path):
    bag = tmp_path / "teach.mcap"
    write_bag(bag, 300)  # 3 s at 100 Hz
    out = tmp_path / "demo.mcap"
    r = run(cli, "import", bag, "-o", out, "--rate", "30", "--no-trim")
    assert r.returncode == 0, r.stderr
    states = [m.ros_msg for m in read_ros2_messages(str(out), topics=["/joint_states"])]
    assert len(states) == 90  # 0 .. 2.99 s at 30 Hz
    for k, s in enumerate(states):
        t = k / 30.0
        for got, want in zip(s.position[:7], arm_q(t)):
            # Linear interpolation of a smooth motion sampled at 100 Hz.
            assert abs(got - want) < 1e-4
    info = json.loads(run(cli, "inspect", out, "--json").stdout)
    assert info["episodes"][0]["source"] == "kinesthetic"
    assert info["meta"]["extra"]["held_joints"]["torso_lift_joint"] == pytest.approx(0.2)


def test_a_kinesthetic_demo_bag_round_trips_through_import(cli, tmp_path):
    bag = tmp_path / "push.bag.mcap"
    demo = tmp_path / "push.mcap"
    r = run(cli, "demo", "--task", "push", "--source", "kinesthetic", "--save-bag", bag, "-o", demo)
    assert r.returncode == 0, r.stderr
    again = tmp_path / "again.mcap"
    r = run(cli, "import", bag, "-o", again, "--format", "bag")
    assert r.returncode == 0, r.stderr
    a = [list(m.ros_msg.position) for m in read_ros2_messages(str(demo), topics=["/joint_states"])]
    b = [list(m.ros_msg.position) for m in read_ros2_messages(str(again), topics=["/joint_states"])]
    assert a == b


def test_a_hand_recording_imports(cli, tmp_path):
    rec = tmp_path / "hand.csv"
    lines = ["t,palm_x,palm_y,palm_z,palm_qw,palm_qx,palm_qy,palm_qz,pinch_m,confidence"]
    for k in range(60):
        t = k / 30.0
        pinch = 0.08 if k < 30 else 0.01
        lines.append(f"{t},{0.7 + 0.002 * k},{0.1},{0.9},1,0,0,0,{pinch},1")
    rec.write_text("\n".join(lines) + "\n")
    out = tmp_path / "demo.mcap"
    r = run(cli, "import", rec, "-o", out, "--initial-q", "0,-0.6,0,1.6,0,0.6,0")
    assert r.returncode == 0, r.stderr
    info = json.loads(run(cli, "inspect", out, "--json").stdout)
    ep = info["episodes"][0]
    assert ep["source"] == "ar" and ep["steps"] == 60 and ep["grasps"] == 1


def nan_at_20(k, msg):
    if k == 20:
        msg["position"][msg["name"].index("elbow_flex_joint")] = float("nan")
    return msg


def backwards_at_50(k, msg):
    if k == 50:
        msg["header"]["stamp"]["sec"] -= 1
    return msg


def drop_elbow(k, msg):
    i = msg["name"].index("elbow_flex_joint")
    del msg["name"][i]
    del msg["position"][i]
    return msg


@pytest.mark.parametrize(
    "make,needle",
    [
        (lambda p: p.write_bytes(b""), "empty"),
        (lambda p: p.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40), "bag.mcap"),
        (lambda p: p.write_text("t,palm_x\n0,nan\n"), "bag.mcap"),
        (lambda p: write_bag(p, 50, topic="/other"), "/joint_states"),
        (lambda p: write_bag(p, 50, mutate=drop_elbow), "elbow_flex_joint"),
        (lambda p: write_bag(p, 50, mutate=nan_at_20), "NaN in message 20"),
        (
            lambda p: write_bag(p, 80, mutate=backwards_at_50),
            "timestamps do not increase: message 50",
        ),
        (lambda p: write_bag(p, 0), "/joint_states"),
    ],
    ids=[
        "empty-file",
        "truncated-mcap",
        "malformed-csv",
        "no-joint-states",
        "missing-joint",
        "nan",
        "backwards",
        "no-messages",
    ],
)
def test_bad_input_exits_2_with_one_line_and_no_output(cli, tmp_path, make, needle):
    bad = tmp_path / "bag.mcap"
    make(bad)
    out = tmp_path / "out.mcap"
    r = run(cli, "import", bad, "-o", out)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert needle in lines[0], lines[0]
    assert "panicked" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag.mcap"]


def test_missing_input_and_bad_options(cli, tmp_path):
    out = tmp_path / "o.mcap"
    for args, needle in [
        (["import", tmp_path / "nope.mcap", "-o", out], "nope.mcap"),
        (["keyposes", tmp_path / "nope.mcap"], "nope.mcap"),
        (["inspect", tmp_path / "nope.mcap"], "nope.mcap"),
        (["demo", "--task", "juggle", "-o", out], "juggle"),
        (["demo", "--task", "push", "--source", "vr", "-o", out], "vr"),
    ]:
        r = run(cli, *args)
        assert r.returncode == 2, (args, r.stderr)
        assert needle in r.stderr and "panicked" not in r.stderr, r.stderr
    assert not out.exists()

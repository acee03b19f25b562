"""contest / mjcf / view from the command line."""

from __future__ import annotations

import csv
import json
import subprocess

import pytest

from ..conftest import DATA, gapbench_cmd

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)

PRED = str(DATA / "standard-predator-20.xml")
PREY = str(DATA / "standard-prey-20.xml")


def run(*args, env=None):
    return subprocess.run(gapbench_cmd() + list(args), capture_output=True, text=True, timeout=300, env=env)


def test_contest_json_has_the_outcome_fields_and_is_reproducible():
    r = run("contest", PRED, PREY, "--seed", "5", "--steps", "120", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert isinstance(out["caught"], bool)
    assert out["catch_time_s"] is None or isinstance(out["catch_time_s"], float)
    assert out["steps"] <= 120 and (out["steps"] == 120 or out["caught"])
    assert set(out["fitness"]) == {"predator", "prey"}
    again = json.loads(run("contest", PRED, PREY, "--seed", "5", "--steps", "120", "--json").stdout)
    assert again == out
    other = json.loads(run("contest", PRED, PREY, "--seed", "6", "--steps", "120", "--json").stdout)
    assert other["start"] != out["start"]


def test_trajectory_csv_is_in_the_arena_frame(tmp_path):
    traj = tmp_path / "t.csv"
    r = run("contest", PRED, PREY, "--seed", "2", "--steps", "40", "--json", "--trajectory", str(traj))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    rows = list(csv.DictReader(traj.open()))
    assert list(rows[0]) == ["t_s", "robot", "x_cm", "y_cm", "yaw_deg"]
    assert [row["robot"] for row in rows[:2]] == ["pred", "prey"]
    assert float(rows[0]["x_cm"]) == pytest.approx(out["start"]["pred"]["x_cm"], abs=1e-3)
    w, h = out["arena_cm"]
    assert all(0 < float(row["x_cm"]) < w and 0 < float(row["y_cm"]) < h for row in rows)
    assert len(rows) == 2 * (out["steps"] + 1) or out["caught"]


def test_contest_video_is_a_readable_mp4(tmp_path):
    cv2 = pytest.importorskip("cv2")
    video = tmp_path / "c.mp4"
    r = run("contest", PRED, PREY, "--steps", "15", "--video", str(video))
    if r.returncode != 0 and "offscreen GL" in r.stderr:
        pytest.skip(r.stderr.strip())
    assert r.returncode == 0, r.stderr
    cap = cv2.VideoCapture(str(video))
    frames = 0
    while cap.read()[0]:
        frames += 1
    assert frames == 16 or "caught" in r.stdout
    assert not list(tmp_path.glob("*.part.mp4"))


def test_mjcf_writes_a_model_mujoco_compiles(tmp_path):
    mujoco = pytest.importorskip("mujoco")
    out = tmp_path / "m.xml"
    r = run("mjcf", PRED, "--out", str(out))
    assert r.returncode == 0, r.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nq == 3 and m.nu == 3


@pytest.mark.parametrize("args, needle", [
    (["contest", PRED, PRED], "species is predator, expected prey"),
    (["contest", PRED, "nope.xml"], "nope.xml: no such file"),
    (["contest", PRED, PREY, "--steps", "0"], "--steps"),
    (["contest", PRED, PREY, "--seed", "-1"], "--seed"),
    (["contest", PRED, PREY, "--video", "/nonexistent-dir/x.mp4"], "does not exist"),
])
def test_bad_arguments_are_one_line_errors(args, needle):
    r = run(*args)
    assert r.returncode != 0 and needle in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr


def test_bad_envelope_and_config_name_the_field(tmp_path):
    env = json.loads(json.dumps({"format": "gapbench.envelope/1"}))
    bad = tmp_path / "env.json"
    bad.write_text(json.dumps(env))
    r = run("contest", PRED, PREY, "--envelope", str(bad))
    assert r.returncode == 1 and str(bad) in r.stderr and "control_period_s" in r.stderr
    cfg = tmp_path / "exp.toml"
    cfg.write_text("[contest]\nphysics_dt_s = 0.03\n")
    r = run("contest", PRED, PREY, "--config", str(cfg))
    assert r.returncode == 1 and str(cfg) in r.stderr and "physics_dt_s" in r.stderr
    cfg.write_text("[contest]\nstepz = 3\n")
    r = run("contest", PRED, PREY, "--config", str(cfg))
    assert r.returncode == 1 and "stepz" in r.stderr


def test_view_without_a_display_says_so(tmp_path):
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = run("view", PRED, PREY, env=env)
    assert r.returncode == 1 and "no display" in r.stderr

"""Reading recordings: valid ones load with their losses counted; malformed ones are refused with
the file and the field named."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from calibration.errors import RecordingError
from calibration.recording import read_recording
from calibration.synth import write_synthetic
from calibration.track import track_recording
from tests.calibration.synthetic import small_scene

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("rec") / "small"
    write_synthetic(small_scene(), root)
    return root


def copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def edit_json(rec: Path, change: Callable[[dict], None]) -> None:
    p = rec / "recording.json"
    doc = json.loads(p.read_text())
    change(doc)
    p.write_text(json.dumps(doc))


def test_a_synthetic_recording_reads_with_its_losses_counted(small: Path) -> None:
    rec = read_recording(small)
    assert set(rec.robots) == {"pred", "prey"}
    assert len(rec.frame_index) > 60
    tel = rec.telemetry["pred"]
    assert len(tel.t) > 40 and tel.ir.shape[1] == 4
    assert rec.issues["lost_telemetry_lines"] == sum(t.lost for t in rec.telemetry.values())
    assert rec.robots["pred"].sensors_of("ir") and rec.robots["pred"].sensors_of("brush")


def test_garbled_and_lost_lines_degrade_but_do_not_fail(small: Path, tmp_path: Path) -> None:
    rec_dir = copy(small, tmp_path / "r")
    lines = (rec_dir / "telemetry.csv").read_text().splitlines()
    kept = [lines[0]] + [ln for i, ln in enumerate(lines[1:]) if i % 7 != 3]  # drop 1 line in 7
    kept.insert(5, "12.5,pred,not-a-number,3,0,0,0,0,0,0,0,0,0,stop,stop")
    kept.insert(9, "12.5,pred,100")
    (rec_dir / "telemetry.csv").write_text("\n".join(kept) + "\n")
    frames = (rec_dir / "frames.csv").read_text().splitlines()
    (rec_dir / "frames.csv").write_text("\n".join(frames[:10] + ["x,y"] + frames[14:]) + "\n")
    rec = read_recording(rec_dir)
    assert rec.issues["bad_telemetry_rows"] == 2
    assert rec.issues["bad_frame_rows"] == 1
    assert rec.issues["lost_telemetry_lines"] > read_recording(small).issues["lost_telemetry_lines"]
    tracks = track_recording(rec)  # frames without a timestamp are skipped, not fatal
    assert tracks.stats["frames_untimed"] >= 4


CASES: list[tuple[str, Callable[[Path], None], str]] = [
    ("missing json", lambda r: (r / "recording.json").unlink(), "recording.json: file is missing"),
    ("missing video", lambda r: (r / "video.mp4").unlink(), "video.mp4: file is missing"),
    ("missing telemetry", lambda r: (r / "telemetry.csv").unlink(), "telemetry.csv: file is missing"),
    ("bad json", lambda r: (r / "recording.json").write_text("{nope"), "not valid JSON"),
    ("bad frames header", lambda r: (r / "frames.csv").write_text("frame,time\n0,1.0\n"), "frames.csv: field header"),
    (
        "bad telemetry columns",
        lambda r: (r / "telemetry.csv").write_text("t,robot,ir1\n"),
        "telemetry.csv: field header",
    ),
    (
        "unknown dictionary",
        lambda r: edit_json(r, lambda d: d["markers"].update(dictionary="DICT_9X9_7")),
        "field markers.dictionary = 'DICT_9X9_7'",
    ),
    (
        "robot names disagree",
        lambda r: edit_json(r, lambda d: d["markers"]["robots"].update(hunter=d["markers"]["robots"].pop("pred"))),
        "field markers.robots",
    ),
    (
        "telemetry names another robot",
        lambda r: (r / "telemetry.csv").write_text((r / "telemetry.csv").read_text().replace(",prey,", ",ghost,", 1)),
        "field robot = 'ghost'",
    ),
    ("bad intrinsics", lambda r: edit_json(r, lambda d: d["camera"].update(K=[[1, 0], [0, 1]])), "field camera.K"),
    (
        "too few floor markers",
        lambda r: edit_json(r, lambda d: d["markers"].update(arena=d["markers"]["arena"][:3])),
        "field markers.arena",
    ),
    (
        "sensor id of the wrong kind",
        lambda r: edit_json(r, lambda d: d["robots"]["pred"]["sensors"][0].update(id="Brush1")),
        "field robots.pred.sensors[0].id = 'Brush1'",
    ),
    (
        "missing wheel base",
        lambda r: edit_json(r, lambda d: d["robots"]["prey"].pop("wheel_base_cm")),
        "field robots.prey.wheel_base_cm is missing",
    ),
    ("wrong format", lambda r: edit_json(r, lambda d: d.update(format="other/2")), "field format = 'other/2'"),
    (
        "duplicate marker ids",
        lambda r: edit_json(r, lambda d: d["markers"]["robots"]["prey"].update(id=0)),
        "marker ids must be distinct",
    ),
]


@pytest.mark.parametrize("name,breakit,message", CASES, ids=[c[0] for c in CASES])
def test_malformed_recordings_are_refused_naming_file_and_field(
    small: Path, tmp_path: Path, name: str, breakit: Callable[[Path], None], message: str
) -> None:
    rec_dir = copy(small, tmp_path / "r")
    breakit(rec_dir)
    with pytest.raises(RecordingError) as err:
        read_recording(rec_dir)
    text = str(err.value)
    assert message in text
    assert str(rec_dir) in text
    assert "\n" not in text

"""Top-down contest replays: MuJoCo's offscreen renderer, beam and brush overlays, time and fitness."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from sim.chassis import BRUSH_LENGTH_CM
from sim.config import ContestConfig
from sim.contest import ContestResult
from sim.errors import SimError
from sim.fitness import contest_fitness
from sim.phenotype import Phenotype
from sim.world.mjcf import CM, FLOOR_GROUP, contest_xml, view_margin_m

IR_COLOUR = (40, 200, 255)  # BGR
BRUSH_ON, BRUSH_OFF = (60, 200, 60), (150, 150, 150)


class RenderError(SimError, RuntimeError):
    """Offscreen rendering is unavailable (no GL context) or the video cannot be written."""


def _renderer(model: object, height: int, width: int) -> object:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # noqa: BLE001 - GL back-ends raise many kinds of errors
        raise RenderError(f"cannot open an offscreen GL context (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): "
                          f"{exc}") from None


def render_contest(result: ContestResult, phenos: tuple[Phenotype, Phenotype], cfg: ContestConfig,
                   out: str | Path, *, height: int = 480, stride: int = 1) -> int:
    """Write an MP4 replay of a contest, one frame per `stride` control steps (real time); returns the frame count."""
    import cv2
    import mujoco

    arena = result.arena
    model = mujoco.MjModel.from_xml_string(contest_xml(arena, phenos[0], phenos[1], cfg))
    data = mujoco.MjData(model)
    margin = view_margin_m(cfg)
    fovy = arena.height_cm * CM + margin
    width = int(round(height * (arena.width_cm * CM + margin) / fovy / 2)) * 2
    width = min(width, 1600)
    renderer = _renderer(model, height, width)
    scene = mujoco.MjvOption()
    scene.geomgroup[FLOOR_GROUP] = 1
    scale = height / fovy  # px per metre
    cx, cy = arena.width_cm * CM / 2, arena.height_cm * CM / 2

    def px(x_cm: float, y_cm: float) -> tuple[int, int]:
        return (int(round(width / 2 + (x_cm * CM - cx) * scale)), int(round(height / 2 - (y_cm * CM - cy) * scale)))

    out = Path(out)
    tmp = out.with_name(out.name + ".part.mp4")
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]
    writer = cv2.VideoWriter(str(tmp), fourcc, 1.0 / (cfg.step_s * stride), (width, height))
    if not writer.isOpened():
        raise RenderError(f"{out}: OpenCV cannot write an MP4 video here")
    frames = 0
    try:
        for k, t in enumerate(result.t_s):
            if k % stride and k != len(result.t_s) - 1:
                continue
            pose = result.poses[k]
            data.qpos[:] = [v for p in pose for v in (p[0] * CM, p[1] * CM, math.radians(p[2]))]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="top", scene_option=scene)  # type: ignore[attr-defined]
            img = cv2.cvtColor(renderer.render(), cv2.COLOR_RGB2BGR)  # type: ignore[attr-defined]
            for r, (ph, log) in enumerate(zip(phenos, result.robots)):
                u = int(np.searchsorted(log.update_t_s, t + 1e-9) - 1)
                if u < 0 or u >= len(log.raw):
                    continue
                x, y, yaw = pose[r]
                c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
                for sensor in ph.sensors:
                    sx, sy, _ = sensor.position
                    ox, oy = x + c * sx - s * sy, y + s * sx + c * sy
                    a = math.radians(yaw + sensor.yaw_deg)
                    j = int(sensor.id[-1]) - 1
                    if sensor.type == "IR":
                        reach, limit = log.ir_distance_cm[u, j], log.draw.ir_max_range_cm
                        length = min(reach if np.isfinite(reach) else limit, limit)
                        colour = IR_COLOUR if log.raw[u, j] > 0 else (120, 160, 190)
                        thick = 2 if log.raw[u, j] > 0 else 1
                    else:
                        length = BRUSH_LENGTH_CM
                        colour = BRUSH_ON if log.raw[u, 4 + j] else BRUSH_OFF
                        thick = 2
                    cv2.line(img, px(ox, oy), px(ox + length * math.cos(a), oy + length * math.sin(a)), colour, thick,
                             cv2.LINE_AA)
            upto = k + 1
            f = contest_fitness(result.t_s[:upto], result.poses[:upto, 0, :2], result.poses[:upto, 1, :2],
                                result.catch_time_s if (result.caught and k == len(result.t_s) - 1) else None,
                                form=cfg.fitness_form)
            label = f"t {t:5.1f} s   predator {f.predator:6.2f}   prey {f.prey:6.2f}"
            if result.caught and k == len(result.t_s) - 1:
                label += "   CAUGHT"
            cv2.putText(img, label, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (20, 20, 20), 2, cv2.LINE_AA)
            cv2.putText(img, label, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
            writer.write(img)
            frames += 1
    finally:
        writer.release()
        renderer.close()  # type: ignore[attr-defined]
    if frames == 0:
        tmp.unlink(missing_ok=True)
        raise RenderError(f"{out}: no frames to write")
    tmp.replace(out)
    return frames

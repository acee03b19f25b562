"""`gapbench twin up`: the reality twin with one board emulator per robot on a pseudo-terminal and
the camera on HTTP; prints the ports, the camera URL and a lab.toml, runs until stopped."""

from __future__ import annotations

import json
import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from bench.lab import Lab, LabRobot, lab_toml, robot_spec, write_lab
from bench.twin import CAMERA_LATENCY_S
from bench.twin.camera import TwinCamera, make_server
from bench.twin.independent import IndependentRobot, IndependentWorld
from bench.twin.lens import LensSpec
from bench.twin.world import TwinRobot, TwinWorld
from calibration.synth import SynthCamera, arena_markers, scene_camera
from firmware_cpl.board import Board
from firmware_cpl.emulator import Faults, serve_pty
from firmware_cpl.runtime import TwinFirmwareBoard
from sim.envelope import Envelope

WORLD_HZ = 100.0
DEFAULT_ARENA_CM = (325.0, 280.0)



class TwinSensors:
    """A board's sensor source: the world's latest readings for its robot."""

    def __init__(self, world: TwinWorld | IndependentWorld, name: str):
        self.world, self.name = world, name

    def sample(self, board_ms: int) -> tuple[tuple[int, int, int, int], tuple[int, int, int, int], int]:
        return self.world.readings(self.name)


@dataclass
class Twin:
    world: TwinWorld | IndependentWorld
    camera: TwinCamera
    boards: dict[str, Board]
    ports: dict[str, str] = field(default_factory=dict)
    url: str = ""
    lab: Lab | None = None
    stop: threading.Event = field(default_factory=threading.Event)
    threads: list[threading.Thread] = field(default_factory=list)

    def close(self) -> None:
        self.stop.set()
        self.camera.stop.set()
        for b in self.boards.values():
            if hasattr(b, "close"):  # a firmware process
                b.close()


def _lights_at_host(board: Board, t: float) -> str:
    """The emulator board's lights at host monotonic time t (its clock counts from board.t0)."""
    return board.lights_at((t - board.t0) * 1000.0)


def _clock_origin(board: Any) -> float:
    """A board's clock origin on the host's monotonic clock: the emulator's own; a firmware
    board's as placed from its link's lines (its process start until the first line came)."""
    off = getattr(board, "clock_offset", None)
    return float(board.t0 if off is None else off)


def default_starts(names: list[str], arena_cm: tuple[float, float]) -> dict[str, tuple[float, float, float]]:
    """Robots spread along the arena's middle line, facing each other."""
    w, h = arena_cm
    n = len(names)
    return {nm: (w * (k + 1) / (n + 1), h / 2, 0.0 if k % 2 == 0 else 180.0) for k, nm in enumerate(names)}


def start_twin(
    reality: Envelope,
    genomes: dict[str, Any | None],
    *,
    arena_cm: tuple[float, float] = DEFAULT_ARENA_CM,
    starts: dict[str, tuple[float, float, float]] | None = None,
    camera: SynthCamera | None = None,
    port: int = 0,
    seed: int = 0,
    baud: int | None = 115200,
    announce: Callable[[str], None] | None = None,
    stamp_frames: bool = False,
    lens: LensSpec | None = None,
    reality_model: str = "engine",
    board_runtime: str = "emulator",
) -> Twin:
    """Build and start the twin's threads (world, camera, HTTP, one pty server per board)."""
    names = list(genomes)
    lab_robots = {n: LabRobot(marker_id=10 + k, marker_offset_cm=(-2.0, 0.0)) for k, n in enumerate(names)}
    specs = {n: robot_spec(n, lab_robots[n], genomes[n]) for n in names}
    poses = starts or default_starts(names, arena_cm)
    robots = [
        TwinRobot(specs[n], np.array([poses[n][0], poses[n][1], math.radians(poses[n][2])]), genome=genomes[n])
        for n in names
    ]
    world: TwinWorld | IndependentWorld
    if reality_model == "independent":  # motion and sensing sharing no code with the simulator or the fits
        world = IndependentWorld(reality, [IndependentRobot(r.spec, r.pose) for r in robots], arena_cm, seed=seed)
    else:
        world = TwinWorld(reality, robots, arena_cm, seed=seed)
    cam_cfg = camera or SynthCamera(latency_s=CAMERA_LATENCY_S)
    cam = TwinCamera(world, cam_cfg, stamp_frames=stamp_frames, lens=lens)
    boards: dict[str, Any] = {}
    firmware: dict[str, TwinFirmwareBoard] = {}
    for n in names:
        b: Any
        # unmodelled.board_step_cost_s: the compute time of one program step on the reality's board
        cost_ms = 1000.0 * float(reality.unmodelled.get("board_step_cost_s", 0.0))
        if board_runtime == "emulator":
            b = Board(board_id=f"twin-{n}", sensors=TwinSensors(world, n), step_cost_ms=cost_ms)
        else:  # the board firmware a user flashes, fed this robot's readings (firmware_cpl.runtime)
            b = firmware[n] = TwinFirmwareBoard(board_runtime, board_id=f"twin-{n}", step_cost_ms=cost_ms)
        boards[n] = b
        world.robots[n].motors = lambda b=b: b.motors
        # its lights, for the camera to show (the board logs their changes)
        cam.lights[n] = partial(_lights_at_host, b) if isinstance(b, Board) else b.lights_at
    K = scene_camera(cam.scene).K if lens is None else lens.K
    dist = [0.0] * 5 if lens is None else list(lens.dist)
    # a lens camera's frame shows the middle of its exposure, half an exposure before it ends
    latency = cam_cfg.latency_s + (lens.exposure_s / 2 if lens is not None else 0.0)
    # the lab file states the camera as it is built (a lab measures it: docs/bench.md); a reality's
    # unmodelled.camera_latency_s comes on top, unknown to the lab
    lab = Lab(
        K=K.tolist(),
        dist=dist,
        dictionary="DICT_4X4_50",
        arena_markers=arena_markers(arena_cm),
        robots=lab_robots,
        latency_s=latency,
        latency_sd_s=0.0,
        fps=cam_cfg.fps,
    )
    twin = Twin(world, cam, boards, lab=lab)
    server = make_server(cam, port=port, extra={"lab.toml": lab_toml(lab).encode()},
                         board_t0=lambda: {n: _clock_origin(b) for n, b in boards.items()},
                         board_state=lambda: {n: {"state": b.state, "motors": list(b.out_motors)}
                                              for n, b in boards.items()})
    twin.url = f"http://127.0.0.1:{server.server_address[1]}"

    def world_loop() -> None:
        period = 1.0 / WORLD_HZ
        while not twin.stop.is_set():
            world.step(time.monotonic())
            for n, fb in firmware.items():
                fb.feed(world.readings(n))
            time.sleep(period)

    ports: dict[str, str] = {}
    ready = threading.Event()

    def serve(name: str, board: Board, k: int) -> None:
        def got(path: str) -> None:
            ports[name] = path
            if len(ports) == len(boards):
                ready.set()

        serve_pty(board, Faults(), seed + k, announce=got, baud=baud)

    twin.threads = [
        threading.Thread(target=world_loop, daemon=True, name="twin-world"),
        threading.Thread(target=cam.run, daemon=True, name="twin-camera"),
        threading.Thread(target=server.serve_forever, daemon=True, name="twin-http"),
    ]
    twin.threads += [
        threading.Thread(target=serve, args=(n, b, k), daemon=True, name=f"twin-board-{n}")
        for k, (n, b) in enumerate(boards.items())
    ]
    for th in twin.threads:
        th.start()
    ready.wait(5.0)
    twin.ports = dict(ports)
    if announce:
        for n in names:
            announce(json.dumps({"robot": n, "port": twin.ports.get(n)}))
        announce(
            json.dumps(
                {
                    "camera": twin.url + "/stream.mjpg",
                    "state": twin.url + "/state",
                    "place": twin.url + "/place?NAME=x,y,yaw",
                }
            )
        )
    return twin


def run_until_stopped(twin: Twin, lab_out: Path | None, announce: Callable[[str], None]) -> int:
    if lab_out is not None and twin.lab is not None:
        write_lab(twin.lab, lab_out)
        announce(json.dumps({"lab": str(lab_out)}))
    else:
        announce("# lab.toml for this twin:\n" + (lab_toml(twin.lab) if twin.lab else ""))
    announce(json.dumps({"status": "running", "stop": "Ctrl-C or SIGTERM"}))
    done = threading.Event()

    def handler(signum: int, frame: object) -> None:
        done.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    while not done.wait(0.5):
        pass
    twin.close()
    return 0

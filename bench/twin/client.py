"""Driving a `gapbench twin up` process from Python: start it, read its ports, place robots, stop it."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bench.errors import CliError

HTTP_TIMEOUT_S = 10.0  # a twin's answer to /place or /state
HTTP_TRIES = 3


class TwinProcess:
    """The twin in its own process (so the board emulators are a separate process from the host)."""

    def __init__(
        self,
        *,
        reality: str,
        robots: Mapping[str, Path | None],
        lab_out: Path,
        seed: int = 0,
        arena_cm: tuple[float, float] = (325.0, 280.0),
        timeout_s: float = 30.0,
        extra_args: tuple[str, ...] = (),
    ):
        cmd = [
            sys.executable,
            "-m",
            "bench.cli",
            "twin",
            "up",
            "--reality",
            reality,
            "--lab-out",
            str(lab_out),
            "--seed",
            str(seed),
            "--arena",
            f"{arena_cm[0]:g},{arena_cm[1]:g}",
        ]
        for name, path in robots.items():
            cmd += ["--robot", f"{name}={path}" if path else name]
        cmd += list(extra_args)
        from sim.lifeline import child_env

        # the twin dies with this process, even if it is killed (sim.lifeline)
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=child_env())
        self.ports: dict[str, str] = {}
        self.camera = ""
        self.base = ""
        self.lab = lab_out
        deadline = time.monotonic() + timeout_s
        assert self.proc.stdout is not None
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                err = self.proc.stderr.read() if self.proc.stderr else ""
                raise CliError(
                    f"the twin did not start: {err.strip().splitlines()[-1] if err.strip() else 'no output'}"
                )
            try:
                doc = json.loads(line)
            except json.JSONDecodeError:
                continue
            if "robot" in doc:
                self.ports[doc["robot"]] = doc["port"]
            if "camera" in doc:
                self.camera = doc["camera"]
                self.base = self.camera.rsplit("/", 1)[0]
            if doc.get("status") == "running":
                break
        else:
            self.close()
            raise CliError("the twin did not report running in time")
        # keep draining its output so it never blocks on a full pipe
        threading.Thread(target=self.proc.stdout.read, daemon=True).start()

    def _get(self, path: str) -> bytes:
        """GET a twin URL. Both requests are idempotent, so one that times out (a twin starved of
        CPU by a busy host, its HTTP thread behind the camera's rendering) is sent again, up to
        `HTTP_TRIES` times; then the error names the request."""
        url = f"{self.base}{path}"
        for attempt in range(HTTP_TRIES):
            try:
                with urllib.request.urlopen(url, timeout=HTTP_TIMEOUT_S) as r:
                    return r.read()
            except urllib.error.HTTPError:
                raise
            except (TimeoutError, urllib.error.URLError) as exc:
                reason = getattr(exc, "reason", exc)
                if attempt == HTTP_TRIES - 1 or self.proc.poll() is not None:
                    raise CliError(f"the twin at {self.base} did not answer {path.split('?')[0]} "
                                   f"({HTTP_TRIES} tries of {HTTP_TIMEOUT_S:g} s): {reason}") from None
        raise AssertionError("unreachable")

    def place(self, poses: dict[str, tuple[float, float, float]]) -> None:
        q = urllib.parse.urlencode({n: f"{x:g},{y:g},{yaw:g}" for n, (x, y, yaw) in poses.items()})
        self._get(f"/place?{q}")
        time.sleep(0.3)  # let the sensors see the new world

    def state(self) -> dict[str, Any]:
        return json.loads(self._get("/state"))

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> TwinProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

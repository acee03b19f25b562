# The board side of gapbench.board/1 on a HAL (hal_*.py): requests, the verified upload stored
# atomically in flash, the real-time loop on the board's ticks, telemetry and the watchdog.
# Runs under MicroPython (boards, the unix port) and CPython alike.

import os

import cplrun
import proto

FW_VERSION = "gapbench-fw-1"
COMMANDS = cplrun.MOTOR_WORDS


def _sleeper():
    import time

    return time.sleep_ms if hasattr(time, "sleep_ms") else (lambda ms: time.sleep(ms / 1000))


def _collect():
    try:
        import gc

        gc.collect()
    except ImportError:
        pass


class Board:
    def __init__(self, hal, board_id="fw-1", int_bits=32, tick_ms=10, max_program_bytes=16384, flash=".",
                 step_cost_ms=0):
        self.hal, self.board_id, self.int_bits, self.tick_ms = hal, board_id, int_bits, tick_ms
        # a slower board's compute time, for a twin: each step's words act this long after the step
        # starts, and the next step waits for it too (a real board's own time is real: 0)
        self.step_cost_ms = int(step_cost_ms)  # whole ms: the loop's times stay small ints
        self.pending = []  # (due ms, [(device, word)]) of steps whose compute time is not over
        self.step_writes = []
        self.reported = None  # the state the HAL was last told of (a twin's board view)
        self.max_program_bytes = max_program_bytes
        self.path = flash.rstrip("/") + "/program.cpl"
        # (crc32, compiled program or None): what flash holds. A COMMIT drops the stored program's
        # code while the new one compiles (the heap then holds one program's code, never two);
        # if the new one is refused, the stored one is compiled again from flash when it runs.
        self.stored = None
        self.upload = None  # [nbytes, expected crc32, bytes received, their crc32]: the bytes are in self.path + ".new"
        self.gen = None  # the running program's generator
        self.next_run = 0
        self.telemetry_ms = None
        self.next_tel = 0
        self.seq = 0
        self.watchdog_ms = 0
        self.last_host = 0
        self.values = {}
        self.sent = {"motor1": "stop", "motor2": "stop"}  # the program's last words
        self.applied = {"motor1": "stop", "motor2": "stop"}  # the words at the motors (telemetry)
        self.lights = bytearray(b"00000000")  # light1..8 as the program last set them
        self.report_lights = False  # LIGHTS ON: an L line at every change
        self.events = []  # L lines waiting for the next poll
        self._load()

    # --- flash -------------------------------------------------------------------------------
    def _load(self):
        try:
            crc = proto.file_crc32(self.path)
        except OSError:
            return
        try:
            self.stored = (crc, self._compile(self.path))
        except Exception:  # noqa: BLE001 - an unreadable flash holds no program
            self.stored = None

    def _compile(self, path):
        """Compile the program in file `path` (read there, so that no other copy of its text is
        alive while MicroPython compiles the generated code)."""
        _collect()
        # the generated source goes to flash too (program.cpl.py, removed after): a board's RAM
        # need not hold it while MicroPython compiles it
        return cplrun.Program.load(path, self.int_bits, ticks_ms=self.hal.ticks_ms, gen=self.path + ".py")

    # --- state -------------------------------------------------------------------------------
    def state(self):
        if self.upload is not None:
            return "upload"
        return "running" if self.gen is not None else "idle"

    def stop(self):
        self.gen = None
        self.pending = []
        self.step_writes = []
        self.sent["motor1"] = self.sent["motor2"] = "stop"
        self.applied["motor1"] = self.applied["motor2"] = "stop"
        self.hal.motors("stop", "stop")

    # --- host lines ----------------------------------------------------------------------------
    def line(self, raw):
        """Answer one line (bytes with its newline): the framed answer."""
        self.last_host = self.hal.ticks_ms()
        try:
            text = proto.unframe(raw)
            head, args = proto.parse_request(text)
            return proto.frame(self.answer(head, args))
        except proto.Refused as r:
            return proto.frame(("ERR %s %s" % (r.code, r.detail)).rstrip())
        except Exception as exc:  # noqa: BLE001 - no line may kill the board
            self.stop()
            return proto.frame("ERR INTERNAL " + type(exc).__name__)

    def answer(self, head, args):  # noqa: C901 - one branch per request
        now = self.hal.ticks_ms()
        if head == "HELLO":
            return "OK HELLO %s %s %s %d %d %d" % (proto.PROTOCOL, self.board_id, FW_VERSION, self.int_bits,
                                                  self.tick_ms, self.max_program_bytes)
        if head == "PING":
            return "OK PONG %d" % now
        if head == "INFO":
            crc = "%08X" % self.stored[0] if self.stored else "none"
            return "OK INFO %s %s %d" % (self.state(), crc, now)
        if head == "BEGIN":
            if self.gen is not None:
                raise proto.Refused("STATE", "running")
            if args[0] > self.max_program_bytes:
                raise proto.Refused("SIZE", str(self.max_program_bytes))
            # the bytes go to flash as they come (a board's RAM need not hold the program's text)
            with open(self.path + ".new", "wb"):
                pass
            self.upload = [args[0], args[1], 0, 0]
            return "OK BEGIN"
        if head == "DATA":
            return self._data(*args)
        if head == "COMMIT":
            return self._commit()
        if head == "ABORT":
            if self.upload is not None:
                cplrun.remove_file(self.path + ".new")
            self.upload = None
            return "OK ABORT"
        if head == "RUN":
            if self.stored is None:
                raise proto.Refused("STATE", "no-program")
            if self.upload is not None:
                raise proto.Refused("STATE", "upload")
            if self.stored[1] is None:  # dropped by a COMMIT that was refused: compiled again
                self.stored = (self.stored[0], self._compile(self.path))
            self.sent = {"motor1": "stop", "motor2": "stop"}
            self.gen = self.stored[1].start(self.values.get, self._write)
            self.next_run = now
            return "OK RUN"
        if head == "STOP":
            self.stop()
            return "OK STOP"
        if head == "TELEMETRY":
            self.telemetry_ms = args[0]
            self.next_tel = now
            return "OK TELEMETRY"
        if head == "SELFTEST":
            return self._selftest()
        if head == "HEAP":  # extension: the heap after a collection (MicroPython only)
            import gc

            if not hasattr(gc, "mem_alloc"):
                raise proto.Refused("REQUEST", "unsupported")
            gc.collect()
            return "OK HEAP %d %d" % (gc.mem_alloc(), gc.mem_free())
        if head == "WATCHDOG":
            self.watchdog_ms = int(args[0] * 1000)
            return "OK WATCHDOG"
        if head == "LIGHTS":
            self.report_lights = args[0]
            if args[0]:  # where they stand now, so that the host knows the state before any change
                self.events.append(proto.frame("L %d %s" % (now, self.lights.decode())))
            return "OK LIGHTS"
        raise proto.Refused("REQUEST", "unsupported")

    def _selftest(self):
        """Sensors read 5 times 20 ms apart (each IR's range of readings, each switch's state),
        then each wheel run forward for 300 ms with the Hall sensor watched: `moved` when it
        reported motion during the run, `still` when it did not, and the motors stopped after.
        Only an idle board does it (the robot moves)."""
        if self.gen is not None or self.upload is not None:
            raise proto.Refused("STATE", self.state())
        sleep = _sleeper()
        lo, hi, sw = [255] * 4, [0] * 4, [0] * 4
        for _ in range(5):
            v = self.hal.sensors()
            for i in range(4):
                r = v["infra%d" % (i + 1)]
                lo[i], hi[i] = min(lo[i], r), max(hi[i], r)
                if v["switch%d" % (i + 1)]:
                    sw[i] = 1
            sleep(20)
        wheels = []
        for left, right in (("slowforward", "stop"), ("stop", "slowforward")):
            self.hal.motors(left, right)
            moved = False
            for _ in range(15):
                sleep(20)
                if not self.hal.sensors()["hall1"]:  # the Hall sensor says "not stuck"
                    moved = True
            self.hal.motors("stop", "stop")
            wheels.append("moved" if moved else "still")
        ir = ",".join("%d-%d" % (lo[i], hi[i]) for i in range(4))
        return "OK SELFTEST ir=%s brush=%s left=%s right=%s" % (ir, "".join(str(b) for b in sw), wheels[0], wheels[1])

    def _data(self, offset, payload):
        up = self.upload
        if up is None:
            raise proto.Refused("STATE", "no-upload")
        have, end = up[2], offset + len(payload)
        if end > up[0]:
            raise proto.Refused("SIZE", str(up[0]))
        if offset > have:
            raise proto.Refused("OFFSET", str(have))
        tmp = self.path + ".new"
        if offset < have:  # a retry of a chunk already received, or one overlapping it
            with open(tmp, "rb") as f:
                f.seek(offset)
                overlap = f.read(min(end, have) - offset)
            if overlap != payload[:len(overlap)]:
                raise proto.Refused("OFFSET", str(have))
            payload = payload[len(overlap):]
        if payload:
            with open(tmp, "ab") as f:
                f.write(payload)
            up[2] += len(payload)
            up[3] = proto.crc32(payload, up[3])
        return "OK DATA %d" % up[2]

    def _commit(self):
        up = self.upload
        if up is None:
            raise proto.Refused("STATE", "no-upload")
        if up[2] != up[0]:
            raise proto.Refused("INCOMPLETE", str(up[2]))
        self.upload = None
        tmp = self.path + ".new"
        crc = up[3]
        if crc != up[1]:
            cplrun.remove_file(tmp)
            raise proto.Refused("CHECKSUM", "%08X" % crc)
        # the new program is in a file beside the stored one and is compiled from there; only a
        # program that compiles replaces the stored one (a rename: atomic)
        up = None
        if self.stored is not None:
            self.stored = (self.stored[0], None)
        try:
            prog = self._compile(tmp)
        except cplrun.CplFault as exc:
            cplrun.remove_file(tmp)
            line, col = exc.pos or (1, 1)
            raise proto.Refused("COMPILE", "%d:%d %s" % (line, col, exc.message))
        except UnicodeError:
            cplrun.remove_file(tmp)
            raise proto.Refused("COMPILE", "1:1 the program is not UTF-8 text")
        except Exception as exc:  # noqa: BLE001 - recursion, memory: refused, never fatal
            cplrun.remove_file(tmp)
            raise proto.Refused("COMPILE", "1:1 the program cannot be compiled (%s)" % type(exc).__name__)
        os.rename(tmp, self.path)  # atomic: a power loss leaves the old program or the new one
        self.stored = (crc, prog)
        return "OK COMMIT %08X" % crc

    def _write(self, dev, word):
        self.sent[dev] = word
        if self.step_cost_ms > 0:  # acts when this step's compute time is over (poll)
            self.step_writes.append((dev, word))
            return
        self._apply(dev, word)

    def _apply(self, dev, word):
        if dev in ("motor1", "motor2"):
            self.applied[dev] = word
            self.hal.motors(self.applied["motor2"], self.applied["motor1"])
        else:
            self.hal.light(dev, word)
            i = int(dev[5:]) - 1
            bit = 49 if word == "on" else 48  # "1" / "0"
            if 0 <= i < 8 and self.lights[i] != bit:
                self.lights[i] = bit
                if self.report_lights:
                    self.events.append(proto.frame("L %d %s" % (self.hal.ticks_ms(), self.lights.decode())))

    # --- time ----------------------------------------------------------------------------------
    def poll(self, now):
        """Run the program's due steps and emit due telemetry: lines to send."""
        out = self.events
        self.events = []
        if self.gen is not None and self.watchdog_ms > 0 and now - self.last_host > self.watchdog_ms:
            self.stop()
        if self.gen is not None and now >= self.next_run:
            self.values.update(self.hal.sensors())
            try:
                ticks = self.stored[1].step(self.gen)
            except cplrun.CplFault as exc:
                out.append(proto.frame("E %d %s" % (now, exc.message)))
                self.stop()
                ticks = None
            except Exception as exc:  # noqa: BLE001 - a program's fault stops it, never the board
                out.append(proto.frame("E %d internal: %s" % (now, type(exc).__name__)))
                self.stop()
                ticks = None
            if ticks is None:
                self.stop()
            else:
                if self.step_cost_ms > 0:
                    self.pending.append((self.next_run + self.step_cost_ms, self.step_writes))
                    self.step_writes = []
                self.next_run += max(ticks, 1) * self.tick_ms + self.step_cost_ms
                if self.next_run < now - 1000:  # fell a second behind (a stall): do not catch up in a burst
                    self.next_run = now
        while self.pending and self.pending[0][0] <= now:
            for dev, word in self.pending.pop(0)[1]:
                self._apply(dev, word)
        st = self.state()
        if st != self.reported:
            self.reported = st
            tell = getattr(self.hal, "board_state", None)
            if tell is not None:
                tell(st)
        if self.events:  # lights changed during this step
            out.extend(self.events)
            self.events = []
        if self.telemetry_ms is not None and now >= self.next_tel:
            v = self.hal.sensors()
            b = [1 if v["switch%d" % i] else 0 for i in range(1, 5)]
            out.append(proto.frame("T %d %d %d %d %d %d %d %d %d %d %d %s %s" % (
                now, self.seq, v["infra1"], v["infra2"], v["infra3"], v["infra4"], b[0], b[1], b[2], b[3],
                1 if v["hall1"] else 0, self.applied["motor2"], self.applied["motor1"])))
            self.seq += 1
            self.next_tel = max(self.next_tel + self.telemetry_ms, now - self.telemetry_ms)
        return out

    def wakeup(self, now):
        """Milliseconds until poll has something to do (at most 50)."""
        if self.events:
            return 0
        t = now + 50
        if self.gen is not None:
            t = min(t, self.next_run)
        if self.pending:
            t = min(t, self.pending[0][0])
        if self.telemetry_ms is not None:
            t = min(t, self.next_tel)
        return max(0, t - now)

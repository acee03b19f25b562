# Runs on the MicroPython unix port (or CPython): `micropython mp_driver.py FIRMWARE_DIR CASES.json
# OUT.json` runs every case's program on the board firmware's CPL (firmware_cpl/firmware/cpl.py),
# one step per input row, and writes [pause, left word, right word] per row. With `loop N` instead
# of CASES.json it runs the first program N steps and prints the heap in use before and after, and
# the microseconds per step.
import json
import sys

sys.path.insert(0, sys.argv[1])
import cplrun as cpl  # noqa: E402 - the board's runtime: it imports the compiler for a compile and drops it

NAMES = ("infra1", "infra2", "infra3", "infra4", "switch1", "switch2", "switch3", "switch4", "hall1")


def values(row):
    v = {}
    for i in range(4):
        v[NAMES[i]] = row[i]
    for i in range(4, 9):
        v[NAMES[i]] = row[i] != 0
    return v


def run_cases(path, out):
    with open(path) as f:
        cases = json.load(f)
    results = []
    for c in cases:
        prog = cpl.Program(c["program"], c.get("int_bits", 32))
        vals = {}
        sent = {"motor1": "stop", "motor2": "stop"}

        def write(dev, word, sent=sent):
            sent[dev] = word
        gen = prog.start(vals.get, write)
        res = []
        for row in c["rows"]:
            vals.update(values(row))
            res.append([prog.step(gen), sent["motor2"], sent["motor1"]])
        results.append(res)
    with open(out, "w") as f:
        json.dump(results, f)


def loop(path, n):
    import gc
    import time
    prog = cpl.Program.load(path)  # as the board compiles an upload: from its file
    vals = values([120, 30, 200, 5, 1, 0, 0, 1, 0])
    sent = {}

    def write(dev, word):
        sent[dev] = word
    gen = prog.start(vals.get, write)
    for _ in range(100):
        prog.step(gen)
    gc.collect()
    before = gc.mem_alloc()
    t0 = time.ticks_us()
    for k in range(n):
        vals["infra1"] = k & 255
        prog.step(gen)
    us = time.ticks_diff(time.ticks_us(), t0)
    gc.collect()
    print(json.dumps({"before": before, "after": gc.mem_alloc(), "us_per_step": us / n, "steps": n,
                      "compiler_resident": "cpl" in sys.modules}))


if sys.argv[2] == "loop":
    loop(sys.argv[3], int(sys.argv[4]))
else:
    run_cases(sys.argv[2], sys.argv[3])

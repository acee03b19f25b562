"""The virtual bench: a reality twin (robots in MuJoCo + board emulators + synthetic overhead camera)."""

CAMERA_LATENCY_S = 0.07
"""The twin camera's pipeline latency, exposure to publish (s); a USB camera's is 50-150 ms."""

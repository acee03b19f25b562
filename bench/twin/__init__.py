"""The virtual bench: a reality twin (plane world + board emulators + synthetic overhead camera)."""

"""The robot side: CPL compiler, parser and interpreter, board protocol, uploader and emulator."""

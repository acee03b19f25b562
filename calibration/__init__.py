"""Calibration: recordings in, a fitted noise envelope out (ArUco tracking, Kalman smoothing, fits)."""

"""The thesis's fixed chassis: dimensions and the peg-plane coordinate system (cm)."""

from __future__ import annotations

# Peg plane (top view): columns 1..28 from the robot's left to its right, rows 1..16 from
# its front to its rear; one peg = 1 cm; the symmetry median lies between columns 14 and 15.
PLANE_COLUMNS = 28
PLANE_ROWS = 16
HALF_COLUMNS = 14
PEG_CM = 1.0
BRICK_HEIGHT_CM = 1.0  # bricks are one peg tall (thesis)
BRICK_SIZES = (4, 6, 8, 12, 16)
SENSOR_BASE_SIZE = 6
BRUSH_LENGTH_CM = 20.0

# Chassis box 8 (left-right) x 16 (front-back) x 6 (tall) cm, centred on the axle.
BOX_LENGTH_CM = 16.0
BOX_WIDTH_CM = 8.0
BOX_HEIGHT_CM = 6.0
BOX_BOTTOM_Z_CM = 4.0
BOX_TOP_Z_CM = BOX_BOTTOM_Z_CM + BOX_HEIGHT_CM  # 10
PLANE_THICKNESS_CM = 1.0
PLANE_TOP_Z_CM = BOX_TOP_Z_CM + PLANE_THICKNESS_CM  # 11: level 1 starts here

# Driven wheels: radius 5 cm (the thesis's sphere model), 2 cm wide, just outside the box.
WHEEL_RADIUS_CM = 5.0
WHEEL_WIDTH_CM = 2.0
WHEEL_Y_CM = BOX_WIDTH_CM / 2 + WHEEL_WIDTH_CM / 2 + 0.5  # 5.5
WHEEL_BASE_CM = 2 * WHEEL_Y_CM  # 11

# Dolly: a 2 x 9 x 0.5 cm tail behind the box carrying a free sphere of radius 1.5 cm.
TAIL_LENGTH_CM = 9.0
TAIL_WIDTH_CM = 2.0
TAIL_THICKNESS_CM = 0.5
TAIL_TOP_Z_CM = 3.5
DOLLY_RADIUS_CM = 1.5
DOLLY_X_CM = -BOX_LENGTH_CM / 2 - TAIL_LENGTH_CM + DOLLY_RADIUS_CM  # -15.5


def cell_center_xy(row: float, column: float) -> tuple[float, float]:
    """Centre of peg cell (row, column) in the robot frame (x forward, y left), cm.

    Fractional rows/columns are allowed (e.g. the centre of a 6-peg sensor base).
    """
    x = BOX_LENGTH_CM / 2 + 0.5 - row * PEG_CM
    y = PLANE_COLUMNS / 2 + 0.5 - column * PEG_CM
    return x, y


def level_z_range(level: int) -> tuple[float, float]:
    """Bottom and top height (cm above the floor) of a brick on `level` (level 1 sits on the plane)."""
    bottom = PLANE_TOP_Z_CM + (level - 1) * BRICK_HEIGHT_CM
    return bottom, bottom + BRICK_HEIGHT_CM

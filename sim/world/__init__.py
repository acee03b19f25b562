"""The MuJoCo world: the only package that imports mujoco."""

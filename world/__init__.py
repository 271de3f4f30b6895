"""The road world: analytic road geometry, OpenDRIVE import, MuJoCo road surface, traffic."""

import os

# mjdrive never renders through dm_control; without this, importing dm_control.mjcf probes for
# an OpenGL display and warns on headless machines.
os.environ.setdefault("MUJOCO_GL", "disable")

"""Vehicle models: typed parameter sets and the MJCF built from them."""

import os

# mjdrive never renders through dm_control; without this, importing dm_control.mjcf probes for
# an OpenGL display and warns on headless machines.
os.environ.setdefault("MUJOCO_GL", "disable")

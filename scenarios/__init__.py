"""Scenario files, the multi-rate runner, metrics, recordings and the `mjdrive` CLI."""

import os

# headless: never let dm_control probe for an OpenGL display (see models/__init__.py)
os.environ.setdefault("MUJOCO_GL", "disable")

"""Benchmarks behind `mjdrive bench` (timing lives here, never in tests)."""

import os

# headless: never let dm_control probe for an OpenGL display (see models/__init__.py)
os.environ.setdefault("MUJOCO_GL", "disable")

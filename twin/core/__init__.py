"""Estimation core: plain numpy/scipy maths.

Nothing under ``twin.core`` may import mujoco (``tests/test_core_purity.py`` checks it),
so the same code runs on a real robot's recordings.
"""

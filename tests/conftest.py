"""Test-wide settings: deterministic property tests (same examples on every run) and a headless backend."""

import os

from hypothesis import settings

os.environ.setdefault("MPLBACKEND", "Agg")

settings.register_profile("slidingmode", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("slidingmode")

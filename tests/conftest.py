"""Test-wide settings: fresh compile caches, deterministic property tests and a headless backend."""

import atexit
import os
import shutil
import tempfile

# Fresh compile caches per test session, set before Numba is imported: a green run never rests on a stale
# cache (subprocesses started by the tests inherit them). A caller's own NUMBA_CACHE_DIR/SLIDINGMODE_CACHE_DIR win.
_CACHE_ROOT = tempfile.mkdtemp(prefix="slidingmode-test-cache-")
atexit.register(shutil.rmtree, _CACHE_ROOT, ignore_errors=True)
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(_CACHE_ROOT, "numba"))
os.environ.setdefault("SLIDINGMODE_CACHE_DIR", os.path.join(_CACHE_ROOT, "slidingmode"))

from hypothesis import settings  # noqa: E402

os.environ.setdefault("MPLBACKEND", "Agg")

settings.register_profile("slidingmode", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("slidingmode")

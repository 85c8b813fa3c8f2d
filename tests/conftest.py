"""Test-wide settings: fresh compile caches, deterministic property tests and a headless backend."""

import atexit
import os
import shutil
import tempfile

# Fresh compile caches per test session, set before Numba is imported, whatever the caller exported: a green
# run never rests on a warm, possibly stale cache (subprocesses started by the tests inherit them). Under
# pytest-xdist the controller makes them and its workers inherit them, so the workers share one fresh cache
# (a loop one worker compiled, the other loads).
if "PYTEST_XDIST_WORKER" not in os.environ:
    _CACHE_ROOT = tempfile.mkdtemp(prefix="slidingmode-test-cache-")
    atexit.register(shutil.rmtree, _CACHE_ROOT, ignore_errors=True)
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(_CACHE_ROOT, "numba")
    os.environ["SLIDINGMODE_CACHE_DIR"] = os.path.join(_CACHE_ROOT, "slidingmode")
    os.environ.pop("SLIDINGMODE_NO_CACHE", None)

from hypothesis import settings  # noqa: E402

os.environ.setdefault("MPLBACKEND", "Agg")

settings.register_profile("slidingmode", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("slidingmode")

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# pytest-xdist workers (scripts/test: one per core): BLAS on one thread each, set before numpy loads it, and
# inherited by the commands the tests start. Two workers' BLAS threads on two cores wait for each other by
# spinning: an eigendecomposition of the lda metric took 7 times the CPU (issue 26).
if os.environ.get("PYTEST_XDIST_WORKER"):
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
    if "numpy" in sys.modules:  # loaded already (by a plugin): limit its pools in place
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)

try:  # first: ezc3d's SWIG overloads (the C3D writer of test_c3d) fail once faiss's SWIG types register first
    import ezc3d  # noqa: F401
except ImportError:  # the C3D tests say so themselves
    pass

sys.path.insert(0, str(Path(__file__).parent))

# the browser tests' Chromium, one per worker session, and a fresh page (context) per test (tests/_browser.py)
from _browser import browser, page  # noqa: E402, F401

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"


def cmu_files(pattern: str) -> list[Path]:
    return sorted(DATA.glob(pattern)) if DATA.is_dir() else []


@pytest.fixture(scope="session")
def cmu_data() -> Path:
    if not DATA.is_dir():
        pytest.skip(f"CMU data not found at {DATA} (tests that read real files need ../shared/data/cmu)")
    return DATA


needs_cmu = pytest.mark.skipif(
    not DATA.is_dir(), reason=f"CMU data not found at {DATA} (needs ../shared/data/cmu beside the checkout)"
)


# ---------------------------------------------------------------------------------------- CI: no silent skips
#: Skip reasons that are legitimate wherever CI runs (what the machine cannot give a test, not what CI
#: forgot to install or check out). Under ``CI=true`` any other skip (no chromium, no ../shared data, an
#: extra not installed...) fails the test instead, so CI never passes by skipping.
EXPECTED_SKIPS = (
    "unshare is not installed",  # no small file system to fill (a container without user namespaces)
    "cannot mount a small tmpfs here",
    "the file system does not take non-UTF-8 names",
)


def _ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def _skip_reason(rep) -> str:
    longrepr = rep.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


def _fail_unexpected_skip(rep) -> None:
    if not (_ci() and rep.skipped and not hasattr(rep, "wasxfail")):
        return
    reason = _skip_reason(rep)
    if any(s in reason for s in EXPECTED_SKIPS):
        return
    rep.outcome = "failed"
    rep.longrepr = (
        f"CI=true: skipped, which CI does not expect: {reason}\n(install or check out what the test needs; a skip "
        "that is legitimate wherever CI runs goes into EXPECTED_SKIPS in tests/conftest.py)"
    )


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _fail_unexpected_skip(outcome.get_result())


def _unexpected_module_skips(stats) -> list:
    """Module-level skips (``importorskip`` at import) CI does not expect: they fail the run at its end."""
    return [r for r in stats.get("skipped", []) if isinstance(r, pytest.CollectReport)
            and not any(s in _skip_reason(r) for s in EXPECTED_SKIPS)]  # fmt: skip


def pytest_sessionfinish(session, exitstatus):
    tr = session.config.pluginmanager.get_plugin("terminalreporter")
    if _ci() and tr is not None and _unexpected_module_skips(tr.stats) and session.exitstatus == 0:
        session.exitstatus = 1


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if _ci():
        for rep in _unexpected_module_skips(terminalreporter.stats):
            terminalreporter.write_line(f"CI=true: FAILED (skipped, which CI does not expect): {rep.nodeid}: "
                                        f"{_skip_reason(rep)}")  # fmt: skip
    skipped = terminalreporter.stats.get("skipped", [])
    reasons: dict[str, int] = {}
    for rep in skipped:
        r = _skip_reason(rep)
        reasons[r] = reasons.get(r, 0) + 1
    where = " (CI=true: any not in EXPECTED_SKIPS fails the run)" if _ci() else ""
    terminalreporter.write_line(f"skipped: {len(skipped)}{where}")
    for r, n in sorted(reasons.items(), key=lambda x: -x[1]):
        terminalreporter.write_line(f"  {n:4d} x {r[:160]}")

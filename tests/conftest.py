import os

from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=15, deadline=None, derandomize=True,  # CI: the same examples every run
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci" if os.environ.get("CI") else "dev")


import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _own_device_locks(tmp_path_factory, monkeypatch):
    """Each test its own folder of device locks (processes it starts share it): tests that
    run side by side on one emulated device must not take each other's port lock."""
    monkeypatch.setenv("SFS_CAM_LOCK_DIR", str(tmp_path_factory.mktemp("locks")))


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: minutes, not seconds (a fresh install); CI runs it")
    config.addinivalue_line("markers", "browser: drives Debian's headless Chromium; CI runs it")


#: files whose tests take minutes together, run first so the two workers (each takes whole
#: files, pyproject.toml) end together: the README's fresh install and main job, collected
#: last, otherwise ran alone on one worker for its last 2-3 minutes
LONG_FIRST = ("tests/test_readme.py", "tests/test_benchmarks.py")


def pytest_collection_modifyitems(config, items):
    """Locally the slow and browser tests are skipped unless asked for (``-m slow``,
    ``-m browser``, or ``CI=1``): CI runs every test. The longest files go first."""
    def rank(item) -> int:
        path = item.nodeid.split("::")[0]
        return LONG_FIRST.index(path) if path in LONG_FIRST else len(LONG_FIRST)

    items.sort(key=rank)  # stable: the rest keep their order
    if os.environ.get("CI") or config.getoption("-m"):
        return
    for item in items:
        for mark in ("slow", "browser"):
            if mark in item.keywords:
                item.add_marker(pytest.mark.skip(reason=f"{mark}: CI runs it (CI=1, or -m {mark})"))

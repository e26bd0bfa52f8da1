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

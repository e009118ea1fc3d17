"""The local backend shares the cores among the jobs it runs side by side."""

import os

import pytest

from gps.utils.cluster import CORES_VARIABLE, usable_cores
from gps.utils.errors import InputError
from pipelines.sweep.backends import Job, LocalBackend


def _cores() -> int:
    return usable_cores()


def test_jobs_side_by_side_get_a_share_of_the_cores(monkeypatch):
    monkeypatch.delenv(CORES_VARIABLE, raising=False)
    total = usable_cores()
    jobs = [Job(f"job{i}", _cores) for i in range(2)]
    assert LocalBackend(1).run(jobs) == [total, total]  # in this process: all of them
    assert LocalBackend(2).run(jobs) == [max(1, total // 2)] * 2


def test_the_core_cap_is_read_and_checked(monkeypatch):
    monkeypatch.setenv(CORES_VARIABLE, "1")
    assert usable_cores() == 1
    monkeypatch.setenv(CORES_VARIABLE, "many")
    with pytest.raises(InputError, match="GPS_GRASP_CORES.*'many'"):
        usable_cores()
    assert os.environ[CORES_VARIABLE] == "many"

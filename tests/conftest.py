"""Test-wide settings: no network, no hub; the ``one_thread`` fixture."""

import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def one_thread():
    """Torch on one thread for the test (small networks: threads only contend on 2 cores);
    a module uses it with ``pytestmark = pytest.mark.usefixtures("one_thread")``."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)

"""Shared fixtures: the test model and its conformance vectors come from the environment
(scripts/test.sh and scripts/test-python.sh make and export them), never from fixed numbers."""

import os

import pytest

import skysvd


def _env_path(name):
    path = os.environ.get(name)
    if not path:
        pytest.skip(f"{name} is not set (scripts/test-python.sh sets it to the small test model)")
    if not os.path.isfile(path):
        pytest.fail(f"{name}={path} does not exist")
    return path


@pytest.fixture(scope="session")
def model_path():
    return _env_path("SKYSVD_TEST_MODEL")


@pytest.fixture(scope="session")
def vectors_path():
    return _env_path("SKYSVD_TEST_VECTORS")


@pytest.fixture(scope="session")
def model(model_path):
    return skysvd.Model.load(model_path)

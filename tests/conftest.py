"""Test fixtures. Any test that starts rclpy must use the `ros_env` fixture: it pins DDS discovery to localhost and
a test-chosen domain (the network rule); the physics tests here import no rclpy."""

import os
import random

import pytest


@pytest.fixture
def ros_env(monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(100, 200)))
    return dict(os.environ)


@pytest.fixture(scope="session")
def seed002():
    from rv_sim_node.params import load_reducer
    return load_reducer("seed002_rv")

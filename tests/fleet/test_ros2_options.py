"""The ROS 2 options: precedence (option, mission, ROS_DOMAIN_ID), PX4's namespaces, and one-line usage errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from uavplan.fleet.errors import UsageError
from uavplan.fleet.mission import Ros2Spec
from uavplan.fleet.ros2 import Ros2Settings, px4_topics, settings_of


def _cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", *args], capture_output=True, text=True,
                          timeout=60, env=env)


def test_the_option_wins_then_the_mission_then_ros_domain_id():
    spec = Ros2Spec(domain_id=4, frame_id="odom", humble=True)
    assert settings_of(spec, domain_id=9, env={"ROS_DOMAIN_ID": "5"}) == Ros2Settings(9, True, "odom")
    assert settings_of(spec, env={"ROS_DOMAIN_ID": "5"}).domain_id == 4
    assert settings_of(Ros2Spec(), env={"ROS_DOMAIN_ID": "5"}).domain_id == 5
    assert settings_of(None, env={}) == Ros2Settings(0, False, "map")


@pytest.mark.parametrize("text", ["abc", "-1", "233"])
def test_a_bad_ros_domain_id_is_named(text):
    with pytest.raises(UsageError, match=rf"ROS_DOMAIN_ID must be a whole number in \[0, 232\], got '{text}'"):
        settings_of(None, env={"ROS_DOMAIN_ID": text})


def test_px4_namespaces_follow_px4s_multi_vehicle_rule():
    assert px4_topics(1) == ("/fmu/in/trajectory_setpoint", "/fmu/in/offboard_control_mode")  # instance 0
    assert px4_topics(3) == ("/px4_2/fmu/in/trajectory_setpoint", "/px4_2/fmu/in/offboard_control_mode")


def test_px4_without_a_run_folder_is_one_line_exit_2(tmp_path: Path):
    proc = _cli("px4", str(tmp_path / "nothing"))
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and "no such folder" in proc.stderr
    (tmp_path / "run").mkdir()
    proc = _cli("px4", str(tmp_path / "run"))
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and "not a uavplan run's summary" in proc.stderr


def test_plan_refuses_ros2_without_publishing(tmp_path: Path):
    proc = _cli("plan", "missions/paper.yaml", "--ros2", "--no-publish", "-o", str(tmp_path / "o"))
    assert proc.returncode == 2 and "--ros2 publishes over Zenoh" in proc.stderr

"""Attack, class 8 of issue 11: a stranger on the local network, and what a run leaves behind.

``hsv up`` with nothing set in the environment must default to discovery on this machine only,
say so, and keep DDS off the network interfaces: a participant that reaches this machine only
through its network address (as a stranger on the LAN does, with discovery SUBNET and this
machine as its static peer) must not find the run. The control case shows that the same
stranger does find a node started with the network open, so the test can fail. The run's
temporary log directory is removed at its end.
"""

import pathlib
import re
import shutil
import subprocess
import sys
import textwrap

import pytest
from attack import Command
from conftest import VENV_BIN


def network_address():
    """An IPv4 address of this machine on a network interface (not loopback), or None."""
    if not shutil.which('ip'):
        return None
    listed = subprocess.run(
        ['ip', '-4', '-o', 'addr', 'show', 'scope', 'global'], capture_output=True, text=True
    ).stdout
    found = re.findall(r'inet (\d+\.\d+\.\d+\.\d+)/', listed)
    return found[0] if found else None


STRANGER = textwrap.dedent(
    """
    import sys, time
    import rclpy
    rclpy.init()
    node = rclpy.create_node('stranger')
    deadline = time.monotonic() + float(sys.argv[1])
    seen = 0
    while time.monotonic() < deadline and not seen:
        rclpy.spin_once(node, timeout_sec=0.2)
        seen = node.count_publishers('/hsv/state')
    print(seen, flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    """
)


def stranger_profile(path, address):
    """A Fast DDS profile that uses only the network interface ``address`` (no shared memory,
    no loopback): a participant on another machine of the LAN, as far as DDS can tell."""
    path.write_text(
        textwrap.dedent(
            f"""\
            <?xml version="1.0" encoding="UTF-8"?>
            <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
              <transport_descriptors>
                <transport_descriptor>
                  <transport_id>lan</transport_id>
                  <type>UDPv4</type>
                  <interfaceWhiteList><address>{address}</address></interfaceWhiteList>
                </transport_descriptor>
              </transport_descriptors>
              <participant profile_name="stranger" is_default_profile="true">
                <rtps>
                  <userTransports><transport_id>lan</transport_id></userTransports>
                  <useBuiltinTransports>false</useBuiltinTransports>
                </rtps>
              </participant>
            </profiles>
            """
        )
    )
    return path


def stranger_sees_the_plant(env, tmp_path, address, seconds):
    environment = dict(env)
    environment.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
        ROS_STATIC_PEERS=address,
        FASTRTPS_DEFAULT_PROFILES_FILE=str(stranger_profile(tmp_path / 'lan.xml', address)),
    )
    result = subprocess.run(
        [sys.executable, '-c', STRANGER, str(seconds)],
        capture_output=True, text=True, env=environment, timeout=seconds + 60,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    return int(result.stdout.strip().splitlines()[-1]) > 0


def user_environment(ros_env):
    """A user's shell: a domain of its own (the tests'), nothing else of ROS set."""
    env = dict(ros_env)
    for name in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTRTPS_DEFAULT_PROFILES_FILE'):
        env.pop(name, None)
    return env


@pytest.mark.skipif(network_address() is None, reason='no network interface besides loopback')
def test_a_stranger_on_the_network_finds_the_open_node_but_not_hsv_up(ros_env, tmp_path):
    address = network_address()
    env = user_environment(ros_env)
    # Control: a plant with the network open (Jazzy's defaults) is found by the stranger.
    open_env = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
    plant = subprocess.Popen(
        [str(VENV_BIN / 'hsv_plant')], env=open_env,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        assert stranger_sees_the_plant(env, tmp_path, address, 30.0)
    finally:
        plant.send_signal(2)
        plant.wait(30)
    # The attack: hsv up with nothing set is invisible from the network.
    with Command(tmp_path, 'up', '--realtime', '--duration', '600', env=env) as command:
        command.wait_for_text('running (')
        text = command.text()
        assert 'discovery LOCALHOST (this machine only, DDS on the loopback interface' in text
        assert not stranger_sees_the_plant(env, tmp_path, address, 10.0)
        assert command.stop_with(2) == 130


def test_hsv_up_removes_its_temporary_log_directory(ros_env, tmp_path):
    result = subprocess.run(
        [str(VENV_BIN / 'hsv'), 'up', '--scenario', 'pitch-step', '--duration', '0.5'],
        capture_output=True, text=True, env=user_environment(ros_env), timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    logs = re.search(r'logs in (\S+), removed at exit\)', result.stderr)
    assert logs, result.stderr
    assert not pathlib.Path(logs.group(1)).exists()
    assert 'discovery LOCALHOST' in result.stderr

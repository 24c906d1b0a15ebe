"""docker/fastdds_udp.xml keeps Fast DDS off shared memory (the containers do not share
/dev/shm). Checked with the venv's Fast DDS (2.14, Jazzy's) on a participant that maps no
/dev/shm/fastrtps_* segment. rmw_fastrtps replaces the transports itself for
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, and the containers use SUBNET, which would send
discovery beyond this machine; OFF keeps the profile's transports and sends nothing."""

import subprocess
import sys

import pytest
from container_helpers import CONTAINER_PATHS

PROFILE = CONTAINER_PATHS['/ws/fastdds_udp.xml']
MAPS_SHARED_MEMORY = """
import rclpy
rclpy.init()
node = rclpy.create_node('shm_probe')
with open('/proc/self/maps') as maps:
    print(any('/dev/shm/fastrtps' in line for line in maps))
node.destroy_node()
rclpy.shutdown()
"""


def maps_shared_memory(env):
    result = subprocess.run(
        [sys.executable, '-c', MAPS_SHARED_MEMORY],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert 'XMLPARSER' not in result.stderr, result.stderr
    return result.stdout.split()[-1] == 'True'


@pytest.mark.parametrize('profile', [True, False], ids=['udp-profile', 'default'])
def test_profile_turns_shared_memory_off(profile, ros_env):
    env = {**ros_env, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'}
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    if profile:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    # Without the profile, the same check sees Fast DDS's shared memory.
    assert maps_shared_memory(env) is not profile

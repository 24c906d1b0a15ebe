"""Who can see and steer a run: this machine only, unless the user asks for the network.

Jazzy's defaults (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, ROS_DOMAIN_ID 0) make a run visible to,
and steerable by, anyone on the local network: DDS has no authentication, so a participant in
the same domain can read every topic, publish setpoints and actuator commands, call the tune,
reset and pause services and set any parameter (gains, model multipliers, the real-time
factor). The command line's ROS clients (``hsv up``, ``demo``, ``step``, ``tune --live``,
``replay``, ``maneuver --ros``) therefore default to discovery on this machine only and, with
Fast DDS, to a transport profile that listens on the loopback interface alone (shared memory
and UDP on 127.0.0.1). A range set by the user (the compose file sets SUBNET for its
containers) and a Fast DDS profile of the user's are left as they are.
"""

import os
from collections.abc import MutableMapping

from hsv_bringup.ros import config_files

RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
PROFILE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
LOOPBACK_PROFILE = 'fastdds_loopback.xml'  # in hsv_bringup's config directory


def local_by_default(environ: MutableMapping[str, str] | None = None) -> str:
    """Set the defaults in ``environ`` (os.environ) before ROS starts; return one line that
    says what the run is exposed to."""
    environ = os.environ if environ is None else environ
    environ.setdefault(RANGE, 'LOCALHOST')
    scope = environ[RANGE].upper()
    fast_dds = environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') == 'rmw_fastrtps_cpp'
    if scope == 'LOCALHOST' and fast_dds and not environ.get(PROFILE):
        environ[PROFILE] = str(config_files.config_file(LOOPBACK_PROFILE))
    domain = environ.get('ROS_DOMAIN_ID') or '0'
    if scope == 'LOCALHOST':
        where = 'this machine only'
        if environ.get(PROFILE, '').endswith(LOOPBACK_PROFILE):
            where += ', DDS on the loopback interface'
        how = f'{RANGE}=SUBNET reaches the network'
    else:
        where = 'the network: anyone in this domain there can watch and steer the run'
        how = f'{RANGE}=LOCALHOST keeps it on this machine'
    return f'ROS 2 domain {domain}, discovery {scope} ({where}; {how})'

"""Offered QoS profiles in rosbag2's version-9 form (policy names as strings, times as sec/nsec).

rosbag2 stores, per topic, the QoS profiles its publishers offered: in ``metadata.yaml`` as a
YAML list, and in the MCAP channel metadata ``offered_qos_profiles`` as that list dumped to a
YAML string. Profiles are taken duck-typed from ``rclpy.qos.QoSProfile`` (or given as dicts),
so this module does not import rclpy.
"""

from collections.abc import Iterable
from typing import Any

import yaml

# rmw's "infinite" duration, as rmw reports it for an unset deadline, lifespan or lease.
INFINITE_NS = 0x7FFF_FFFF_FFFF_FFFF
_POLICY_KEYS = ('history', 'reliability', 'durability', 'liveliness')
_TIME_KEYS = ('deadline', 'lifespan', 'liveliness_lease_duration')


def _time(value: Any) -> dict[str, int]:
    """A duration (rclpy Duration, nanoseconds, or {sec, nsec}) as rosbag2's {sec, nsec}."""
    if isinstance(value, dict):
        return {'sec': int(value['sec']), 'nsec': int(value['nsec'])}
    nanoseconds = int(getattr(value, 'nanoseconds', value))
    if nanoseconds <= 0:
        return {'sec': 0, 'nsec': 0}
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def _policy(value: Any) -> str:
    """A policy (rclpy enum or its rmw name) as its rmw name: ``keep_last``, ``reliable``..."""
    return str(getattr(value, 'short_key', value))


def qos_dict(profile: Any) -> dict[str, Any]:
    """One offered profile (an rclpy ``QoSProfile``, or a dict of its fields) as the ordered dict
    rosbag2 writes."""

    def get(key: str) -> Any:
        return profile[key] if isinstance(profile, dict) else getattr(profile, key)

    return {
        'history': _policy(get('history')),
        'depth': int(get('depth')),
        'reliability': _policy(get('reliability')),
        'durability': _policy(get('durability')),
        'deadline': _time(get('deadline')),
        'lifespan': _time(get('lifespan')),
        'liveliness': _policy(get('liveliness')),
        'liveliness_lease_duration': _time(get('liveliness_lease_duration')),
        'avoid_ros_namespace_conventions': bool(get('avoid_ros_namespace_conventions')),
    }


def default_offer(durability: str = 'volatile', reliability: str = 'reliable') -> dict[str, Any]:
    """The profile rmw reports for an rclpy publisher with default settings."""
    infinite = {'sec': INFINITE_NS // 1_000_000_000, 'nsec': INFINITE_NS % 1_000_000_000}
    return {
        'history': 'unknown',
        'depth': 0,
        'reliability': reliability,
        'durability': durability,
        'deadline': infinite,
        'lifespan': infinite,
        'liveliness': 'automatic',
        'liveliness_lease_duration': infinite,
        'avoid_ros_namespace_conventions': False,
    }


def serialize_profiles(profiles: Iterable[Any]) -> str:
    """The channel-metadata string: the list of profiles dumped as block YAML, no final newline."""
    listed = [qos_dict(p) for p in profiles]
    if not listed:
        return ''
    text = yaml.safe_dump(listed, default_flow_style=False, sort_keys=False)
    return text.rstrip('\n')


def parse_profiles(text: str) -> list[dict[str, Any]]:
    """The list of profile dicts back from a channel-metadata string (version 9 form)."""
    if not text:
        return []
    profiles = yaml.safe_load(text)
    if not isinstance(profiles, list) or not all(isinstance(p, dict) for p in profiles):
        raise ValueError('offered_qos_profiles is not a list of profiles')
    return [qos_dict(p) for p in profiles]

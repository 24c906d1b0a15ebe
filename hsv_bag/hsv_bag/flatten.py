"""Flatten decoded ROS messages into table rows (column name -> scalar) for CSV export.

Times (``builtin_interfaces/Time``) become seconds; a ``sensor_msgs/JointState`` becomes one
column per joint name and quantity (``position.V``, ``velocity.h``...); a DiagnosticArray one
row per status; sequences of numbers one column per index; anything else nested is joined
with dots. Values keep their units (SI and radians throughout the project).
"""

from typing import Any

NS_PER_S = 1_000_000_000
# A table row: column name -> scalar.
Row = dict[str, Any]


def _is_message(value: Any) -> bool:
    return hasattr(value, 'get_fields_and_field_types')


def _is_time(value: Any) -> bool:
    return _is_message(value) and set(value.get_fields_and_field_types()) == {'sec', 'nanosec'}


def time_seconds(value: Any) -> float:
    """Seconds of a builtin_interfaces/Time."""
    return value.sec + value.nanosec / NS_PER_S


def _flatten(value: Any, prefix: str, row: Row) -> None:
    if _is_time(value):
        row[prefix] = time_seconds(value)
    elif _is_message(value):
        for field in value.get_fields_and_field_types():
            _flatten(getattr(value, field), f'{prefix}.{field}' if prefix else field, row)
    elif isinstance(value, (bytes, bytearray)):
        row[prefix] = value.hex()
    elif isinstance(value, str) or not hasattr(value, '__len__'):
        row[prefix] = value
    else:
        for index, item in enumerate(value):
            _flatten(item, f'{prefix}[{index}]', row)


def joint_state_row(msg: Any) -> Row:
    """``stamp`` plus ``position.<name>``, ``velocity.<name>``, ``effort.<name>``."""
    row: Row = {'stamp': time_seconds(msg.header.stamp), 'frame_id': msg.header.frame_id}
    for quantity in ('position', 'velocity', 'effort'):
        values = list(getattr(msg, quantity))
        for index, value in enumerate(values):
            name = msg.name[index] if index < len(msg.name) else str(index)
            row[f'{quantity}.{name}'] = value
    return row


def diagnostic_rows(msg: Any) -> list[Row]:
    """One row per DiagnosticStatus: stamp, name, level, message, hardware id, key=value list."""
    stamp = time_seconds(msg.header.stamp)
    return [
        {
            'stamp': stamp,
            'name': status.name,
            'level': int.from_bytes(status.level, 'little')
            if isinstance(status.level, bytes)
            else int(status.level),
            'message': status.message,
            'hardware_id': status.hardware_id,
            'values': '; '.join(f'{kv.key}={kv.value}' for kv in status.values),
        }
        for status in msg.status
    ]


def message_rows(type_name: str, msg: Any) -> list[Row]:
    """Table rows of one decoded message of ``type_name``."""
    if type_name == 'sensor_msgs/msg/JointState':
        return [joint_state_row(msg)]
    if type_name == 'diagnostic_msgs/msg/DiagnosticArray':
        return diagnostic_rows(msg)
    row: Row = {}
    _flatten(msg, '', row)
    return [row]

"""The topics of the interface contract that bags record by default, with their types."""

CLOCK = '/clock'
STATE = '/hsv/state'
TRIM = '/hsv/trim'
ACTUATORS = '/hsv/actuators'
CMD_PITCH = '/hsv/cmd/pitch'
CMD_ALTITUDE = '/hsv/cmd/altitude'
CMD_VELOCITY = '/hsv/cmd/velocity'
DIAGNOSTICS = '/diagnostics'

# topic -> message type, in the order a recorder subscribes to them (/clock first, so that a
# message and the clock tick of its time, ready together, are taken clock first).
CONTRACT_TYPES = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    STATE: 'sensor_msgs/msg/JointState',
    TRIM: 'sensor_msgs/msg/JointState',
    ACTUATORS: 'sensor_msgs/msg/JointState',
    CMD_PITCH: 'std_msgs/msg/Float64',
    CMD_ALTITUDE: 'std_msgs/msg/Float64',
    CMD_VELOCITY: 'std_msgs/msg/Float64',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}
DEFAULT_TOPICS = tuple(CONTRACT_TYPES)
# Topics whose publishers keep the last message for late subscribers.
TRANSIENT_LOCAL = frozenset((TRIM,))
# Setpoints: what a "setpoints only" replay re-flies on a live plant.
SETPOINTS = (CMD_PITCH, CMD_ALTITUDE, CMD_VELOCITY)

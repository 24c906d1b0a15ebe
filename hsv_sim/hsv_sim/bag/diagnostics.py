"""DiagnosticArray messages for the bag nodes (recorder and replay)."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def diagnostic_array(stamp_ns, name, level, message, values):
    """One-status DiagnosticArray stamped ``stamp_ns`` (simulation time); ``values`` a dict."""
    array = DiagnosticArray()
    array.header.stamp.sec, array.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    status = DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id='hsv_sim',
        values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
    )
    array.status = [status]
    return array

"""Attack, class 9 of issue 11: the smaller ones, on a running graph with the tuner.

- the tuner's ``controller`` parameter set to a node that does not exist: a tune then fails,
  naming that node's service, and never answers that it pushed anywhere;
- a 100 000-character parameter string: refused, and quoted shortened (300 characters) in the
  answer, on /diagnostics and in the node's log;
- the controller stopped (SIGSTOP) in real time: the plant reports WARN, and OK once the
  controller's commands return (SIGCONT).
(``--wait-for-subscribers -5`` and ``--log-dir FILE`` are in test_attack_numbers and
test_attack_outputs.)
"""

import json
import os
import pathlib
import signal

import rclpy
from attack import answer, children, live_run
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_srvs.srv import Trigger


def test_the_smaller_attacks_on_a_running_graph(ros_env, tmp_path):
    with live_run(tmp_path, ros_env, '--tune') as (command, node):
        statuses = []
        node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m: statuses.extend(m.status), 100
        )
        tuner = AsyncParameterClient(node, 'gm_tuner')
        assert tuner.wait_for_services(timeout_sec=60.0)

        # A 100 000-character region: refused, quoted shortened everywhere.
        huge = 'x' * 100_000
        result = answer(node, tuner.set_parameters([Parameter('region_outer', value=huge)]))
        refusal = result.results[0]
        assert not refusal.successful
        assert len(refusal.reason) < 400 and refusal.reason.endswith('characters)')

        # The controller parameter naming a node that does not exist.
        missing = Parameter('controller', value='nonexistent_node')
        assert answer(node, tuner.set_parameters([missing])).results[0].successful
        tune = node.create_client(Trigger, '/gm_tuner/tune')
        assert tune.wait_for_service(timeout_sec=30.0)
        reply = answer(node, tune.call_async(Trigger.Request()), timeout=120.0)
        assert not reply.success
        error = json.loads(reply.message)['error']
        assert 'nonexistent_node/set_parameters_atomically' in error, error
        assert 'pushed_to' not in reply.message

        # The controller stopped in real time, then continued.
        controller = next(
            pid for pid in children(command.pid)
            if b'hsv_controller' in pathlib.Path(f'/proc/{pid}/cmdline').read_bytes()
        )  # fmt: skip
        os.kill(controller, signal.SIGSTOP)
        try:
            command.wait_for_text('no actuator command for', timeout=60.0)
        finally:
            os.kill(controller, signal.SIGCONT)
        command.wait_for_text('actuator commands resumed', timeout=60.0)

        rclpy.spin_once(node, timeout_sec=0.5)
        assert statuses and max(len(s.message) for s in statuses) < 400
        assert all(len(kv.value) < 400 for s in statuses for kv in s.values)
    assert huge not in (tmp_path / 'logs' / 'gm_tuner.log').read_text()

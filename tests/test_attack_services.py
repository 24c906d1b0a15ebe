"""Attack, class 7 of issue 11: 45 concurrent calls to the nodes' services of a running graph.

Clean outcome: every call is answered within the stated time (120 s on this loaded 2-core
machine; a refusal comes at once), done or refused as busy, never lost; the run goes on.
"""

from attack import live_run, spin_until, states_still_come
from rclpy.qos import QoSProfile
from std_srvs.srv import SetBool, Trigger

ANSWER_WITHIN = 120.0  # s, for the whole burst


def test_45_concurrent_service_calls_are_all_answered(ros_env, tmp_path):
    with live_run(tmp_path, ros_env, '--tune', node_name='crowd') as (_, node):
        calls = (
            [('/gm_tuner/tune', Trigger, Trigger.Request())] * 20
            + [('/gm_tuner/certify', Trigger, Trigger.Request())] * 10
            + [('/hsv_plant/pause', SetBool, SetBool.Request(data=False))] * 15
        )
        # One client per service, all its calls at once: the requests queue at the server
        # (rclpy's default depth of 10 dropped most of them). One client per call would
        # race discovery instead: a client sees the server before the server has matched
        # that client's reader of answers, and an answer sent before that match is lost by
        # DDS, whatever the server does.
        # Each client's reader of answers holds every answer of its burst: with the
        # default depth of 10, a burst of quick "busy" answers overwrites the first ones
        # before the client has taken them.
        answers_qos = QoSProfile(depth=len(calls))
        clients = {}
        for name, kind, _ in calls:
            if name not in clients:
                clients[name] = node.create_client(kind, name, qos_profile=answers_qos)
        for client in clients.values():
            assert client.wait_for_service(timeout_sec=60.0), client.srv_name
        spin_until(node, lambda: False, 5.0)
        futures = [clients[name].call_async(request) for name, _, request in calls]
        spin_until(node, lambda: all(f.done() for f in futures), ANSWER_WITHIN)
        unanswered = [calls[i][0] for i, f in enumerate(futures) if not f.done()]
        assert not unanswered, f'{len(unanswered)} calls unanswered: {unanswered}'
        answers = [(calls[i][0], f.result()) for i, f in enumerate(futures)]
        busy = [a for name, a in answers if not a.success and '"busy": true' in a.message]
        done = [a for name, a in answers if a.success]
        assert len(busy) + len(done) == len(calls), [a.message[:200] for _, a in answers]
        assert busy, 'no call was refused as busy: the burst did not overlap'
        assert any(name == '/gm_tuner/tune' and a.success for name, a in answers)
        assert all(a.success for name, a in answers if name == '/hsv_plant/pause')
        states_still_come(node)

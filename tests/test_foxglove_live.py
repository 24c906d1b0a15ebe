"""``hsv up --foxglove``: a protocol client watches, steps and retunes a real run."""

import json
import time

from foxglove_client import FoxgloveClient
from foxglove_run import (
    EMPTY_REQUEST,
    Run,
    channel_ids,
    csv_states,
    decode,
    float64,
    set_bool_request,
    stamp_ns,
    trigger_response,
)
from hsv_bringup.ros.launcher import (
    NodeProcess,
    RosSession,
    executable,
    ros_arguments,
    stop_processes,
)

STATE_NAMES = ['V', 'alpha', 'q', 'h', 'theta', 'beta', 'beta_dot']


def plant_reports(client, diagnostics):
    """The stamps (simulation ns) of the paused plant's reports on /diagnostics so far."""
    stamps = []
    for _, payload in client.messages.get(diagnostics, []):
        array = decode('diagnostic_msgs/msg/DiagnosticArray', payload)
        if any(
            s.name == 'hsv_plant: simulation' and s.message.startswith('paused at')
            for s in array.status
        ):
            stamps.append(stamp_ns(array.header.stamp))
    return stamps


def test_a_foxglove_client_watches_steps_and_retunes_a_run(ros_env, tmp_path):
    csv = tmp_path / 'run.csv'
    with Run(ros_env, tmp_path, '--max-rtf', 10, '--csv', csv) as run:
        run.running()
        client = run.client()
        assert client.subprotocol == 'foxglove.sdk.v1'
        info = client.wait(lambda: client.ops('serverInfo'))[0]
        assert {'clientPublish', 'parameters', 'services', 'time'} <= set(info['capabilities'])

        # Every topic of the run, with its ROS 2 schema, CDR as DDS carries it.
        topics = ['/clock', '/hsv/state', '/hsv/trim', '/hsv/actuators', '/diagnostics']
        ids = channel_ids(client, topics)
        state_channel = client.channels()['/hsv/state']
        assert state_channel['encoding'] == 'cdr'
        assert state_channel['schemaEncoding'] == 'ros2msg'
        assert state_channel['schemaName'] == 'sensor_msgs/msg/JointState'
        assert 'std_msgs/Header header' in state_channel['schema']
        assert 'MSG: builtin_interfaces/Time' in state_channel['schema']

        subscription = client.subscribe(
            [ids[t] for t in ('/hsv/state', '/hsv/trim', '/diagnostics')]
        )
        states = subscription[ids['/hsv/state']]
        client.wait(lambda: len(client.messages.get(states, [])) >= 50, what='states')
        trim_message = client.wait(
            lambda: client.messages.get(subscription[ids['/hsv/trim']]),
            what=f'the trim {subscription} {ids} {list(client.messages)}',
        )
        trim = decode('sensor_msgs/msg/JointState', trim_message[0][1])
        trim = dict(zip(trim.name, trim.position, strict=True))
        assert client.times, 'the server broadcasts simulation time'

        # An altitude step from the Publish panel's side: the vehicle follows it.
        # Sent at once: the bridge holds it until its new publisher reaches the controller.
        client.advertise(1, '/hsv/cmd/altitude')
        client.publish(1, float64(trim['h'] + 50.0))

        def climbed():
            log_time, payload = client.messages[states][-1]
            msg = decode('sensor_msgs/msg/JointState', payload)
            return msg.position[3] > trim['h'] + 40.0

        client.wait(climbed, timeout=90.0, what='the vehicle to climb 40 m')

        # Parameters: read, set, read back; a rejected set keeps the old value.
        kp_h = '/hsv_controller.kp_h'
        old = client.get_parameters([kp_h], 'read')[kp_h]
        assert isinstance(old, float)
        new = old * 1.25
        assert client.set_parameters({kp_h: new}, 'set')[kp_h] == new
        assert client.get_parameters([kp_h], 'read again')[kp_h] == new
        answer = client.set_parameters({kp_h: 1.0e9}, 'too big')
        assert answer[kp_h] == new
        client.wait(
            lambda: any(
                'rejected by hsv_controller' in s and 'out of bounds' in s
                for s in client.statuses()
            ),
            what='the rejection',
        )
        everything = client.get_parameters([], 'all')
        assert '/hsv_controller.mode' in everything
        assert '/gm_tuner.region_pitch' in everything

        # The tuner's service: the JSON answer, and the gains it pushed are now in force; a
        # client watching kp_h is told of the new value without asking.
        client.send_json({'op': 'subscribeParameterUpdates', 'parameterNames': [kp_h]})
        services = client.wait(
            lambda: (
                (s := client.services()) and '/gm_tuner/tune' in s and '/hsv_plant/pause' in s and s
            ),
            what='services',
        )
        assert services['/gm_tuner/tune']['type'] == 'std_srvs/srv/Trigger'
        success, message = trigger_response(
            client.call_service(services['/gm_tuner/tune']['id'], EMPTY_REQUEST, timeout=300.0)
        )
        assert success, message
        report = json.loads(message)
        tuned = report['gains']['kp_h']
        assert client.get_parameters([kp_h], 'tuned')[kp_h] == tuned
        pushed = client.wait(
            lambda: [
                p['value']
                for m in client.ops('parameterValues')
                if 'id' not in m
                for p in m['parameters']
                if p['name'] == kp_h
            ],
            what='the pushed value of kp_h',
        )
        assert pushed[-1] == tuned

        # Pause and resume the plant. Paused, it reports so every second (its heartbeat),
        # stamped with the time it stopped at; over three reports (at least a second of wall
        # time) no state beyond that time comes (states sent before the pause still may: the
        # bridge is the run's last reader).
        pause = services['/hsv_plant/pause']['id']
        diagnostics = subscription[ids['/diagnostics']]
        earlier = len(plant_reports(client, diagnostics))
        client.call_service(pause, set_bool_request(True))
        reports = client.wait(
            lambda: len(found := plant_reports(client, diagnostics)[earlier:]) >= 3 and found,
            what='three reports of the paused plant',
        )
        paused_at = reports[0]
        assert reports == [paused_at] * len(reports)
        assert max(log_time for log_time, _ in client.messages[states]) <= paused_at
        client.call_service(pause, set_bool_request(False))
        client.wait(lambda: client.messages[states][-1][0] > paused_at, what='resumed states')
        received = list(client.messages[states])
        client.close()
        run.stop()

    # Each state the client decoded is the state the plant published (the launcher's own
    # record of the run), logged at its simulation time. On a loaded machine the launcher's
    # collector may miss a state of a fast run: those are compared with nothing.
    published = csv_states(csv)
    assert len(received) > 100
    compared = 0
    for log_time, payload in received:
        msg = decode('sensor_msgs/msg/JointState', payload)
        assert list(msg.name) == STATE_NAMES
        assert stamp_ns(msg.header.stamp) == log_time
        if log_time in published:
            assert list(msg.position) == published[log_time]
            compared += 1
    assert compared >= 0.9 * len(received)


def test_a_setpoint_that_reaches_no_controller_is_refused_not_lost(ros_env, tmp_path):
    """The bridge and a plant, no controller: a valid setpoint (the plant's trim is there) is
    refused with a status once the bridge has waited for the controller's subscription, not
    published to nobody."""
    nodes = [
        NodeProcess(name, [executable(name), *ros_arguments(parameters)], tmp_path / f'{name}.log')
        for name, parameters in (
            ('hsv_plant', {'start_paused': True}),
            ('hsv_foxglove', {'port': 0}),
        )
    ]
    session = RosSession()
    try:
        for node in nodes:
            node.start(ros_env)
        probe = session.node
        deadline = time.monotonic() + 120.0
        while (values := probe.status_values('hsv_foxglove')) is None or 'url' not in values:
            assert all(node.alive() for node in nodes), [node.tail() for node in nodes]
            assert time.monotonic() < deadline, 'the bridge never said where it serves'
            time.sleep(0.2)
        client = FoxgloveClient(values['url'])
        try:
            ids = channel_ids(client, ['/hsv/trim'])
            subscription = client.subscribe([ids['/hsv/trim']])
            trim = decode(
                'sensor_msgs/msg/JointState',
                client.wait(lambda: client.messages.get(subscription[ids['/hsv/trim']]))[0][1],
            )
            trim_h = dict(zip(trim.name, trim.position, strict=True))['h']
            client.advertise(1, '/hsv/cmd/altitude')
            client.publish(1, float64(trim_h + 50.0))
            refusal = client.wait(
                lambda: [s for s in client.statuses() if 'setpoint not sent' in s],
                timeout=60.0,
                what='the refusal',
            )
        finally:
            client.close()
    finally:
        session.close()
        stop_processes(nodes)
    assert refusal[0].endswith(
        'setpoint not sent: hsv_controller not subscribed to /hsv/cmd/altitude after 10 s'
    ), refusal

"""Attack, class 1 of issue 11: stop a command with a signal, as ``timeout``, systemd, a CI
runner's cancel or a script's ``kill`` does, in the foreground and in the background.

Clean outcome: the command ends within a bounded time with exit code 128 + the signal, says so
in one line, prints no traceback, and leaves no node process behind (its nodes stop with it,
their logs free of tracebacks too). The launching commands are tried with both cores busy
(attack.cpu_hogs), and started with the stop signals a shell gives a job, whatever this test
process inherited (attack.Command).
"""

import signal

import pytest
from attack import Command, children, cpu_hogs, gone, handles, kill_all, wait_for
from cli import run_hsv


def assert_stopped_cleanly(command, signum, nodes, last_line):
    code = command.stop_with(signum, timeout=90.0)
    text = command.text()
    assert code == 128 + signum, text
    assert 'Traceback' not in text, text
    assert command.last_line() == last_line, text
    # The launcher waits for its nodes before it exits: none may be left running.
    wait_for(lambda: all(gone(pid) for pid in nodes), 5.0, 'the nodes gone')


@pytest.mark.parametrize(
    ('signum', 'background', 'blocked'),
    [
        (signal.SIGTERM, False, ()),
        (signal.SIGINT, True, ()),
        (signal.SIGHUP, False, ()),
        # Started with its stop signals blocked (a parent's mask, inherited across exec).
        (signal.SIGTERM, False, (signal.SIGTERM, signal.SIGHUP)),
    ],
    ids=['SIGTERM', 'SIGINT-to-a-background-job', 'SIGHUP', 'SIGTERM-inherited-blocked'],
)
def test_hsv_up_in_real_time_stops_on_a_signal_with_its_nodes(
    ros_env, tmp_path, signum, background, blocked
):
    logs = tmp_path / 'logs'
    with cpu_hogs(), Command(
        tmp_path, 'up', '--realtime', '--duration', '600', '--log-dir', logs,
        env=ros_env, background=background, blocked=blocked,
    ) as command:  # fmt: skip
        command.wait_for_text('running (')
        nodes = children(command.pid)
        assert len(nodes) == 2, command.text()  # the plant and the controller
        try:
            name = signal.Signals(signum).name
            assert_stopped_cleanly(command, signum, nodes, f'hsv up: run ended: stopped by {name}')
        finally:
            kill_all(nodes)
    for log in logs.glob('*.log'):
        assert 'Traceback' not in log.read_text(), log.read_text()


def test_hsv_demo_stops_on_sigterm_while_tuning_and_leaves_a_readable_bag(ros_env, tmp_path):
    out = tmp_path / 'demo'
    with cpu_hogs(), Command(tmp_path, 'demo', '--out', out, env=ros_env) as command:
        command.wait_for_text('tuning with the guardian-map service')
        nodes = children(command.pid)
        # The plant with the recorder in its process (hsv_recording_plant), controller, tuner.
        assert len(nodes) == 3, command.text()
        try:
            assert_stopped_cleanly(
                command, signal.SIGTERM, nodes, 'hsv up: run ended: stopped by SIGTERM'
            )
        finally:
            kill_all(nodes)
    assert not (out / 'figures').exists()  # nothing drawn from a run that did not happen
    # The recorder closed its bag on the way out: it opens, with its metadata.
    info = run_hsv('bag', 'info', out / 'bag')
    assert info.returncode == 0, info.stderr


@pytest.mark.parametrize(
    ('args', 'signum'),
    [
        (('step', 'altitude', '+50', '--timeout', '120'), signal.SIGINT),
        (('step', 'altitude', '+50', '--timeout', '120'), signal.SIGTERM),
        (('tune', '--live'), signal.SIGINT),
        (('tune', '--live'), signal.SIGTERM),
    ],
    ids=['step-SIGINT', 'step-SIGTERM', 'tune-live-SIGINT', 'tune-live-SIGTERM'],
)
def test_live_clients_waiting_for_the_graph_stop_on_a_signal(ros_env, tmp_path, args, signum):
    """Nothing runs in this domain: the client waits (up to its timeout) until the signal."""
    with Command(tmp_path, *args, env=ros_env) as command:
        command.wait_in_ros()
        name = signal.Signals(signum).name
        assert_stopped_cleanly(command, signum, [], f'hsv: stopped by {name}')


def test_an_offline_command_stops_on_sigterm(tmp_path):
    with Command(
        tmp_path, 'simulate', '--scenario', 'altitude-velocity', '--duration', '5000'
    ) as command:
        # Its stop handlers are in place (before it builds its parser): a SIGTERM from then
        # on, while it imports, trims or runs (a 5000 s run takes a minute or more), is the
        # clean stop. Before them it would still be the default's silent death.
        wait_for(lambda: handles(command.pid, signal.SIGTERM), 60.0, 'handling SIGTERM')
        assert command.process.poll() is None, command.text()
        assert_stopped_cleanly(command, signal.SIGTERM, [], 'hsv: stopped by SIGTERM')


def test_a_signal_while_the_launcher_joins_ros_closes_what_it_opened(ros_env, monkeypatch):
    """A stop signal that comes while the launcher sets up rclpy (its deferred block) is
    raised as the block ends, before any caller holds the session: the session must close
    itself (executor, spin thread, node, rclpy), or the process aborts or hangs at exit."""
    import os
    import threading

    import rclpy
    from hsv_bringup.ros import launcher, stopping

    class SignalledDuringSetUp(launcher.Supervisor):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            os.kill(os.getpid(), signal.SIGTERM)  # a real signal, mid set-up

    monkeypatch.setattr(launcher, 'Supervisor', SignalledDuringSetUp)
    before = set(threading.enumerate())
    with stopping.installed(), pytest.raises(stopping.Stopped) as stopped:
        launcher.RosSession()
    assert stopped.value.signum == signal.SIGTERM
    assert not rclpy.ok(), 'rclpy was left initialized'
    left = [t for t in set(threading.enumerate()) - before if t.is_alive() and t.daemon]
    assert not left, left


def test_a_stop_that_python_ignores_in_a_callback_is_raised_again(capfd):
    """A signal can land in a callback whose exceptions Python ignores (the weakref callback
    of an import's module lock, as a SIGTERM early in ``hsv simulate`` did): the Stopped
    raised there would be printed as 'Exception ignored' and the stop lost. It is raised
    again, in the command's own flow."""
    import os
    import weakref

    from hsv_bringup.ros import stopping

    class Resource:
        pass

    def signalled(_reference):
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(1000):  # Python runs the handler here, between two steps
            pass

    with stopping.installed(), pytest.raises(stopping.Stopped) as stopped:
        resource = Resource()
        reference = weakref.ref(resource, signalled)
        del resource  # the callback runs, and the handler in it
        os.getpid()  # the command's next call: raised here
        raise AssertionError('the stop was lost')
    assert stopped.value.signum == signal.SIGTERM
    assert reference() is None
    assert 'Exception ignored' not in capfd.readouterr().err

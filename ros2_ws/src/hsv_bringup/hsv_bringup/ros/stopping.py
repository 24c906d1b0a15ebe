"""How every ``hsv`` command stops on a signal: promptly, cleanly, its nodes with it.

SIGINT (Ctrl-C, or ``kill -INT`` of a job a script started in the background, where the shell
had set it to be ignored), SIGTERM (``kill``, ``timeout``, systemd, a CI runner's cancel) and
SIGHUP (the terminal closed; left ignored under ``nohup``) all raise :class:`Stopped` in the
main thread, a KeyboardInterrupt, so that every ``finally`` stops what was started. rclpy's
own handlers stay off (``rclpy.init(signal_handler_options=NO)``, see :func:`rclpy_init`):
they would shut the ROS context down under the command's feet and leave it running blind.

Work that must not be cut in the middle (stopping the nodes, closing a session) runs inside
:func:`deferred`: a signal received there is acted on when it ends. Once a stop is under way a
further signal is not raised again: the stop is bounded (the launcher's, 16 s at most), and a
second Ctrl-C must not leave the nodes orphaned half-way through it.
"""

import contextlib
import signal
import sys
from collections.abc import Callable, Iterator
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Stopped(KeyboardInterrupt):
    """Raised in the main thread by a stop signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """128 + the signal number, as a shell reports a job ended by that signal."""
        return 128 + self.signum


class _State:
    received = None  # the first stop signal received, or None
    raised = False  # Stopped has been raised for it
    deferring = 0  # depth of deferred() blocks
    callbacks: list[Callable[[], object]] = []  # handled_by() callbacks, innermost last
    unraisable_hook: Callable[[Any], object] = sys.unraisablehook  # the one installed() replaced


def _handler(signum, _frame):
    if _State.received is not None:
        return  # a stop is already under way
    _State.received = signum
    if _State.callbacks:
        _State.raised = True  # handled: the callback's owner stops
        _State.callbacks[-1]()
        return
    if not _State.deferring:
        _State.raised = True
        raise Stopped(signum)


def _raise_again(unraisable: Any) -> None:
    """``sys.unraisablehook`` inside :func:`installed`: a :class:`Stopped` that Python had to
    ignore (the handler ran inside a callback whose exceptions go nowhere: the weakref
    callback of an import's module lock, a ``__del__``) would have been printed as
    'Exception ignored' and the stop lost, the command running on. It is raised again at the
    main thread's next call or return outside this hook instead (a profile function, which
    removes itself; not the signal raised again: its handler would run inside this hook,
    where an exception is lost too)."""
    stopped = unraisable.exc_value
    if not (isinstance(stopped, Stopped) and _State.raised):
        _State.unraisable_hook(unraisable)
        return
    hook, previous = sys._getframe(), sys.getprofile()

    def raise_outside_the_hook(frame: Any, _event: str, _arg: Any) -> None:
        if frame is hook:
            return
        sys.setprofile(previous)
        raise Stopped(stopped.signum)

    sys.setprofile(raise_outside_the_hook)


@contextlib.contextmanager
def installed() -> Iterator[None]:
    """Inside the block the stop signals raise :class:`Stopped` (a SIGHUP that ``nohup``
    ignores stays ignored); the previous handlers are restored at its end.

    A stop signal that the parent left blocked (a mask is inherited across exec) is unblocked
    first: a handler alone would never run, and the command would ignore ``kill`` for good.
    Every thread and node process started later inherits the unblocked mask."""
    _State.received, _State.raised, _State.deferring, _State.callbacks = None, False, 0, []
    previous = {}
    for signum in STOP_SIGNALS:
        if signum == signal.SIGHUP and signal.getsignal(signum) == signal.SIG_IGN:
            continue
        previous[signum] = signal.signal(signum, _handler)
    blocked = signal.pthread_sigmask(signal.SIG_UNBLOCK, previous) & set(previous)
    _State.unraisable_hook, sys.unraisablehook = sys.unraisablehook, _raise_again
    try:
        yield
    finally:
        sys.unraisablehook = _State.unraisable_hook
        if blocked:
            signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def received() -> 'Stopped | None':
    """The stop signal received so far (a :class:`Stopped` to raise or inspect), or None."""
    return None if _State.received is None else Stopped(_State.received)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Run the block to its end even if a stop signal comes; raise Stopped after it."""
    _State.deferring += 1
    try:
        yield
    finally:
        _State.deferring -= 1
    if not _State.deferring and _State.received is not None and not _State.raised:
        _State.raised = True
        raise Stopped(_State.received)


@contextlib.contextmanager
def handled_by(callback: Callable[[], object]) -> Iterator[None]:
    """Inside the block a stop signal calls ``callback()`` (e.g. sets an Event that a drain
    loop watches) instead of raising: for work that stops itself at a point of its choosing."""
    _State.callbacks.append(callback)
    try:
        yield
    finally:
        _State.callbacks.pop()


def rclpy_init(**kwargs: Any) -> None:
    """``rclpy.init`` for the command line: without rclpy's signal handlers (this module's stay
    in force), and on this machine only unless the user asked for the network
    (:func:`hsv_bringup.ros.exposure.local_by_default`)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from hsv_bringup.ros import exposure

    exposure.local_by_default()

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO, **kwargs)

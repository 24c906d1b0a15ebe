"""The ``hsv_foxglove`` node: the run on a Foxglove WebSocket, served by the Foxglove SDK.

Foxglove (or Lichtblick) connects to ``ws://<address>:<port>`` (default 127.0.0.1:8765) and
sees every topic of the run as a channel: its ``ros2msg`` schema and the CDR bytes as DDS
delivered them, never decoded and re-encoded, logged at simulation time (the message's own
stamp; unstamped messages at the newest simulation time seen). Clients may publish on the
setpoint topics only, each value checked by the controller's own ``check_setpoint``; they
read and set the parameters of the controller and the tuner through those nodes' parameter
services (so every set meets the node's own validation; a rejected one is answered with a
status message, and the old value stays); they call the tuner's and the plant's services.

Back-pressure. The bridge never slows the lockstep loop nor takes anything from the bag:
- a topic is read only while a client subscribes to its channel: with nobody connected the
  bridge adds no reader to the run's streams;
- the streams are read best effort: the plant and the controller never wait for the bridge
  and keep no sample for it (the recorder's and the controller's reliable readers are
  served as before); what the bridge cannot take in time is lost for the viewer only;
- the bridge runs at a lower CPU priority (nice 10) than the nodes of the run: when the
  machine is busy, the run and the recorder get the CPU and the viewer is the one to lag;
- each client has an outbox of ``client_backlog`` messages in the SDK; when a client reads
  too slowly the oldest data message is dropped for that client alone (the SDK's policy), a
  client that stops reading control messages is disconnected; the bridge reports a client
  whose outbox overflowed on /diagnostics (WARN, naming the client's address), as the SDK
  logs it: at most once every 30 s, for all clients together.
The SDK speaks the Foxglove WebSocket protocol under the subprotocol ``foxglove.sdk.v1``.
"""

import importlib
import ipaddress
import json
import logging
import os
import re
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any, cast

import foxglove
from builtin_interfaces.msg import Time
from foxglove import (
    MessageSchema,
    Parameter,
    ParameterType,
    Schema,
    Service,
    ServiceSchema,
    StatusLevel,
)
from foxglove.websocket import Capability, ChannelView, Client, ClientChannel, ServerListener
from hsv_bag.definitions import first_field_is_time, message_definition, share_directory
from hsv_bag.errors import BagError
from hsv_bag.ros import messages
from hsv_controller.setpoints import check_setpoint
from hsv_sim.ros import runtime as rc
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_parameter_events,
)
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hsv_bag import cdr
from hsv_bringup.ros import live
from hsv_controller import loops

NAME = 'hsv_foxglove'
SUBPROTOCOL = 'foxglove.sdk.v1'
SETPOINT_TYPE = 'std_msgs/msg/Float64'
SETPOINT_ENCODINGS = ('cdr', 'json')
# Services a client may call: the tuner's and the plant's (docs/ros_interface.md), relative
# names (those of the bridge's vehicle, in its namespace); clients see the full names.
SERVICE_TYPES = {
    'gm_tuner/tune': 'std_srvs/srv/Trigger',
    'hsv_plant/reset': 'std_srvs/srv/Trigger',
    'hsv_plant/pause': 'std_srvs/srv/SetBool',
}
# ROS infrastructure topics stamped with their node's clock, which is the wall clock for the
# plant (it owns simulation time): logged at the newest simulation time instead.
WALL_STAMPED_TOPICS = frozenset(('/rosout', '/parameter_events'))
# The streams, read best effort: the writers never wait for the bridge nor keep samples for it.
VIEW_QOS = QoSProfile(
    depth=100, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST
)
FORWARD_PERIOD = 0.01  # s between two drains of the subscribed topics
# Wall s a client's setpoint waits for its publisher to match the topic's subscriptions, and
# the period of the look.
SETPOINT_MATCH_TIMEOUT = 10.0
MATCH_POLL = 0.01
TIME_BROADCAST_PERIOD = 0.05  # wall s between two time messages to the clients
SDK_LOGGER = 'foxglove'
# SDK log lines the bridge follows (foxglove-sdk 0.30.3; the slow-client test checks them).
_REGISTERED = re.compile(r'^Registered client (\S+)')
_UNREGISTERED = re.compile(r'^Unregistered client (\S+)')
_OUTBOX_FULL = re.compile(r'^outbox for client (\S+) full')

PARAMETER_DOCS = {
    'address': 'interface to serve on (127.0.0.1: this machine only; 0.0.0.0: every '
    'interface, so anyone who reaches it can step and retune the vehicle)',
    'port': 'TCP port of the WebSocket (0: any free port, reported on /diagnostics)',
    'client_backlog': 'messages queued per client; beyond, the oldest is dropped for it',
    'max_client_message': 'largest message a client may publish on a setpoint topic, bytes',
    'discovery_period': 'wall seconds between two looks at the graph for new topics',
    'parameter_nodes': 'nodes whose parameters clients read and set',
    'call_timeout': 'wall seconds a parameter or service call may take (tuning: minutes)',
}
DEFAULTS = {
    'address': '127.0.0.1',
    'port': 8765,
    'client_backlog': 1024,
    'max_client_message': 1024,
    'discovery_period': 1.0,
    'parameter_nodes': ['hsv_controller', 'gm_tuner'],
    'call_timeout': 300.0,
}


def is_loopback(address: str) -> bool:
    """True if ``address`` is a loopback address or ``localhost``."""
    if address == 'localhost':
        return True
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return False


def check_settings(values: Mapping[str, Any]) -> dict[str, Any]:
    """The bridge's parameters as a dict, ValueError naming the first bad one."""
    if not isinstance(values['address'], str) or not values['address']:
        raise ValueError(f'address must be a host address, not {values["address"]!r}')
    if not isinstance(values['port'], int) or not 0 <= values['port'] <= 65535:
        raise ValueError(f'port must be an integer in 0..65535, not {values["port"]!r}')
    for name in ('client_backlog', 'max_client_message'):
        if not isinstance(values[name], int) or values[name] < 1:
            raise ValueError(f'{name} must be an integer >= 1, not {values[name]!r}')
    for name in ('discovery_period', 'call_timeout'):
        if not isinstance(values[name], float | int) or not values[name] > 0.0:
            raise ValueError(f'{name} must be > 0 s, not {values[name]!r}')
    nodes = values['parameter_nodes']
    if not isinstance(nodes, list) or not all(isinstance(n, str) and n for n in nodes):
        raise ValueError(f'parameter_nodes must be a list of node names, not {nodes!r}')
    return dict(values)


# -- parameters: names and values between ROS and Foxglove ---------------------------------


def parameter_name(node: str, name: str) -> str:
    """The Foxglove name of a node's parameter: ``/node.name``."""
    return f'/{node}.{name}'


def split_parameter_name(full_name: str, nodes: Iterable[str]) -> tuple[str, str]:
    """(node, name) of a Foxglove parameter name; ValueError if it names no served node."""
    node, dot, name = full_name.lstrip('/').partition('.')
    if not dot or not name or node not in nodes:
        raise ValueError(
            f'unknown parameter {full_name!r}: parameters are /node.name with node one of '
            f'{list(nodes)}'
        )
    return node, name


def foxglove_parameter(full_name: str, parameter: RosParameter) -> Parameter:
    """A foxglove Parameter of an rclpy Parameter's value (floats marked as float64)."""
    value = parameter.value
    if parameter.type_ == RosParameter.Type.DOUBLE:
        return Parameter(full_name, value=float(value), type=ParameterType.Float64)
    if parameter.type_ == RosParameter.Type.DOUBLE_ARRAY:
        return Parameter(
            full_name, value=[float(v) for v in value], type=ParameterType.Float64Array
        )
    if parameter.type_ == RosParameter.Type.NOT_SET:
        return Parameter(full_name)
    return Parameter(full_name, value=list(value) if isinstance(value, list | tuple) else value)


def ros_parameter(name: str, value: Any) -> RosParameter:
    """The rclpy Parameter of a value sent by a client; ValueError for a kind ROS lacks."""
    if value is None:
        raise ValueError(f'parameter {name}: no value given')
    if isinstance(value, list) and not value:
        raise ValueError(f'parameter {name}: an empty array has no ROS type')
    if isinstance(value, dict | bytes):
        raise ValueError(f'parameter {name}: a {type(value).__name__} has no ROS parameter type')
    try:
        return RosParameter(name, value=value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'parameter {name}: {exc}') from None


# -- messages: setpoints, services ----------------------------------------------------------


def setpoint_value(encoding: str, data: bytes) -> float:
    """The ``data`` of a std_msgs/Float64 sent by a client in ``encoding``; ValueError if bad."""
    if encoding == 'cdr':
        try:
            return deserialize_message(bytes(data), Float64).data
        except Exception as exc:  # the C deserializer raises plain exceptions on bad data
            raise ValueError(f'not a CDR std_msgs/msg/Float64: {exc}') from None
    try:
        message = json.loads(bytes(data))
    except ValueError as exc:
        raise ValueError(f'not JSON: {exc}') from None
    if not isinstance(message, dict) or set(message) != {'data'}:
        raise ValueError(f'a std_msgs/msg/Float64 in JSON is {{"data": number}}, not {message!r}')
    return message['data']


def service_definitions(type_name: str) -> tuple[str, str]:
    """(request, response) ``ros2msg`` texts of a service type such as std_srvs/srv/Trigger."""
    package, _, name = type_name.partition('/srv/')
    path = share_directory(package) / 'srv' / f'{name}.srv'
    try:
        text = path.read_text()
    except OSError:
        raise BagError(f'service type {type_name} is not installed ({path})') from None
    request, _, response = text.partition('\n---')
    return request.strip('\n') + '\n', response.strip('\n') + '\n'


def service_class(type_name: str) -> Any:
    """The generated class of ``pkg/srv/Name``."""
    package, _, name = type_name.partition('/srv/')
    return getattr(importlib.import_module(f'{package}.srv'), name)


def _wait(future, timeout, what):
    """The result of an rclpy future completed by the node's executor; TimeoutError if late."""
    done = threading.Event()
    future.add_done_callback(lambda _f: done.set())
    if not done.wait(timeout):
        future.cancel()
        raise TimeoutError(f'{what}: no answer in {timeout:g} s')
    return future.result()


# -- the streams ---------------------------------------------------------------------------


class StreamForwarder:
    """Reads the subscribed topics off the executor and logs their CDR bytes to the channels.

    A hidden node of its own, outside the executor, holds one raw subscription per topic that
    a client subscribes to, drained every FORWARD_PERIOD by one thread; the SDK's callbacks
    only ask for a topic to be opened or closed, the thread does it.
    """

    def __init__(self, context_node: Node, on_time: Callable[[int | None], object]) -> None:
        self.node = Node('_hsv_foxglove_streams', context=context_node.context)
        self._on_time = on_time
        self._lock = threading.Lock()
        self._wanted: dict[str, Any] = {}  # topic -> (type name, channel), guarded by _lock
        # topic -> (subscription, channel, message class, stamped); thread only
        self._open: dict[str, Any] = {}
        self._changed = threading.Event()
        self._stop = threading.Event()
        self.forwarded: dict[str, int] = {}  # topic -> messages logged
        # topic -> messages the bridge missed (gaps in the publisher's sequence)
        self.lost: dict[str, int] = {}
        self._sequences: dict[str, int] = {}  # topic -> last publication sequence number taken
        self.sim_time_ns: int | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def want(self, topic: str, type_name: str, channel: Any, qos: QoSProfile) -> None:
        with self._lock:
            self._wanted[topic] = (type_name, channel, qos)
        self._changed.set()

    def drop(self, topic: str) -> None:
        with self._lock:
            self._wanted.pop(topic, None)
        self._changed.set()

    def _apply(self) -> None:
        with self._lock:
            wanted = dict(self._wanted)
        for topic in [t for t in self._open if t not in wanted]:
            subscription = self._open.pop(topic)[0]
            self.node.destroy_subscription(subscription)
            self._sequences.pop(topic, None)
        for topic, (type_name, channel, qos) in wanted.items():
            if topic in self._open:
                continue
            message_class = messages.message_class(type_name)
            subscription = self.node.create_subscription(
                message_class, topic, lambda _msg: None, qos, raw=True
            )
            stamped = topic not in WALL_STAMPED_TOPICS and first_field_is_time(type_name)
            self._open[topic] = (subscription, channel, message_class, stamped)

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._changed.is_set():
                self._changed.clear()
                self._apply()
            if not self._open:
                self._changed.wait(0.5)  # nothing subscribed: sleep until a client asks
                continue
            for topic, (subscription, channel, message_class, stamped) in self._open.items():
                count = 0
                while True:
                    with subscription.handle:
                        taken = subscription.handle.take_message(message_class, True)
                    if taken is None:
                        break
                    data, info = taken
                    self._count_gap(topic, subscription, info.get('publication_sequence_number'))
                    stamp = cdr.leading_stamp(data) if stamped else None
                    if stamp is not None and (self.sim_time_ns is None or stamp > self.sim_time_ns):
                        self.sim_time_ns = stamp
                    channel.log(data, log_time=stamp if stamp is not None else self._now())
                    count += 1
                if count:
                    self.forwarded[topic] = self.forwarded.get(topic, 0) + count
            self._on_time(self.sim_time_ns)
            # One wake-up per batch, not per message: far less CPU taken from the run.
            self._stop.wait(FORWARD_PERIOD)

    def _count_gap(self, topic: str, subscription: Any, sequence: int) -> None:
        """Count what the best-effort reader missed: gaps in the sequence numbers of the
        topic's publisher (one publisher only: the numbers of several interleave)."""
        last = self._sequences.get(topic)
        self._sequences[topic] = sequence
        if sequence is None or last is None or sequence <= last + 1:
            return
        if subscription.get_publisher_count() == 1:
            self.lost[topic] = self.lost.get(topic, 0) + sequence - last - 1

    def _now(self):
        return self.sim_time_ns or 0

    def close(self) -> None:
        self._stop.set()
        self._changed.set()
        self._thread.join(timeout=5.0)
        self.node.destroy_node()


class ClientWatch(logging.Handler):
    """Follows the SDK's log for the clients that connect and those whose outbox overflows
    (the SDK drops the oldest message for such a client, and says so only in its log)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self._lock = threading.Lock()
        self.connected: set[str] = set()
        self.overflows: dict[str, int] = {}  # client address -> times its outbox was found full
        self.new_overflows: set[str] = set()  # since the last report

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        with self._lock:
            if match := _REGISTERED.match(text):
                self.connected.add(match.group(1))
            elif match := _UNREGISTERED.match(text):
                self.connected.discard(match.group(1))
            elif match := _OUTBOX_FULL.match(text):
                address = match.group(1)
                self.overflows[address] = self.overflows.get(address, 0) + 1
                self.new_overflows.add(address)

    def take(self) -> tuple[list[str], dict[str, int], list[str]]:
        """(connected addresses, {address: overflows}, addresses overflowing since last take)."""
        with self._lock:
            fresh, self.new_overflows = self.new_overflows, set()
            return sorted(self.connected), dict(self.overflows), sorted(fresh)


# -- the node ------------------------------------------------------------------------------


class HsvFoxglove(Node):
    """Serves the run on a Foxglove WebSocket; the Foxglove SDK's server listener."""

    def __init__(self) -> None:
        super().__init__(NAME)
        for name, doc in PARAMETER_DOCS.items():
            rc.declare(self, name, DEFAULTS[name], doc)
        self.settings = check_settings({n: self.get_parameter(n).value for n in DEFAULTS})
        self.diagnostics = rc.DiagnosticsReporter(self, 'foxglove', self._sim_stamp)
        self._lock = threading.Lock()
        self._trim: dict[str, float] | None = None
        self._trim_stamp = None
        self.create_subscription(JointState, rc.TOPIC_TRIM, self._on_trim, rc.LATCHED_QOS)
        # topic -> (type name, foxglove Channel, QoS to read it with)
        self._channels: dict[str, tuple[str, Any, QoSProfile]] = {}
        self._channel_topics: dict[int, str] = {}  # channel id -> topic
        self._subscribers: dict[str, set[int]] = {}  # topic -> client ids subscribed
        # (client id, client channel id) -> (topic, encoding)
        self._client_channels: dict[tuple[int, int], tuple[str, str]] = {}
        self._setpoint_publishers: dict[str, Any] = {}
        # Full name -> type of the served services, and their clients by full name.
        self._service_types = {
            self.resolve_service_name(name): type_name for name, type_name in SERVICE_TYPES.items()
        }
        self._service_clients: dict[str, Any] = {}
        self._watched_parameters: set[str] = set()
        self.create_subscription(
            ParameterEvent,
            '/parameter_events',
            self._on_parameter_event,
            qos_profile_parameter_events,
        )
        self._parameter_clients = {
            node: AsyncParameterClient(self, node) for node in self.settings['parameter_nodes']
        }
        # Full node name (as parameter events name it) -> served node (this vehicle's).
        self._parameter_node_names = {
            self.resolve_service_name(node): node for node in self.settings['parameter_nodes']
        }
        self.rejected = 0
        self.setpoints = 0
        self._last_time_broadcast = 0.0
        self._missed_reported = 0
        self._watch = ClientWatch()
        logger = logging.getLogger(SDK_LOGGER)
        logger.setLevel(logging.INFO)
        logger.addHandler(self._watch)
        if not logging.getLogger().handlers:
            logging.basicConfig(format='[foxglove-sdk] %(levelname)s %(name)s: %(message)s')
        foxglove.set_log_level('INFO')
        self.forwarder = StreamForwarder(self, self._broadcast_time)
        try:
            self.server = self._start_server()
        except RuntimeError as exc:  # FoxgloveError: the address or the port cannot be had
            self.forwarder.close()
            logging.getLogger(SDK_LOGGER).removeHandler(self._watch)
            address, port = self.settings['address'], self.settings['port']
            raise ValueError(f'cannot serve on {address}:{port}: {exc}') from None
        self._advertised_services: set[str] = set()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.settings['discovery_period'], self._discover, clock=steady)
        self.create_timer(1.0, self._heartbeat, clock=steady)
        address = self.settings['address']
        if not is_loopback(address):
            self.diagnostics.report(
                rc.WARN,
                f'serving on {address}, not this machine only: whoever reaches port '
                f'{self.server.port} can step and retune the vehicle',
            )
        self._discover()
        self._heartbeat()

    def _start_server(self):
        return foxglove.start_server(
            name='hsv simulator',
            host=self.settings['address'],
            port=self.settings['port'],
            capabilities=[
                Capability.ClientPublish,
                Capability.Parameters,
                Capability.Services,
                Capability.Time,
            ],
            # The SDK calls only the callbacks a listener defines; the Protocol lists them all.
            server_listener=cast(ServerListener, self),
            supported_encodings=list(SETPOINT_ENCODINGS),
            message_backlog_size=self.settings['client_backlog'],
        )

    # -- graph ---------------------------------------------------------------------------

    def _discover(self) -> None:
        """Advertise a channel per topic of the graph and the services that exist; retire
        the channels of topics that are gone."""
        topics = {}
        for topic, types in self.get_topic_names_and_types():
            if len(types) == 1:
                topics[topic] = types[0]
        with self._lock:
            for topic in [t for t in self._channels if topics.get(t) != self._channels[t][0]]:
                _, channel, _ = self._channels.pop(topic)
                self._channel_topics.pop(channel.id(), None)
                self.forwarder.drop(topic)
                channel.close()
            for topic, type_name in topics.items():
                if topic in self._channels:
                    continue
                qos = self._view_qos(topic)
                if qos is None:
                    continue  # its publishers not yet known: at the next look
                try:
                    schema = message_definition(type_name).encode()
                except BagError as exc:
                    self.get_logger().warning(f'{topic} not served: {exc}')
                    continue
                channel = foxglove.Channel(
                    topic,
                    message_encoding='cdr',
                    schema=Schema(name=type_name, encoding='ros2msg', data=schema),
                )
                self._channels[topic] = (type_name, channel, qos)
                self._channel_topics[channel.id()] = topic
        services = {name for name, _ in self.get_service_names_and_types()}
        new = [
            name
            for name in self._service_types
            if name in services and name not in self._advertised_services
        ]
        if new:
            self.server.add_services([self._service(name) for name in new])
            self._advertised_services.update(new)

    def _view_qos(self, topic):
        """Best effort for the streams; reliable and transient local for a latched topic, so
        that a client also sees what was published before it came (the trim). None while the
        topic has no publisher (it is seen through its subscribers), except for the setpoints,
        which the users publish, volatile."""
        infos = self.get_publishers_info_by_topic(topic)
        if not infos:
            return VIEW_QOS if topic in loops.LAW.setpoint_topics(self.get_namespace()) else None
        if all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
            return rc.LATCHED_QOS
        return VIEW_QOS

    def _service(self, name):
        type_name = self._service_types[name]
        request, response = service_definitions(type_name)

        def schema(text, part):
            return MessageSchema(
                encoding='cdr',
                schema=Schema(name=f'{type_name}_{part}', encoding='ros2msg', data=text.encode()),
            )

        self._service_clients[name] = (
            self.create_client(service_class(type_name), name),
            service_class(type_name),
        )
        return Service(
            name,
            schema=ServiceSchema(
                type_name, request=schema(request, 'Request'), response=schema(response, 'Response')
            ),
            handler=self._call_service,
        )

    # -- server listener: subscriptions --------------------------------------------------

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        with self._lock:
            topic = self._channel_topics.get(channel.id)
            if topic is None:
                return
            self._subscribers.setdefault(topic, set()).add(client.id)
            type_name, fox_channel, qos = self._channels[topic]
        self.forwarder.want(topic, type_name, fox_channel, qos)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        with self._lock:
            topic = self._channel_topics.get(channel.id)
            clients = self._subscribers.get(topic, set()) if topic is not None else set()
            clients.discard(client.id)
            if topic is None or clients:
                return
        self.forwarder.drop(topic)

    # -- server listener: client publishing ----------------------------------------------

    def on_client_advertise(self, client: Client, channel: ClientChannel) -> None:
        try:
            topics = loops.LAW.setpoint_topics(self.get_namespace())
            if channel.topic not in topics:
                raise ValueError(
                    f'{channel.topic} is not a setpoint topic; clients publish only on '
                    f'{", ".join(topics)}'
                )
            if channel.encoding not in SETPOINT_ENCODINGS:
                raise ValueError(
                    f'encoding {channel.encoding!r} on {channel.topic}: use one of '
                    f'{list(SETPOINT_ENCODINGS)}'
                )
            if channel.schema_name and channel.schema_name not in (
                SETPOINT_TYPE,
                'std_msgs/Float64',
            ):
                raise ValueError(
                    f'{channel.topic} carries {SETPOINT_TYPE}, not {channel.schema_name}'
                )
        except ValueError as exc:
            self._refuse(client, f'advertise refused: {exc}')
            return
        with self._lock:
            self._client_channels[(client.id, channel.id)] = (channel.topic, channel.encoding)
            if channel.topic not in self._setpoint_publishers:
                self._setpoint_publishers[channel.topic] = self.create_publisher(
                    Float64, channel.topic, rc.COMMAND_QOS
                )

    def on_client_unadvertise(self, client: Client, client_channel_id: int) -> None:
        with self._lock:
            self._client_channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client: Client, client_channel_id: int, data: bytes) -> None:
        with self._lock:
            advertised = self._client_channels.get((client.id, client_channel_id))
            trim = self._trim
        try:
            if advertised is None:
                raise ValueError(
                    f'channel {client_channel_id} was not accepted (not a setpoint topic)'
                )
            topic, encoding = advertised
            limit = self.settings['max_client_message']
            if len(data) > limit:
                raise ValueError(f'{len(data)} bytes on {topic}; at most {limit} are accepted')
            loop = loops.LAW.setpoint_topics(self.get_namespace())[topic]
            if trim is None:
                raise ValueError('no trim received yet')
            # The controller's own check: what passes here, the controller takes.
            trim_value = loops.LAW.loop(loop).trim_value(trim)
            value = check_setpoint(loop, setpoint_value(encoding, data), trim_value)
        except ValueError as exc:
            self._refuse(client, f'setpoint rejected: {exc}')
            return
        try:
            publisher = self._matched_setpoint_publisher(topic)
        except ValueError as exc:
            self._refuse(client, f'setpoint not sent: {exc}')
            return
        publisher.publish(Float64(data=value))
        self.setpoints += 1

    def _matched_setpoint_publisher(self, topic: str) -> Any:
        """The publisher of ``topic`` once it reaches the controller and every other
        subscription of the topic (a recorder's): created at the client's advertise, it may
        not have matched them yet when the first message follows at once, and a volatile
        setpoint sent before would be lost to them. ValueError if it has not within
        :data:`SETPOINT_MATCH_TIMEOUT` s."""
        publisher = self._setpoint_publishers[topic]
        deadline = time.monotonic() + SETPOINT_MATCH_TIMEOUT
        while absent := live.unmatched(self, publisher, topic)[0]:
            if time.monotonic() >= deadline:
                raise ValueError(
                    f'{", ".join(absent)} not subscribed to {topic} after '
                    f'{SETPOINT_MATCH_TIMEOUT:g} s'
                )
            time.sleep(MATCH_POLL)
        return publisher

    # -- server listener: parameters -----------------------------------------------------

    def on_get_parameters(
        self, client: Client, param_names: list[str], request_id: str | None = None
    ) -> list[Parameter]:
        try:
            return self._read_parameters(param_names)
        except (TimeoutError, ValueError) as exc:
            self._refuse(client, f'get parameters failed: {exc}')
            return []

    def on_set_parameters(
        self, client: Client, parameters: list[Parameter], request_id: str | None = None
    ) -> list[Parameter]:
        nodes = self.settings['parameter_nodes']
        by_node: dict[str, list] = {}
        names = []
        for parameter in parameters:
            try:
                node, name = split_parameter_name(parameter.name, nodes)
                names.append(parameter.name)
                by_node.setdefault(node, []).append(ros_parameter(name, parameter.get_value()))
            except ValueError as exc:
                self._refuse(client, f'set parameter refused: {exc}')
        for node, changes in by_node.items():
            try:
                results = _wait(
                    self._parameter_clients[node].set_parameters(changes),
                    self.settings['call_timeout'],
                    f'/{node}/set_parameters',
                ).results
            except TimeoutError as exc:
                self._refuse(client, f'set parameters failed: {exc}')
                continue
            for change, result in zip(changes, results, strict=True):
                if not result.successful:
                    self._refuse(
                        client,
                        f'{parameter_name(node, change.name)} rejected by {node}: {result.reason}',
                    )
        # The values now in force: the new ones, or the old ones where a set was rejected.
        try:
            return self._read_parameters(names) if names else []
        except (TimeoutError, ValueError) as exc:
            self._refuse(client, f'reading back parameters failed: {exc}')
            return []

    def _read_parameters(self, full_names):
        """foxglove Parameters of ``full_names`` (all of every served node if empty)."""
        nodes = self.settings['parameter_nodes']
        wanted: dict[str, list[str]] = {}
        for full_name in full_names:
            try:
                node, name = split_parameter_name(full_name, nodes)
            except ValueError:
                continue  # another server's parameter: not ours to answer
            wanted.setdefault(node, []).append(name)
        timeout = self.settings['call_timeout']
        if not full_names:
            for node in nodes:
                client = self._parameter_clients[node]
                if not client.services_are_ready():
                    continue
                listing = _wait(client.list_parameters(), timeout, f'/{node}/list_parameters')
                wanted[node] = sorted(listing.result.names)
        found = []
        for node, names in wanted.items():
            client = self._parameter_clients[node]
            if not names or not client.services_are_ready():
                continue
            answer = _wait(client.get_parameters(names), timeout, f'/{node}/get_parameters')
            for name, value in zip(names, answer.values, strict=True):
                parameter = RosParameter.from_parameter_msg(ParameterMsg(name=name, value=value))
                found.append(foxglove_parameter(parameter_name(node, name), parameter))
        return found

    def on_parameters_subscribe(self, param_names: list[str]) -> None:
        with self._lock:
            self._watched_parameters.update(param_names)

    def on_parameters_unsubscribe(self, param_names: list[str]) -> None:
        with self._lock:
            self._watched_parameters.difference_update(param_names)

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        """Push the new values of watched parameters (a set from Foxglove, from ``ros2 param``,
        the tuner pushing gains) to the clients that subscribed to them."""
        node = self._parameter_node_names.get(event.node)
        if node is None:
            return
        with self._lock:
            watched = set(self._watched_parameters)
        changed = []
        for message in (*event.new_parameters, *event.changed_parameters):
            full_name = parameter_name(node, message.name)
            if full_name in watched:
                changed.append(
                    foxglove_parameter(full_name, RosParameter.from_parameter_msg(message))
                )
        if changed:
            self.server.publish_parameter_values(changed)

    # -- server listener: services -------------------------------------------------------

    def _call_service(self, request):
        """Handler of every served service: CDR in, the ROS service, CDR out. An exception
        is sent to the client as the protocol's serviceCallFailure."""
        client, service_type = self._service_clients[request.service_name]
        if request.encoding != 'cdr':
            raise ValueError(f'encoding {request.encoding!r}: services take cdr')
        try:
            ros_request = deserialize_message(bytes(request.payload), service_type.Request)
        except Exception as exc:  # the C deserializer raises plain exceptions on bad data
            raise ValueError(
                f'not a CDR {self._service_types[request.service_name]} request'
            ) from exc
        if not client.service_is_ready():
            raise RuntimeError(f'{request.service_name} is not available')
        answer = _wait(
            client.call_async(ros_request), self.settings['call_timeout'], request.service_name
        )
        return serialize_message(answer)

    # -- time, trim, health --------------------------------------------------------------

    def _on_trim(self, msg: JointState) -> None:
        try:
            values = rc.trim_values(msg)
        except ValueError as exc:
            self.diagnostics.report(rc.WARN, f'ignored trim: {exc}')
            return
        with self._lock:
            self._trim = values
            self._trim_stamp = msg.header.stamp

    def _broadcast_time(self, sim_time_ns: int | None) -> None:
        now = time.monotonic()
        if sim_time_ns is not None and now - self._last_time_broadcast >= TIME_BROADCAST_PERIOD:
            self._last_time_broadcast = now
            self.server.broadcast_time(sim_time_ns)

    def _sim_stamp(self):
        """Diagnostics at simulation time without reading /clock: the newest stamp forwarded,
        else the trim's."""
        if self.forwarder.sim_time_ns is not None:
            total = self.forwarder.sim_time_ns
            return Time(sec=total // 1_000_000_000, nanosec=total % 1_000_000_000)
        return self._trim_stamp or rc.stamp(0.0)

    def _refuse(self, client: Client, reason: str) -> None:
        """Answer a client's bad input with the protocol's status message (the SDK sends it to
        every client, so it names the client) and report it on /diagnostics."""
        self.rejected += 1
        message = f'client {client.id}: {reason}'
        self.server.publish_status(message, StatusLevel.Error)
        self.diagnostics.report(rc.WARN, message)

    def _heartbeat(self) -> None:
        clients, overflows, fresh = self._watch.take()
        values = {
            'address': self.settings['address'],
            'port': self.server.port,
            'url': f'ws://{self.settings["address"]}:{self.server.port}',
            'clients': len(clients),
            'channels': len(self._channels),
            'topics read': ' '.join(sorted(self.forwarder.forwarded)) or '-',
            'messages forwarded': sum(self.forwarder.forwarded.values()),
            'messages missed by the bridge': sum(self.forwarder.lost.values()),
            'setpoints published': self.setpoints,
            # Whose parameters a client's listing holds: the served nodes reached so far (a
            # launch waits for those it started before it gives the address).
            'parameter nodes': ' '.join(self.settings['parameter_nodes']),
            'parameter nodes reached': ' '.join(
                node
                for node, client in self._parameter_clients.items()
                if client.services_are_ready()
            ),
            'rejected client inputs': self.rejected,
        }
        for address, count in overflows.items():
            values[f'client {address} outbox overflows'] = count
        missed = values['messages missed by the bridge'] - self._missed_reported
        self._missed_reported = values['messages missed by the bridge']
        if fresh:
            backlog = self.settings['client_backlog']
            self.diagnostics.report(
                rc.WARN,
                f'client {", ".join(fresh)} not keeping up: its outbox of {backlog} messages '
                'is full, the oldest are dropped for it',
                **values,
            )
        elif missed:
            self.diagnostics.report(
                rc.WARN,
                f'the bridge fell behind: {missed} messages of the run not shown to its '
                'clients (the run itself loses nothing)',
                **values,
            )
        else:
            self.diagnostics.report(rc.OK, f'serving {values["url"]}', **values)

    def destroy_node(self) -> None:
        # The forwarder's thread first: it logs to the server and broadcasts its time, and
        # the SDK refuses any call on a server that stop() holds ("Already mutably borrowed").
        self.forwarder.close()
        self.server.stop()
        logging.getLogger(SDK_LOGGER).removeHandler(self._watch)
        return super().destroy_node()


# CPU priority of the bridge (nice): on a busy machine the plant, the controller and the
# recorder run first; the viewer's best-effort readers are the ones to lose samples.
NICENESS = 10


def main(args: list[str] | None = None) -> None:
    os.nice(NICENESS)
    rc.run_node(HsvFoxglove, args)


if __name__ == '__main__':
    main()

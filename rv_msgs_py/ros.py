"""The one way our nodes run: init, build (a bad startup parameter: one clear line, exit code 2), spin until
SIGINT/SIGTERM or the node asks to exit, clean up, shut down.

Signals are handled in Python (rclpy's own handlers are off): SIGINT and SIGTERM only set a flag, which the spin
loop checks at least every 0.1 s, so a node always ends within that time and never in the middle of a callback
(a recorder's half-written message). For a node run with stop_while_building (the sim, whose model preparation
takes a minute or more where the kernel compiles on a cold cache), a signal while it is still being built ends the
build where it is instead (StartupInterrupted, see _StopWhileBuilding): the node exits with code 0 as a stopped
node does, having published nothing, and says so on stderr. With rclpy's handlers, a SIGTERM arriving while
spin() waited with no timeout was occasionally not acted upon (the recorder's SIGTERM test, about 1 run in 4).

A consumer (the analysis node, the recorder) passes drain_s: on a signal it first takes, for that long, what DDS has
already delivered, so that a run's last blocks are counted and recorded rather than dropped with the process.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rcl_interfaces.msg import ParameterDescriptor


def param_descriptor(text: str, lo: float | None = None, hi: float | None = None, integer: bool = False
                     ) -> ParameterDescriptor:
    """A read-only parameter's descriptor: its description and, where given, its allowed range [lo, hi], which
    rclpy enforces at declaration (a value outside it: the node refuses to start, naming the parameter, its value
    and the range) and `ros2 param describe` shows."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(description=text, read_only=True)
    if lo is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return d


def warn_unknown_parameters(node: object) -> list[str]:
    """Warn, one line, of the parameter overrides given to `node` (`--ros-args -p`, a parameters file) that name
    none of its parameters, each with the closest one it has where one is near (`fidelty`: fidelity?); rclpy
    ignores them without a word, so that a typo ran the default. Not refused: a parameters file's `/**` section
    may hold other nodes' parameters. Returns the names, sorted. Call it once the node's parameters are declared."""
    import difflib

    # rclpy keeps a node's overrides there (Humble to Jazzy), with no public accessor
    overrides = getattr(node, "_parameter_overrides", None) or {}
    declared = set(node.list_parameters([], 0).names)
    unknown = sorted(n for n in overrides if n not in declared)
    if unknown:
        said = []
        for n in unknown:
            near = difflib.get_close_matches(n, sorted(declared), n=1, cutoff=0.7)
            said.append(f"{n} (did you mean {near[0]}?)" if near else n)
        node.get_logger().warning(f"ignoring parameter(s) {', '.join(said)}: {node.get_name()} has no such "
                                  "parameter")
    return unknown


NAMESPACE_PARAM_HELP = ("namespace of the contract's topics ('': the node's own ROS namespace, as `--ros-args -r "
                        "__ns:=/rig2` sets it, and /rv for a node in the root namespace)")


def topic_namespace(node: object, value: str) -> str:
    """The namespace of the contract's topics for `node`: the `namespace` parameter's value, or, left empty, the
    node's own ROS namespace (`__ns`), /rv for a node in the root one (the contract's topics are never at the root,
    where /diagnostics is)."""
    from rv_msgs_py.contract import DEFAULT_NAMESPACE, namespace_problem

    if value:
        problem = namespace_problem(value)
        if problem:  # refused here, naming the parameter, not by rcl's "Invalid topic name" at the first topic
            raise ValueError(f"parameter namespace = {value!r}: {problem}")
        return value
    own = node.get_namespace()
    return own if own and own != "/" else DEFAULT_NAMESPACE


def _type_name(msg_type: type) -> str:
    """A message class's ROS type name as the graph reports it, e.g. sensor_msgs/msg/JointState."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def peer_node_known(peer: object) -> bool:
    """Whether the graph knows the node of a discovered endpoint (TopicEndpointInfo) yet: DDS may announce an
    endpoint before its participant's node names, which the graph then gives as rmw's _NODE_NAME_UNKNOWN_."""
    return not (peer.node_name.startswith("_NODE_NAME_UNKNOWN")
                or peer.node_namespace.startswith("_NODE_NAMESPACE_UNKNOWN"))


def peer_node_name(peer: object) -> str:
    """A discovered endpoint's node, fully qualified (/ns/name)."""
    return f"{peer.node_namespace.rstrip('/')}/{peer.node_name}"


def new_peer_endpoints(peers: list, topic_name: str, seen: set[tuple[str, bytes]]) -> list:
    """The discovered endpoints (TopicEndpointInfo) on topic_name not looked at before, each marked in `seen` as
    (topic, endpoint gid); an endpoint whose node the graph does not know yet is left for a later look."""
    new = []
    for peer in peers:
        key = (topic_name, bytes(peer.endpoint_gid))
        if key not in seen and peer_node_known(peer):
            seen.add(key)
            new.append(peer)
    return new


def other_type_text(topic_name: str, peer: object, type_name: str, ours: str, theirs: str) -> str | None:
    """The warning for a peer endpoint of another message type than this node's `ours` ("publisher" or
    "subscription") of type_name, without the consequence; None where the types agree."""
    if peer.topic_type == type_name:
        return None
    return (f"{topic_name}: a {theirs} of {peer_node_name(peer)} has type {peer.topic_type}, this node's {ours} "
            f"{type_name}")


def _infinite_as_default(profile: object) -> object:
    """A discovered endpoint's QoS profile with its infinite durations (deadline, lifespan, liveliness lease) as
    the default (0), which means the same to DDS and is how an endpoint created here holds them: rmw's check would
    otherwise take a discovered subscription's infinite deadline for a deadline that this node's publisher lacks."""
    import copy

    from rclpy.duration import Duration, Infinite

    out = copy.copy(profile)
    for name in ("deadline", "lifespan", "liveliness_lease_duration"):
        if getattr(out, name).nanoseconds >= Infinite.nanoseconds:
            setattr(out, name, Duration())
    return out


class QosWatch:
    """A node's publishers and subscriptions created without rclpy's default QoS event handlers, and the warnings
    those give found by a look at the ROS graph on a slow timer instead: a peer whose QoS cannot match an endpoint's
    (nothing passes between them: a best-effort publisher and a reliable subscription, volatile and transient local,
    ...) or whose message type differs, warned of once per peer endpoint.

    rclpy's default handlers (incompatible QoS, incompatible type: two per publisher and subscription) are waitables
    that its executor takes through Python on every spin: on the sim node (30 of them) they cost ~190 us of each
    1 ms control period's ~560 us of wall time (2026-12-24, fast pacing). The look at the graph runs every period_s
    (the sim node's 15 topics: 0.2-0.5 ms, about what counting their peers costs) and checks each peer endpoint once,
    when it first appears. period_s None: no timer of its own, the node calls check() from one of its slow timers
    (each timer is one more entity in every spin's wait set)."""

    def __init__(self, node: object, period_s: float | None = 1.0) -> None:
        self._node = node
        self._ends: list[tuple[str, object, str, bool]] = []  # (topic, QoS profile, type name, whether it publishes)
        self._seen: set[tuple[str, bytes]] = set()  # (topic, peer endpoint's gid) looked at
        self.problems: list[str] = []  # every warning given, in order
        if period_s is not None:  # None: the node calls check() from a slow timer of its own (one entity less)
            node.create_timer(period_s, self.check)

    def publisher(self, msg_type: type, topic_name: str, qos: object) -> object:
        from rclpy.event_handler import PublisherEventCallbacks

        pub = self._node.create_publisher(msg_type, topic_name, qos,
                                          event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        self._ends.append((pub.topic_name, pub.qos_profile, _type_name(msg_type), True))
        return pub

    def subscription(self, msg_type: type, topic_name: str, callback: Callable, qos: object) -> object:
        from rclpy.event_handler import SubscriptionEventCallbacks

        sub = self._node.create_subscription(msg_type, topic_name, callback, qos,
                                             event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self._ends.append((sub.topic_name, sub.qos_profile, _type_name(msg_type), False))
        return sub

    def check(self) -> None:
        """Look at every endpoint's peers; warn of each new one that cannot match."""
        from rclpy.qos import QoSCompatibility, qos_check_compatible

        node = self._node
        for name, qos, type_name, publishes in self._ends:
            peers = node.get_subscriptions_info_by_topic(name) if publishes else \
                node.get_publishers_info_by_topic(name)
            ours, theirs = ("publisher", "subscription") if publishes else ("subscription", "publisher")
            for peer in new_peer_endpoints(peers, name, self._seen):
                text = other_type_text(name, peer, type_name, ours, theirs)
                if text is None:
                    peer_qos = _infinite_as_default(peer.qos_profile)
                    compat, reason = qos_check_compatible(*((qos, peer_qos) if publishes else (peer_qos, qos)))
                    if compat != QoSCompatibility.ERROR:
                        continue
                    text = (f"{name}: a {theirs} of {peer_node_name(peer)} has a QoS this node's {ours} cannot match "
                            f"({reason.strip().rstrip(';')})")
                text += ": no messages pass between them"
                self.problems.append(text)
                node.get_logger().warn(text)


class StartupInterrupted(BaseException):
    """A SIGINT or SIGTERM while a node was still being built: raised from the signal handler into whatever the
    build was doing (a BaseException, as KeyboardInterrupt is, so that no `except Exception` on the way keeps it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    def __str__(self) -> str:
        return f"stopped while starting ({signal.Signals(self.signum).name}), before the node's first spin"


STOP_WATCHDOG_S = 3.0  # a build that has not unwound this long after a stop signal: the process ends (code 0)


class _StopWhileBuilding:
    """Held while a node is built (in the main thread): a SIGINT or SIGTERM raises StartupInterrupted into the
    build, and a watchdog ends the process, code 0, should the build not have unwound STOP_WATCHDOG_S after the
    signal. Two ways a build may not unwind:
    - Python runs a signal's handler only between bytecodes of the main thread, so not during a long C call (one
      LLVM pass of a numba compile). The watchdog therefore hears of the signal from signal.set_wakeup_fd, which
      the C-level handler writes to at once, in a thread of its own.
    - Where the build's Python code runs as a callback from C when the handler raises (llvmlite's object-cache hook,
      during a numba compile), the exception cannot unwind through C: Python hands it to sys.unraisablehook, kept
      quiet here, and the callback returns. The build then fails on what the callback left undone (numba: "no
      compiled object yet"), which run_node reads as the stop, or goes on until the watchdog ends it."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.active = False  # between __enter__ and __exit__: a signal raises
        self.unwound = threading.Event()
        self._previous_hook = sys.unraisablehook
        self._previous_fd = -1
        self._write_fd = -1

    def __enter__(self) -> _StopWhileBuilding:
        self._previous_hook = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        read_fd, self._write_fd = os.pipe()
        os.set_blocking(self._write_fd, False)
        self._previous_fd = signal.set_wakeup_fd(self._write_fd, warn_on_full_buffer=False)
        threading.Thread(target=self._watch, args=(read_fd,), daemon=True).start()
        self.active = True
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.active = False
        self.unwound.set()
        signal.set_wakeup_fd(self._previous_fd)
        sys.unraisablehook = self._previous_hook
        os.close(self._write_fd)  # the watch thread's read ends (the read end closes there)

    def on_signal(self, signum: int) -> None:
        if self.active:
            raise StartupInterrupted(signum)

    def _unraisable(self, unraisable: sys.UnraisableHookArgs) -> None:
        if not isinstance(unraisable.exc_value, StartupInterrupted):
            self._previous_hook(unraisable)

    def _watch(self, read_fd: int) -> None:
        try:
            while True:
                got = os.read(read_fd, 16)
                if not got:
                    return
                stops = [b for b in got if b in (signal.SIGINT, signal.SIGTERM)]
                if stops and not self.unwound.wait(STOP_WATCHDOG_S):
                    print(f"{self.name}: {StartupInterrupted(stops[0])}", file=sys.stderr, flush=True)
                    os._exit(0)
        finally:
            os.close(read_fd)


def _startup_hint(exc: BaseException) -> str:
    """What to do about a start-up error where rclpy's own message leaves it out: an integer given for a
    floating-point parameter (`-p window_s:=2`, which rclpy refuses as of the wrong type)."""
    from rclpy.exceptions import InvalidParameterTypeException

    if isinstance(exc, InvalidParameterTypeException) and "of type 'INTEGER', expecting type 'DOUBLE'" in str(exc):
        return " (a floating-point parameter: give its value with a decimal point, e.g. 2.0 for 2)"
    return ""


def run_node(factory: Callable[[], object], name: str, cleanup: Callable[[object], None] | None = None,
             argv: list[str] | None = None, drain_s: float = 0.0, stop_while_building: bool = False) -> int:
    """Run a node (see the module's docstring). stop_while_building: a signal while factory() runs ends it there,
    and the process with it, code 0 (for a node whose build holds nothing that needs closing, and can take long: the
    sim's model preparation); otherwise the signal is acted upon once the node is built, so that its cleanup runs (a
    recorder's bag)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    building = _StopWhileBuilding(name) if stop_while_building else None

    def on_signal(signum: int, frame: object) -> None:
        stop.append(signum)
        if building is not None:  # while the node is still being built (a cold compile): leave now, not after it
            building.on_signal(signum)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    try:
        with building if building is not None else contextlib.nullcontext():
            node = factory()
    except (StartupInterrupted, Exception) as exc:  # noqa: BLE001 - any bad startup parameter: a clear line
        stopped = bool(stop and building is not None)  # its StartupInterrupted, or the error one swallowed by C left
        if stopped:
            text, code = str(StartupInterrupted(stop[0])), 0
        else:
            text, code = f"refusing to start: {exc}{_startup_hint(exc)}", 2
        print(f"{name}: {text}", file=sys.stderr)
        rclpy.try_shutdown()
        if stopped:
            # the build was cut off inside whatever it was making (a numba compile's llvmlite objects, half built):
            # their finalizers at the interpreter's exit printed llvmlite's "Exception ignored ... AttributeError:
            # 'PassBuilder' object has no attribute '_as_parameter_'" traceback after the clean stop line. The
            # process ends here, as the watchdog ends it, with nothing of the build's left to close
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
        return code
    code = 0
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not stop:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        end = time.monotonic() + drain_s
        while stop and rclpy.ok() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
        if cleanup is not None:
            cleanup(node)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return code

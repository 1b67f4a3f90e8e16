"""The one way our nodes run: init, build (a bad startup parameter: one clear line, exit code 2), spin until
SIGINT/SIGTERM or the node asks to exit, clean up, shut down.

Signals are handled in Python (rclpy's own handlers are off): SIGINT and SIGTERM only set a flag, which the spin
loop checks at least every 0.1 s, so a node always ends within that time and never in the middle of a callback
(a recorder's half-written message). With rclpy's handlers, a SIGTERM arriving while spin() waited with no timeout
was occasionally not acted upon (the recorder's SIGTERM test, about 1 run in 4).

A consumer (the analysis node, the recorder) passes drain_s: on a signal it first takes, for that long, what DDS has
already delivered, so that a run's last blocks are counted and recorded rather than dropped with the process.
"""

from __future__ import annotations

import signal
import sys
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


NAMESPACE_PARAM_HELP = ("namespace of the contract's topics ('': the node's own ROS namespace, as `--ros-args -r "
                        "__ns:=/rig2` sets it, and /rv for a node in the root namespace)")


def topic_namespace(node: object, value: str) -> str:
    """The namespace of the contract's topics for `node`: the `namespace` parameter's value, or, left empty, the
    node's own ROS namespace (`__ns`), /rv for a node in the root one (the contract's topics are never at the root,
    where /diagnostics is)."""
    from rv_msgs_py.contract import DEFAULT_NAMESPACE

    if value:
        return value
    own = node.get_namespace()
    return own if own and own != "/" else DEFAULT_NAMESPACE


def run_node(factory: Callable[[], object], name: str, cleanup: Callable[[object], None] | None = None,
             argv: list[str] | None = None, drain_s: float = 0.0) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    try:
        node = factory()
    except Exception as exc:  # noqa: BLE001 - any bad startup parameter: a clear line and a non-zero exit
        print(f"{name}: refusing to start: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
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

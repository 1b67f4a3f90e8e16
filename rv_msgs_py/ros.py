"""The one way our nodes run: init, build (a bad startup parameter: one clear line, exit code 2), spin until
SIGINT/SIGTERM or the node asks to exit, clean up, shut down."""

from __future__ import annotations

import sys
from collections.abc import Callable


def run_node(factory: Callable[[], object], name: str, cleanup: Callable[[object], None] | None = None,
             argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=argv)
    try:
        node = factory()
    except Exception as exc:  # noqa: BLE001 - any bad startup parameter: a clear line and a non-zero exit
        print(f"{name}: refusing to start: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    code = 0
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        if cleanup is not None:
            cleanup(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return code

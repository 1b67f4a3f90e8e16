"""rv_analysis_node: the live analysis on a ROS 2 graph (console script `rv_analysis_node`).

Subscribes to the block streams of the contract, checks every stream's sequence numbers (counting each missing
sample: the DDS message_lost event under-reports), feeds the streaming estimators and publishes the live figures on
<ns>/figures and its health on /diagnostics; the service <ns>/analysis/tare retakes the angle tare. Works on the
simulator, on a replayed bag (use_sim_time) and on a real rig that publishes the same contract: it knows the reducer
only through its parameters (ratio, rated torque, teeth).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSPolicyKind, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import Trigger

from rv_analysis.figures import ReducerInfo
from rv_analysis.results import dumps_strict
from rv_analysis.streaming import FiguresPace, StreamingFigures
from rv_msgs_py import codec
from rv_msgs_py.blocks import SequenceTracker
from rv_msgs_py.contract import BLOCK_STREAMS, TOPICS, block_topic, qos_blocks, qos_figures, topic
from rv_msgs_py.files import unwritable, written_whole
from rv_msgs_py.ros import (NAMESPACE_PARAM_HELP, QosWatch, param_descriptor, topic_namespace,
                            warn_unknown_parameters)


class AnalysisNode(Node):
    def __init__(self) -> None:
        super().__init__("rv_analysis_node")
        p, d = self.declare_parameter, param_descriptor
        p("namespace", "", d(NAMESPACE_PARAM_HELP))
        p("ratio", 81.0, d("reduction ratio, 1 + (z_planet/z_sun) z_pin/(z_pin - z_cycloid) for an RV", 1.0, 1e4))
        p("rated_torque_nm", 412.0, d("rated output torque, N.m", 1e-3, 1e7))
        p("teeth", [16, 32, 40, 39], d("z_sun, z_planet, z_pin, z_cycloid (peak labels)"))
        p("window_s", 1.0, d("analysis window, s", 0.01, 3600.0))
        p("thermal_window_s", 1800.0, d("the thermal figures' window over the case thermometer, s (at least "
                                        "window_s)", 0.01, 86400.0))
        p("figures_rate_hz", 2.0, d("figures publication rate, Hz", 0.01, 100.0))
        p("vibration_warn_g", 0.5, d("acceleration RMS warning threshold, g", 0.0, 1e3))
        p("vibration_error_g", 2.0, d("acceleration RMS error threshold, g", 0.0, 1e3))
        p("summary_file", "", d("write the final counts and figures here (JSON) on shutdown"))
        p("block_reliability", "reliable", d("reliable (the contract's) | best_effort (a rig driver that publishes its "
                                             "blocks best effort, which a reliable subscription does not match)"))
        warn_unknown_parameters(self)
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        reliability = g("block_reliability")
        if reliability not in ("reliable", "best_effort"):
            raise ValueError(f"parameter block_reliability = {reliability!r}: must be reliable or best_effort")
        ratio, rated = float(g("ratio")), float(g("rated_torque_nm"))
        teeth = tuple(int(x) for x in g("teeth"))
        if ratio <= 1.0:
            raise ValueError(f"parameter ratio = {ratio:g}: must be above 1 (a reduction)")
        if len(teeth) != 4 or min(teeth) < 1:
            raise ValueError(f"parameter teeth = {list(teeth)}: must be 4 tooth counts of at least 1 (z_sun, z_planet, "
                             f"z_pin, z_cycloid)")
        if g("vibration_error_g") < g("vibration_warn_g"):
            raise ValueError(f"parameter vibration_error_g = {g('vibration_error_g'):g}: must not be below "
                             f"vibration_warn_g = {g('vibration_warn_g'):g}")
        self.ns = topic_namespace(self, g("namespace"))
        # (StreamingFigures refuses a thermal_window_s below window_s, naming both)
        self.live = StreamingFigures(ReducerInfo(ratio, rated, teeth), float(g("window_s")),
                                     float(g("thermal_window_s")))
        self.warn_g, self.error_g = float(g("vibration_warn_g")), float(g("vibration_error_g"))
        self.summary_file = g("summary_file")
        if self.summary_file:  # written at shutdown: a place it cannot go is refused now, not after the run
            folder = Path(self.summary_file).resolve().parent
            if not folder.is_dir() or unwritable(folder) or Path(self.summary_file).is_dir():
                raise ValueError(f"summary_file = {self.summary_file!r}: cannot be written (its directory must exist "
                                 f"and be writable; it must not be a directory)")
        self.counts = {s: {"messages": 0, "samples": 0, "missing": 0, "gaps": 0, "duplicates": 0, "bad": 0,
                           "restarts": 0} for s in BLOCK_STREAMS}
        self.sequences = SequenceTracker()
        self.latency_s: list[float] = []  # receive time - stamp of the block's last sample (ROS time)
        self.last_report: dict | None = None
        qos = qos_blocks()
        if reliability == "best_effort":
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        for s in BLOCK_STREAMS:
            self.create_subscription(
                PointCloud2, block_topic(self.ns, s), lambda m, s=s: self._on_block(s, m), qos,
                event_callbacks=SubscriptionEventCallbacks(
                    incompatible_qos=lambda info, s=s: self._on_incompatible_qos(s, info, reliability),
                    use_default_callbacks=False))
        # no other QoS event handlers (each is a waitable that every spin, one per block, takes through in Python):
        # the publishers' warnings from a 1 Hz look at the graph
        watch = self.qos_watch = QosWatch(self)
        self.pub_fig = watch.publisher(DiagnosticArray, topic(self.ns, TOPICS["figures"]), qos_figures())
        self.pub_diag = watch.publisher(DiagnosticArray, "/diagnostics", qos_figures())
        self.pace = FiguresPace(1.0 / float(g("figures_rate_hz")))
        self.slowed = False  # whether the figures' own cost holds them below figures_rate_hz (logged when it starts)
        self.create_timer(1.0 / float(g("figures_rate_hz")), self._publish_figures)
        self.create_service(Trigger, topic(self.ns, TOPICS["srv_tare"]), self._srv_tare)
        self.get_logger().info(f"rv_analysis_node: ratio {ratio:g}, rated {rated:g} N.m, window {g('window_s')} s "
                               f"(thermal {g('thermal_window_s')} s), "
                               f"under {self.ns}")

    def _on_block(self, stream: str, msg: PointCloud2) -> None:
        c = self.counts[stream]
        try:
            block = codec.pointcloud2_to_block(msg, stream)
        except codec.BlockDecodeError as exc:
            c["bad"] += 1
            self.get_logger().warn(f"malformed block ignored: {exc}")
            return
        c["messages"] += 1
        seq = self.sequences.step(stream, block.seq0, block.n)
        self.live.update(block)  # its own tracker sees the same restart, and starts the stream's figures again
        if seq.restart:  # a new run: the sim's reset, a driver's restart, a looped replay
            c["restarts"] += 1
            self.get_logger().info(f"{stream}: sequence numbers restart at {block.seq0} (a new run): its figures "
                                   "start again, the angle tare with the encoders' and torques' new run")
        if seq.missing:
            c["gaps"] += 1
            c["missing"] += seq.missing
            self.get_logger().warn(f"{stream}: {seq.missing} sample(s) lost before seq {block.seq0}")
        elif seq.duplicate:
            c["duplicates"] += 1
        c["samples"] += block.n
        now = self.get_clock().now().nanoseconds * 1e-9
        self.latency_s.append(now - block.t_last_s)

    def _on_incompatible_qos(self, stream: str, info: object, reliability: str) -> None:
        """A block publisher this node's subscription cannot match: say which policy, and what to set."""
        policy = QoSPolicyKind(info.last_policy_kind)
        hint = " (set block_reliability:=best_effort for a publisher that offers best effort)" \
            if policy is QoSPolicyKind.RELIABILITY and reliability == "reliable" else ""
        self.get_logger().error(f"{block_topic(self.ns, stream)}: a publisher offers a QoS this node's {reliability} "
                                f"subscription cannot match ({policy.name}): none of its blocks arrive{hint}")

    def _srv_tare(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        self.live.reset_tare()
        resp.success = True
        resp.message = "angle tare cleared: the no-load run that opens the next blocks sets it"
        return resp

    def _publish_figures(self) -> None:
        if len(self.live.buffers) == 0 or not self.pace.due(time.monotonic()):
            return
        start = time.monotonic()
        try:
            rep = self.live.result()
        except ValueError as exc:
            self.get_logger().debug(f"no figures yet: {exc}")
            return
        finally:
            took = time.monotonic() - start
            slowed = self.pace.took(start, took)
            if slowed and not self.slowed:
                self.get_logger().warn(
                    f"a window's figures take {took * 1e3:.0f} ms (window_s {self.live.window_s:g} s): they come "
                    f"every {self.pace.interval_s:.2f} s, not every {self.pace.period_s:.2f} s, so that the blocks "
                    f"keep {100 * (1 - self.pace.duty):.0f} % of this node's time")
            self.slowed = slowed
        d = rep.to_dict()
        self.last_report = d
        self.pub_fig.publish(codec.figures_to_diagnostics(rep.t_end_s, d))
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(name="rv_analysis_node", hardware_id="rv_rig", message="ok")
        lost = sum(c["missing"] for c in self.counts.values())
        vib_g = d["vibration"]["rms_g"] if d.get("vibration") else math.nan
        level = DiagnosticStatus.OK
        if lost:
            level, st.message = DiagnosticStatus.WARN, f"{lost} sample(s) lost"
        if math.isfinite(vib_g) and vib_g > self.warn_g:
            level, st.message = DiagnosticStatus.WARN, f"vibration {vib_g:.3g} g above warning {self.warn_g} g"
        if math.isfinite(vib_g) and vib_g > self.error_g:
            level, st.message = DiagnosticStatus.ERROR, f"vibration {vib_g:.3g} g above error {self.error_g} g"
        st.level = level
        for s, c in self.counts.items():
            for k, v in c.items():
                st.values.append(KeyValue(key=f"{s}.{k}", value=str(v)))
        arr.status.append(st)
        self.pub_diag.publish(arr)

    def write_summary(self) -> None:
        """Counts, and the figures over the newest window of everything received (recomputed at shutdown, so that
        they depend on the data only, not on when the timer last fired)."""
        if self.live.buffers:
            try:
                self.last_report = self.live.result().to_dict()
            except ValueError:
                pass
        if self.summary_file:
            lat = sorted(self.latency_s)
            pct = {f"p{q}": lat[min(len(lat) - 1, int(q / 100 * len(lat)))] for q in (50, 99)} if lat else {}
            with written_whole(self.summary_file) as temp:  # `rv-rig run` reads it: never half of it
                Path(temp).write_text(dumps_strict({"counts": self.counts, "figures": self.last_report,
                                                    "block_latency_s": pct}, indent=1), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    from rv_msgs_py.ros import run_node

    return run_node(AnalysisNode, "rv_analysis_node", lambda n: n.write_summary(), argv, drain_s=0.5)


if __name__ == "__main__":
    sys.exit(main())

"""`rv-rig replay BAG`: publish a bag's messages with their original timing, each topic with the QoS its publishers
offered when it was recorded (or the contract's: rv_rig.qos; --qos contract, --qos-overrides FILE).

Options: --rate (time scale), --loop, --start-offset (s into the bag), --topics (only these), --remap OLD:=NEW,
--clock (publish /clock from the bag's time so that use_sim_time consumers follow). Pause/resume: SIGUSR1 toggles
(the replay prints when it pauses and resumes). Messages are published as recorded (serialized CDR): nothing is
decoded on the way.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from rv_msgs_py.contract import qos_clock, qos_display
from rv_rig.qos import QosOverrideError, from_rclpy, plan_qos, to_rclpy

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

WAIT_FOR_SUBSCRIBERS_S = 30.0  # --wait-for-subscribers gives up after this long (--wait-timeout), and says so


def _qos_for(topic: str) -> QoSProfile:
    """The contract's QoS for a topic under any namespace (the recorder's table, rv_rig.recorder.contract_topics);
    a topic the contract does not define gets the display QoS."""
    from rv_rig.recorder import contract_topics

    for name, _type, qos in contract_topics(""):
        if topic == name or topic.endswith(name):
            return qos
    return qos_display()


def replay(bag: str, rate: float = 1.0, loop: bool = False, start_offset_s: float = 0.0,
           topics: list[str] | None = None, remap: dict[str, str] | None = None, clock: bool = False,
           wait_for_subscribers: int = 0, quiet: bool = False, qos_mode: str = "recorded",
           qos_overrides: str | None = None, wait_timeout_s: float = WAIT_FOR_SUBSCRIBERS_S) -> int:
    import rclpy
    from rosgraph_msgs.msg import Clock

    from rv_analysis.bagreader import BagError, open_bag
    from rv_msgs_py.codec import set_stamp
    from rv_rig.recorder import message_class

    if not (rate > 0 and math.isfinite(rate)):
        print(f"rv-rig replay: --rate must be a positive finite factor, got {rate}", file=sys.stderr)
        return 2
    if not (start_offset_s >= 0 and math.isfinite(start_offset_s)):
        print(f"rv-rig replay: --start-offset must be a finite number of seconds >= 0, got {start_offset_s}",
              file=sys.stderr)
        return 2
    if not (wait_timeout_s > 0 and math.isfinite(wait_timeout_s)):
        print(f"rv-rig replay: --wait-timeout must be a positive number of seconds, got {wait_timeout_s}",
              file=sys.stderr)
        return 2
    path = Path(bag)
    try:
        reader = open_bag(path)
    except BagError as exc:
        print(f"rv-rig replay: {exc}", file=sys.stderr)
        return 2
    span_s = (reader.end_time - reader.start_time) * 1e-9
    if start_offset_s > span_s:
        print(f"rv-rig replay: --start-offset {start_offset_s:g} s is past the end of {path}: its messages span "
              f"{span_s:.3f} s", file=sys.stderr)
        reader.close()
        return 2
    remap = remap or {}
    conns = [c for c in reader.connections if topics is None or c.topic in topics]
    if not conns:
        print(f"rv-rig replay: {path}: no matching topics (has {sorted(c.topic for c in reader.connections)})",
              file=sys.stderr)
        reader.close()
        return 2
    # every topic of the bag (an override file may name topics this replay leaves out: --topics), with the offers of
    # all its connections (a split bag's files each have one)
    offers: dict[str, list] = {}
    for c in reader.connections:
        offers.setdefault(c.topic, []).extend(getattr(c.ext, "offered_qos_profiles", None) or [])
    contract = {t: from_rclpy(_qos_for(remap.get(t, t))) for t in offers}
    try:
        choices = plan_qos(offers, contract, qos_mode, qos_overrides)
    except QosOverrideError as exc:
        print(f"rv-rig replay: {exc}", file=sys.stderr)
        reader.close()
        return 2
    if not quiet:
        for t in sorted({c.topic for c in conns}):
            ch = choices[t]
            why = f" ({ch.note})" if ch.note else ""
            print(f"rv-rig replay: {t}: {ch.source} QoS, {ch.profile.describe()}{why}", file=sys.stderr)
    rclpy.init()
    node = rclpy.create_node("rv_replay")
    pubs = {}
    by_topic = {}
    for c in conns:
        if c.topic not in by_topic:
            by_topic[c.topic] = node.create_publisher(message_class(c.msgtype), remap.get(c.topic, c.topic),
                                                      to_rclpy(choices[c.topic].profile))
        pubs[c.id] = by_topic[c.topic]
    pub_clock = node.create_publisher(Clock, "/clock", qos_clock()) if clock else None
    paused = {"on": False}
    def toggle(*_: object) -> None:
        paused["on"] = not paused["on"]
        print(f"rv-rig replay: {'paused' if paused['on'] else 'resumed'}", file=sys.stderr, flush=True)

    signal.signal(signal.SIGUSR1, toggle)
    t_begin = reader.start_time + int(start_offset_s * 1e9)
    sent = 0
    try:
        end = time.monotonic() + wait_timeout_s
        while wait_for_subscribers and time.monotonic() < end and \
                min(p.get_subscription_count() for p in pubs.values()) < wait_for_subscribers:
            rclpy.spin_once(node, timeout_sec=0.05)
        # a subscriber whose QoS does not match (best effort against reliable) never counts
        short = sorted(t for t, p in by_topic.items() if p.get_subscription_count() < wait_for_subscribers)
        if wait_for_subscribers and short and not quiet:
            print(f"rv-rig replay: after {wait_timeout_s:g} s, fewer than {wait_for_subscribers} matched "
                  f"subscriber(s) on {', '.join(short)}: publishing anyway", file=sys.stderr)
        while True:
            wall0 = time.monotonic()
            for conn, t_ns, raw in reader.messages(connections=conns, start=t_begin):
                due = wall0 + (t_ns - t_begin) * 1e-9 / rate
                while True:
                    now = time.monotonic()
                    if paused["on"]:
                        wall0 += 0.01
                        due += 0.01
                        time.sleep(0.01)
                        continue
                    if now >= due:
                        break
                    time.sleep(min(due - now, 0.01))
                if pub_clock is not None:
                    c = Clock()
                    set_stamp(c.clock, t_ns * 1e-9)
                    pub_clock.publish(c)
                pubs[conn.id].publish(bytes(raw))
                sent += 1
            if not loop:
                break
        time.sleep(0.5)  # let reliable publishers deliver the last messages
    except KeyboardInterrupt:
        pass
    finally:
        reader.close()
        node.destroy_node()
        rclpy.try_shutdown()
    if not quiet:
        print(f"rv-rig replay: published {sent} messages from {path}", file=sys.stderr)
    return 0

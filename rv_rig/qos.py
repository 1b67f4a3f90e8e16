"""QoS profiles as recorded in bags: the recorder's conversion of the offers it discovers (from_rclpy), and which QoS
a replayed topic is published with: the profile its publishers offered when it was recorded (the bag's
offered_qos_profiles), a per-topic override file, or the interface contract's.

Plain Python (no rclpy): a profile is a `QosProfile` of the four policies that decide whether a publisher and a
subscriber match and how much they queue, as the rmw enum values rosbag2 writes into metadata.yaml. The replay turns
it into an rclpy QoSProfile (`to_rclpy`).

The rule for a recorded topic follows the recorded offers (ros2 bag play likewise tries to preserve the policies a
topic's publishers offered, as rosbag2's QoS tutorial says): if every publisher of the topic offered the same
reliability and durability, the replay offers them too, with the first offer's history and depth
(the contract's where that offer's history is the system default or unknown, or it kept the last 0); publishers that
disagreed, or a bag that recorded no offer, give the contract's profile, and the reason is reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from rv_msgs_py.files import YamlFileError, read_yaml

if TYPE_CHECKING:  # rclpy only where a profile is converted: the QoS planning runs without ROS
    import rclpy.qos

# rmw enum values (rmw/types.h), as rosbag2 writes them and rclpy's policies take them
HISTORY = {"system_default": 0, "keep_last": 1, "keep_all": 2}
RELIABILITY = {"system_default": 0, "reliable": 1, "best_effort": 2, "best_available": 4}
DURABILITY = {"system_default": 0, "transient_local": 1, "volatile": 2, "best_available": 4}
POLICIES = {"history": HISTORY, "reliability": RELIABILITY, "durability": DURABILITY}
# what a replay can offer as recorded (not the system default, best available or discovery's unknown)
DEFINITE_HISTORY = (HISTORY["keep_last"], HISTORY["keep_all"])
DEFINITE_RELIABILITY = (RELIABILITY["reliable"], RELIABILITY["best_effort"])
DEFINITE_DURABILITY = (DURABILITY["transient_local"], DURABILITY["volatile"])
MAX_DEPTH = 100000
QOS_MODES = ("recorded", "contract")


class QosOverrideError(ValueError):
    """A QoS override file that cannot be used: the message names the topic, the field, the value and what is
    allowed."""


@dataclass(frozen=True)
class QosProfile:
    """history, reliability, durability: rmw enum values (HISTORY, RELIABILITY, DURABILITY); depth: messages kept
    (keep_last)."""

    history: int
    depth: int
    reliability: int
    durability: int

    def describe(self) -> str:
        names = {pol: {v: k for k, v in table.items()}.get(getattr(self, pol), f"unknown {pol}")
                 for pol, table in POLICIES.items()}  # unknown: e.g. a history that discovery does not carry
        hist = f"keep_last {self.depth}" if self.history == HISTORY["keep_last"] else names["history"]
        return f"{names['reliability']}, {names['durability']}, {hist}"


@dataclass(frozen=True)
class QosChoice:
    profile: QosProfile
    source: str  # "override", "recorded" or "contract"
    note: str = ""  # why the contract's profile was used where the mode asked for the recorded one


def _enum_value(x: object) -> int:
    """An rmw enum value from a rosbags enum member, an int or a numeric string."""
    return int(getattr(x, "value", x))


def profile_from_offer(offer: object) -> QosProfile:
    """A recorded offer (a rosbags Qos, or a dict as in metadata.yaml) as a QosProfile."""
    get = (lambda k: offer[k]) if isinstance(offer, dict) else (lambda k: getattr(offer, k))
    return QosProfile(_enum_value(get("history")), int(get("depth")), _enum_value(get("reliability")),
                      _enum_value(get("durability")))


def from_rclpy(qos: rclpy.qos.QoSProfile) -> QosProfile:
    """An rclpy QoSProfile (the contract's, or one a discovered publisher offers) as a QosProfile."""
    return QosProfile(int(qos.history.value), int(qos.depth), int(qos.reliability.value), int(qos.durability.value))


def to_rclpy(p: QosProfile) -> rclpy.qos.QoSProfile:
    """A QosProfile as an rclpy QoSProfile (depth at least 1)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy(p.history), depth=max(1, p.depth),
                      reliability=ReliabilityPolicy(p.reliability), durability=DurabilityPolicy(p.durability))


def recorded_profile(offers: list, contract: QosProfile) -> tuple[QosProfile | None, str]:
    """The profile to offer for a topic whose publishers offered `offers` when it was recorded, or None and the
    reason it cannot be followed (see the module doc)."""
    if not offers:
        return None, "the bag recorded no offered QoS"
    profiles = [profile_from_offer(o) for o in offers]
    first = profiles[0]
    if any((p.reliability, p.durability) != (first.reliability, first.durability) for p in profiles[1:]):
        return None, (f"its {len(profiles)} recorded publishers offered different QoS ("
                      + "; ".join(sorted({p.describe() for p in profiles})) + ")")
    if first.reliability not in DEFINITE_RELIABILITY or first.durability not in DEFINITE_DURABILITY:
        return None, f"the recorded offer ({first.describe()}) names no definite reliability and durability"
    if first.history not in DEFINITE_HISTORY or (first.history == HISTORY["keep_last"] and first.depth < 1):
        first = QosProfile(contract.history, contract.depth, first.reliability, first.durability)
    return first, ""


def choose_qos(topic: str, offers: list, contract: QosProfile, mode: str = "recorded") -> QosChoice:
    """The QoS to publish `topic` with, before overrides (plan_qos): mode "recorded", the recorded offers'
    (recorded_profile) or else the contract's; mode "contract", the contract's."""
    if mode not in QOS_MODES:
        raise ValueError(f"qos mode: {mode!r}, expected one of {', '.join(QOS_MODES)}")
    if mode == "contract":
        return QosChoice(contract, "contract")
    prof, why = recorded_profile(offers, contract)
    return QosChoice(prof, "recorded") if prof is not None else QosChoice(contract, "contract", why)


def _policy(source: str, topic: str, field: str, value: object, table: dict[str, int]) -> int:
    if isinstance(value, str) and value.lower() in table:
        return table[value.lower()]
    raise QosOverrideError(f"{source}: {topic}: {field} = {value!r}, allowed: {', '.join(table)}")


def parse_qos_overrides(data: object, defaults: dict[str, QosProfile], source: str = "QoS overrides") \
        -> dict[str, QosProfile]:
    """Per-topic overrides in the layout of `ros2 bag play --qos-profile-overrides-path`:
    {topic: {history, depth, reliability, durability}} (policy names as in `ros2 topic pub --help`: keep_last,
    reliable, transient_local, ...). A policy left out keeps the value of defaults[topic] (the profile the topic would
    otherwise get); defaults holds every topic of the bag, so that a misspelt topic is an error."""
    if not isinstance(data, dict):
        raise QosOverrideError(f"{source}: expected a mapping of topic names to policies, got {type(data).__name__}")
    out = {}
    for topic, pols in data.items():
        if topic not in defaults:
            raise QosOverrideError(f"{source}: topic {topic!r} is not in the bag "
                                   f"(its topics: {', '.join(sorted(defaults))})")
        if not isinstance(pols, dict):
            raise QosOverrideError(f"{source}: {topic}: expected a mapping of policies, got {pols!r}")
        unknown = sorted(set(pols) - set(POLICIES) - {"depth"})
        if unknown:
            raise QosOverrideError(f"{source}: {topic}: unsupported policies {', '.join(unknown)} "
                                   "(allowed: history, depth, reliability, durability)")
        base = defaults[topic]
        vals = {pol: _policy(source, topic, pol, pols[pol], POLICIES[pol]) if pol in pols else getattr(base, pol)
                for pol in POLICIES}
        depth = pols.get("depth", base.depth)
        if isinstance(depth, bool) or not isinstance(depth, int) or not 1 <= depth <= MAX_DEPTH:
            raise QosOverrideError(f"{source}: {topic}: depth = {depth!r}, allowed: an integer in 1..{MAX_DEPTH}")
        out[topic] = QosProfile(vals["history"], depth, vals["reliability"], vals["durability"])
    return out


def load_qos_overrides(path: str | Path, defaults: dict[str, QosProfile]) -> dict[str, QosProfile]:
    """parse_qos_overrides of a YAML file; a missing or unparsable file raises QosOverrideError too."""
    p = Path(path)
    try:
        data = read_yaml(p, "QoS overrides")
    except YamlFileError as exc:
        raise QosOverrideError(f"QoS overrides {exc}") from None
    return parse_qos_overrides(data, defaults, source=f"QoS overrides {p}")


def plan_qos(offers: dict[str, list], contract: dict[str, QosProfile], mode: str = "recorded",
             overrides_path: str | Path | None = None) -> dict[str, QosChoice]:
    """Every topic's QoSChoice, for a bag whose topics had the recorded `offers` (topic: offers of all its
    connections) and the contract's profiles `contract`: choose_qos, then the override file's entries on top of
    those choices (a policy an entry leaves out keeps the chosen profile's)."""
    base = {t: choose_qos(t, offers.get(t, []), contract[t], mode) for t in contract}
    if overrides_path is None:
        return base
    overrides = load_qos_overrides(overrides_path, {t: ch.profile for t, ch in base.items()})
    return {t: QosChoice(overrides[t], "override") if t in overrides else ch for t, ch in base.items()}

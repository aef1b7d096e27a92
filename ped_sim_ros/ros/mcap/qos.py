"""QoS profiles in recordings: rclpy QoSProfile <-> rosbag2's ``offered_qos_profiles``.

Each channel of a recording carries the QoS its publishers offered, as the YAML list
Jazzy's rosbag2 writes (metadata version 9, :func:`qos_profiles_yaml`); reading it
back (:func:`qos_list_from_yaml`) also accepts version 8 (integers) and the
"infinite" durations Foxy-era RMWs reported. :func:`playback_qos` is the profile a
replay offers, :func:`request_qos` the one a recorder subscribes with. rclpy is the
optional ``ros`` extra, so it is imported inside the functions: the writer (without
QoS) and the reader work without it.
"""
from __future__ import annotations

from typing import Any

import yaml

from .format import NS

_INFINITE_NS = 9_223_372_036_854_775_807        # RMW_DURATION_INFINITE, in ns
# "Infinity" values that Foxy-era RMWs reported (rosbag2 maps them to infinite too).
_FOXY_INFINITES = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF),
                   (_INFINITE_NS // NS, _INFINITE_NS % NS)}


def _policy_name(value: Any, enum_name: str) -> str:
    from rclpy import qos
    enum = getattr(qos, enum_name)
    return enum(int(value)).name.lower()


def _duration_ns(value: Any) -> int:
    ns = getattr(value, "nanoseconds", value)
    return int(ns)


def _qos_entry(q: Any) -> str:
    """One profile as yaml-cpp dumps rosbag2's ``convert<rclcpp::QoS>::encode`` (v9)."""
    def dur(label: str, value: Any) -> list[str]:
        ns = min(max(_duration_ns(value), 0), _INFINITE_NS)
        return [f"  {label}:", f"    sec: {ns // NS}", f"    nsec: {ns % NS}"]

    lines = [f"- history: {_policy_name(q.history, 'HistoryPolicy')}",
             f"  depth: {int(q.depth)}",
             f"  reliability: {_policy_name(q.reliability, 'ReliabilityPolicy')}",
             f"  durability: {_policy_name(q.durability, 'DurabilityPolicy')}"]
    lines += dur("deadline", q.deadline)
    lines += dur("lifespan", q.lifespan)
    lines.append(f"  liveliness: {_policy_name(q.liveliness, 'LivelinessPolicy')}")
    lines += dur("liveliness_lease_duration", q.liveliness_lease_duration)
    lines.append("  avoid_ros_namespace_conventions: "
                 f"{'true' if q.avoid_ros_namespace_conventions else 'false'}")
    return "\n".join(lines)


def qos_profiles_yaml(qos_profile: Any) -> str:
    """``offered_qos_profiles`` channel metadata: a YAML list with one entry per
    profile, in the format of Jazzy's rosbag2 (metadata version 9: policies as rmw
    strings such as ``keep_last``/``transient_local``, durations as ``sec``/``nsec``,
    infinite = 9223372036 s 854775807 ns). ``qos_profile`` is one rclpy QoSProfile
    (or TopicEndpointInfo.qos_profile) or a sequence of them; an empty sequence gives
    ``[]``."""
    profiles = list(qos_profile) if isinstance(qos_profile, (list, tuple)) else [qos_profile]
    if not profiles:
        return "[]"
    return "\n".join(_qos_entry(q) for q in profiles)


def _parse_policy(value: Any, enum_name: str, field: str) -> Any:
    from rclpy import qos
    enum = getattr(qos, enum_name)
    try:
        if isinstance(value, bool):
            raise ValueError
        if isinstance(value, int):                       # metadata version <= 8
            return enum(value)
        return enum[str(value).upper()]
    except (KeyError, ValueError):
        names = ", ".join(m.name.lower() for m in enum)
        raise ValueError(f"offered_qos_profiles: {field} {value!r} not understood; "
                         f"expected one of {names}") from None


def _parse_duration(value: Any, field: str) -> Any:
    from rclpy.duration import Duration
    try:
        sec, nsec = int(value["sec"]), int(value["nsec"])
    except (TypeError, KeyError, ValueError):
        raise ValueError(f"offered_qos_profiles: {field} {value!r} not understood; "
                         "expected a mapping with integer sec and nsec") from None
    if (sec, nsec) in _FOXY_INFINITES:
        return Duration(nanoseconds=_INFINITE_NS)
    return Duration(nanoseconds=min(sec * NS + nsec, _INFINITE_NS))


def qos_list_from_yaml(text: str) -> list:
    """All profiles of an ``offered_qos_profiles`` YAML text as rclpy QoSProfiles
    (exactly as recorded: a profile discovered over DDS has history ``unknown``,
    depth 0; see :func:`playback_qos` for a profile to publish with)."""
    from rclpy.qos import QoSProfile

    from ped_sim_ros.scenario import safe_yaml   # (the scenario package is heavy: lazily)
    if text is None or not str(text).strip():
        return []
    try:   # a recording's metadata is input too: the YAML budgets (nesting, aliases)
        items = safe_yaml.load(str(text))
    except yaml.YAMLError as exc:
        raise ValueError(f"offered_qos_profiles is not valid YAML: {exc}") from None
    if not isinstance(items, list):
        raise ValueError(f"offered_qos_profiles must be a YAML list, got {type(items).__name__}")
    out = []
    for item in items:
        if not isinstance(item, dict):
            raise ValueError(f"offered_qos_profiles entry {item!r} is not a mapping")
        try:
            out.append(QoSProfile(
                history=_parse_policy(item.get("history"), "HistoryPolicy", "history"),
                depth=int(item.get("depth", 0)),
                reliability=_parse_policy(item.get("reliability"), "ReliabilityPolicy",
                                          "reliability"),
                durability=_parse_policy(item.get("durability"), "DurabilityPolicy",
                                         "durability"),
                deadline=_parse_duration(item.get("deadline"), "deadline"),
                lifespan=_parse_duration(item.get("lifespan"), "lifespan"),
                liveliness=_parse_policy(item.get("liveliness"), "LivelinessPolicy",
                                         "liveliness"),
                liveliness_lease_duration=_parse_duration(
                    item.get("liveliness_lease_duration"), "liveliness_lease_duration"),
                avoid_ros_namespace_conventions=bool(
                    item.get("avoid_ros_namespace_conventions", False)),
            ))
        except (TypeError, AttributeError) as exc:
            raise ValueError(f"offered_qos_profiles entry {item!r}: {exc}") from None
    return out


def qos_from_yaml(text: str) -> Any:
    """The first profile of an ``offered_qos_profiles`` YAML text (inverse of
    :func:`qos_profiles_yaml` for one profile). ValueError if there is none."""
    profiles = qos_list_from_yaml(text)
    if not profiles:
        raise ValueError("offered_qos_profiles holds no QoS profile")
    return profiles[0]


def playback_qos(text: str, default_depth: int = 10) -> Any:
    """The QoS to offer when republishing a recorded topic (as ``ros2 bag play``).

    All recorded profiles agree on the policies that matter for matching
    (reliability, durability, deadline, liveliness) -> that profile; a history not
    known from discovery (``unknown``/``system_default``, depth 0) becomes keep-last
    ``default_depth``. No profile, or profiles that disagree -> rclpy's default
    (reliable, volatile, keep last ``default_depth``).
    """
    from rclpy.qos import HistoryPolicy, QoSProfile
    profiles = qos_list_from_yaml(text) if text else []
    if not profiles:
        return QoSProfile(depth=default_depth)
    ref = profiles[0]

    def key(q):
        return (q.reliability, q.durability, _duration_ns(q.deadline), q.liveliness,
                _duration_ns(q.liveliness_lease_duration))
    if any(key(q) != key(ref) for q in profiles[1:]):
        return QoSProfile(depth=default_depth)
    history, depth = ref.history, ref.depth
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL) or \
            (history == HistoryPolicy.KEEP_LAST and depth <= 0):
        history, depth = HistoryPolicy.KEEP_LAST, default_depth
    return QoSProfile(history=history, depth=max(depth, 1), reliability=ref.reliability,
                      durability=ref.durability, deadline=ref.deadline,
                      lifespan=ref.lifespan, liveliness=ref.liveliness,
                      liveliness_lease_duration=ref.liveliness_lease_duration,
                      avoid_ros_namespace_conventions=ref.avoid_ros_namespace_conventions)


def request_qos(offers: list, depth: int) -> Any:
    """Subscription QoS that matches every publisher offer (rosbag2's adaptation):
    reliable if all offers are reliable, else best effort; transient local if all
    are transient local, else volatile; keep last ``depth``."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = bool(offers) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    latched = bool(offers) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                   for q in offers)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)

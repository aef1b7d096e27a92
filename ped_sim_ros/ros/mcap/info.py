"""What a recording holds, like ``ros2 bag info``: :func:`read_info` (a dict),
:func:`format_info` (its text) and ``ped-sim info FILE`` (:func:`cmd_info`).

Nothing is taken on trust: the data section is read through (:class:`.scan.Scan`,
every chunk's CRC checked), the counts are those of the messages that can be read,
and the summary (used only when its CRC matches) says what should have been there.
A file with a lost part is reported DAMAGED with what was lost (chunks, messages per
topic, log-time ranges); an interrupted one (no summary) INCOMPLETE or, when a chunk
in it is also bad, DAMAGED.
"""
from __future__ import annotations

import datetime as _dt
import os
import sys
from typing import Any

from .bag import recording_file
from .errors import McapReadError
from .format import NS
from .scan import Scan, loss_text


def read_info(path: str | os.PathLike) -> dict:
    """What is in a recording, like ``ros2 bag info``, checked rather than trusted.

    The whole data section is read (:class:`.scan.Scan`): every chunk's CRC is
    verified and the counts are those of the messages that can actually be read;
    the summary (used only when its own CRC matches) says what should be there.

    Returns a dict: path (as given), file (the MCAP file read: a bag directory's
    recording), size_bytes, profile, library, complete (every chunk good, data end,
    summary and footer present and agreeing with the data), summary_present,
    truncated (the data section stops: an interrupted recording), damaged (a part
    could not be read, or the summary is unusable), problem (text of the first
    problem, or None), problem_offset, problems [text, ...], losses [{offset, end,
    reason, chunks, messages (None = not known), topics {topic: n}, start_ns,
    end_ns}], chunks_lost, messages_lost (None = not known), messages_expected (from
    the summary's statistics, or None), start_ns, end_ns, duration_ns (of the
    readable messages), message_count (readable), chunk_count (chunk records seen),
    compression (list, e.g. ["zstd"]), topics {topic: {type, count, lost,
    serialization_format, qos, type_hash}}, schemas [type names], metadata {name:
    {key: value}}. Raises McapReadError if the file is not MCAP at all.
    """
    given = os.fspath(path)
    path = recording_file(given)
    scan = Scan(path)
    counts: dict[int, int] = {}
    span: list[int] = []

    def count(cid: int, log: int) -> bool:        # counts, copies no message data
        counts[cid] = counts.get(cid, 0) + 1
        if span:
            span[0], span[1] = min(span[0], log), max(span[1], log)
        else:
            span.extend((log, log))
        return False
    try:
        for _ in scan.records(count):
            pass
    finally:
        scan.close()
    t0, t1 = (span[0], span[1]) if span else (None, None)
    summary = scan.summary
    stats = summary.statistics if summary is not None else None
    read_total = sum(counts.values())
    info: dict[str, Any] = {"path": given, "file": path, "size_bytes": scan.size}
    header = scan.header or ((scan.summary_header.profile, scan.summary_header.library)
                             if scan.summary_header is not None else ("", ""))
    expected = int(stats.message_count) if stats is not None else None
    lost_topics: dict[str, int] = {}
    if stats is not None:
        for cid, n in stats.channel_message_counts.items():
            short = int(n) - counts.get(cid, 0)
            if short > 0 and cid in scan.channels:
                lost_topics[scan.channels[cid].topic] = \
                    lost_topics.get(scan.channels[cid].topic, 0) + short
        messages_lost: int | None = max(expected - read_total, 0)
    elif scan.truncated and scan.truncated_at is not None and not scan.losses:
        messages_lost = None if _cut_inside_record(scan) else 0
    else:
        known = [x.messages for x in scan.losses]
        messages_lost = (None if any(m is None for m in known)
                         else sum(known) + scan.unknown_channel)
        if scan.truncated and _cut_inside_record(scan):
            messages_lost = None
        for x in scan.losses:
            for cid, n in x.by_channel.items():
                if cid in scan.channels:
                    t = scan.channels[cid].topic
                    lost_topics[t] = lost_topics.get(t, 0) + n
    problems = scan.problems
    if stats is not None and expected is not None and read_total > expected:
        problems.append((scan.summary_start, f"the summary counts {expected} messages, "
                                             f"the data section holds {read_total}"))
    damaged = bool(scan.losses or scan.unknown_channel or scan.magic_problem
                   or (scan.footer_ok and summary is None)
                   or (expected is not None and expected != read_total))
    complete = (not damaged and not scan.truncated and scan.data_end and scan.footer_ok
                and summary is not None)
    if not complete and not problems:
        problems.append((scan.summary_start or scan.size,
                         "no valid summary" if scan.footer_ok else "no footer"))
    losses = [{"offset": x.offset, "end": x.end, "reason": x.reason, "chunks": x.chunks,
               "messages": x.messages,
               "topics": {scan.channels[c].topic if c in scan.channels else f"channel {c}": n
                          for c, n in sorted(x.by_channel.items())},
               "start_ns": x.start_ns, "end_ns": x.end_ns, "text": loss_text(x, scan.channels)}
              for x in scan.losses]
    info.update(
        profile=header[0], library=header[1], complete=complete,
        summary_present=scan.footer_ok and scan.summary_start != 0,
        truncated=scan.truncated, truncated_at=scan.truncated_at, damaged=damaged,
        problem=problems[0][1] if problems else None,
        problem_offset=problems[0][0] if problems else None,
        problems=[p[1] for p in problems], losses=losses,
        chunks_lost=sum(x.chunks for x in scan.losses),
        messages_lost=messages_lost, messages_expected=expected,
        unknown_channel=scan.unknown_channel,
        start_ns=t0, end_ns=t1, message_count=read_total, chunk_count=scan.chunk_count,
        compression=sorted(scan.compressions))
    topics = {}
    for ch in scan.channels.values():
        schema = scan.schemas.get(ch.schema_id)
        row = topics.setdefault(ch.topic, {
            "type": schema.name if schema else "", "count": 0, "lost": 0,
            "serialization_format": ch.message_encoding,
            "qos": ch.metadata.get("offered_qos_profiles", ""),
            "type_hash": ch.metadata.get("topic_type_hash")})
        row["count"] += counts.get(ch.id, 0)
    for t, n in lost_topics.items():
        if t in topics:
            topics[t]["lost"] += n
    info["topics"] = dict(sorted(topics.items()))
    info["schemas"] = sorted({r["type"] for r in topics.values() if r["type"]})
    info["metadata"] = dict(scan.metadata)
    s, e = info["start_ns"], info["end_ns"]
    info["duration_ns"] = (e - s) if s is not None and e is not None else 0
    return info


def _cut_inside_record(scan: Scan) -> bool:
    """The file stops inside a record (bytes written there were lost), rather than
    between two records."""
    return scan.truncated_reason is not None and "announced" in scan.truncated_reason


def _human_size(n: int) -> str:
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if size < 1024 or unit == "TiB":
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    return f"{n} B"


def _seconds_text(ns: int) -> str:
    """``s.nnnnnnnnn`` of a time or duration in nanoseconds."""
    return f"{ns // NS}.{ns % NS:09d}"


def _stamp_text(ns: int | None) -> str:
    if ns is None:
        return "-"
    t = _dt.datetime.fromtimestamp(ns // NS)
    return f"{t.strftime('%b %e %Y %H:%M:%S')}.{ns % NS:09d} ({_seconds_text(ns)})"


def format_info(info: dict) -> str:
    """``ros2 bag info``-like text of :func:`read_info`'s dict."""
    lab = "{:<19}".format
    lines = [lab("Files:") + info["path"],
             lab("Bag size:") + _human_size(info["size_bytes"]),
             lab("Storage id:") + "mcap",
             lab("Profile:") + (info.get("profile") or "-")
             + (f" (written by {info['library']})" if info.get("library") else ""),
             lab("Duration:") + _seconds_text(info["duration_ns"]) + "s",
             lab("Start:") + _stamp_text(info["start_ns"]),
             lab("End:") + _stamp_text(info["end_ns"]),
             lab("Messages:") + str(info["message_count"])]
    rows = [f"Topic: {t} | Type: {r['type'] or '(no schema)'} | Count: {r['count']} | "
            f"Serialization Format: {r['serialization_format']}"
            for t, r in info["topics"].items()]
    lines.append(lab("Topic information:") + (rows[0] if rows else ""))
    lines += [" " * 19 + r for r in rows[1:]]
    comp = ", ".join(info["compression"]) or "-"
    lost = f", {info['chunks_lost']} unreadable" if info["chunks_lost"] else ""
    lines.append(lab("Compression:") + f"{comp} (chunked, {info['chunk_count']} chunks{lost})")
    src = info.get("metadata", {}).get("ped_sim_ros", {}).get("log_time_source")
    if src:
        lines.append(lab("Log time:") + src)
    lines.append(lab("Status:") + status_text(info))
    for text in info["problems"] if not info["complete"] else []:
        lines.append(lab("  problem:") + text)
    return "\n".join(lines)


def status_text(info: dict) -> str:
    """``complete (...)`` or ``DAMAGED: what was lost``, in one line."""
    if info["complete"]:
        return (f"complete (summary and footer present, CRCs of all {info['chunk_count']} "
                "chunks verified)")
    lost = info["messages_lost"]
    parts = []
    if info["chunks_lost"]:
        parts.append(f"{info['chunks_lost']} chunk{'s' if info['chunks_lost'] != 1 else ''}"
                     " unreadable")
    if lost is None:
        parts.append("an unknown number of messages lost")
    else:
        of = (f" of {info['messages_expected']}"
              if info["messages_expected"] is not None else "")
        parts.append(f"{lost}{of} messages lost")
        per = {t: r["lost"] for t, r in info["topics"].items() if r["lost"]}
        if per:
            parts[-1] += " (" + ", ".join(f"{t} {n}" for t, n in per.items()) + ")"
    spans = [(x["start_ns"], x["end_ns"]) for x in info["losses"] if x["start_ns"] is not None]
    if spans:
        parts.append("log time " + ", ".join(f"{_seconds_text(a)}..{_seconds_text(b)} s"
                                            for a, b in spans))
    if info["truncated"]:
        parts.append(f"truncated at byte {info['truncated_at']} (recording interrupted)")
    kind = "DAMAGED" if info["damaged"] else "INCOMPLETE"
    return f"{kind}: " + "; ".join(parts) + f"; {info['message_count']} messages readable"


def cmd_info(args: Any) -> int:
    """``ped-sim info FILE|BAG_DIR``: print what a recording holds, every chunk
    checked; on a damaged or truncated file say what was lost and still show what can
    be read. Exit code 1 only if nothing can be read (not an MCAP file, or no
    readable message)."""
    try:
        info = read_info(args.file)
    except McapReadError as exc:
        print(f"ped-sim info: {exc}", file=sys.stderr)
        return 1
    print(format_info(info))
    if not info["complete"]:
        print(f"ped-sim info: {info['path']} is truncated or corrupt: {info['problem']}. "
              f"Shown above: the {info['message_count']} readable messages; "
              "`ped-sim replay` plays them.", file=sys.stderr)
        if info["message_count"] == 0:
            return 1
    return 0

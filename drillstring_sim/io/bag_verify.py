"""Is every message a run published in its bag?  Per-topic counts of the publishers against the bag.

The plant and controller nodes write what they published per topic to their ``stats_file``
(JSON: ``{"node": ..., "published": {topic: count}}``); ``drillstring run --record`` passes
those files here at the end, and ``drillstring bag verify BAG --against FILE...`` does the same
for any run.  Re-sent copies of a lockstep state are not counted by the plant, and the recorder
records each state once, so the counts must be equal.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from drillstring_sim.core.errors import ConfigError


@dataclass(frozen=True)
class TopicCount:
    topic: str
    publisher: str
    published: int
    in_bag: int

    @property
    def missing(self) -> int:
        return self.published - self.in_bag


def load_stats(path) -> tuple[str, dict[str, int]]:
    """(node name, {topic: published}) from a node's ``stats_file``; ConfigError names a bad file."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        node = str(data["node"])
        published = {str(t): int(n) for t, n in data["published"].items()}
    except FileNotFoundError:
        raise ConfigError(f"--against {path}: no such file (the node writes it when it stops)") from None
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ConfigError(f"--against {path}: not a node statistics file ({type(exc).__name__}: {exc})") from None
    return node, published


def compare(bag_counts: dict[str, int], stats: list[tuple[str, dict[str, int]]]) -> list[TopicCount]:
    """One row per published topic, in topic order."""
    rows = [TopicCount(topic, node, n, bag_counts.get(topic, 0)) for node, published in stats
            for topic, n in published.items()]
    return sorted(rows, key=lambda r: (r.topic, r.publisher))


def bag_counts(bag_path) -> dict[str, int]:
    from drillstring_sim.io.bag import BagReader

    return {t.name: t.message_count for t in BagReader(bag_path).topics.values()}


def table(rows: list[TopicCount]) -> str:
    width = max([len(r.topic) for r in rows] + [5])
    lines = [f"  {'topic':<{width}}  {'publisher':<22} {'published':>9} {'in bag':>9} {'missing':>8}"]
    for r in rows:
        flag = "" if r.missing == 0 else ("  <- extra" if r.missing < 0 else "  <- LOST")
        lines.append(f"  {r.topic:<{width}}  {r.publisher:<22} {r.published:>9} {r.in_bag:>9} {r.missing:>8}{flag}")
    return "\n".join(lines)


def verify(bag_path, stats_files) -> tuple[bool, str]:
    """(complete, report): complete when every published topic holds exactly what was published."""
    rows = compare(bag_counts(bag_path), [load_stats(f) for f in stats_files])
    bad = [r for r in rows if r.missing != 0]
    total = sum(r.published for r in rows)
    if not bad:
        return True, f"bag verified: {total} messages on {len(rows)} topics, every one published is in the bag"
    lost = sum(r.missing for r in bad if r.missing > 0)
    return False, (f"bag incomplete: {lost} message(s) missing on {sum(r.missing > 0 for r in bad)} topic(s)"
                   f"{'; extra messages on some topics' if any(r.missing < 0 for r in bad) else ''}\n"
                   + table(rows))

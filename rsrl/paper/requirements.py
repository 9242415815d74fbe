"""What the paper's maps must be: the properties the paper states of map_a and map_b, measured.

The paper's Fig. 1 is lost; the bundled map_a ("features are clear": separate convex blocks) and
map_b ("features are more complicated": concave obstacles the rules handle badly) stand in for
it, and must show these properties in rule-only walks (`rsrl.model.mapstats`).
"""

from __future__ import annotations

from rsrl.model.mapstats import WalkStatistics


def map_properties(a: WalkStatistics, b: WalkStatistics) -> list[tuple[str, bool, str]]:
    """The paper's requirements of map_a (`a`) and map_b (`b`): (requirement, met, measured)."""
    return [
        ("map_a: rules reach the goal within 10·L* in ≥ 99 % of walks", a.within_10 >= 0.99,
         f"{a.within_10:.1%}"),
        ("map_a: median walk ≤ 2.5·L*", a.median <= 2.5 * a.shortest_path,
         f"{a.median:g} steps = {a.median / a.shortest_path:.2f}·L*"),
        ("map_b: rules reach the goal within 100·L* in ≥ 95 % of walks", b.within_100 >= 0.95,
         f"{b.within_100:.1%}"),
        ("map_b: median walk ≥ 2 × map_a's", b.median >= 2 * a.median,
         f"{b.median:g} vs {a.median:g} steps ({b.median / a.median:.2f}×)"),
    ]  # fmt: skip


def property_report(a: WalkStatistics, b: WalkStatistics) -> str:
    """`map_properties` as Markdown lines, each with its verdict."""
    return "  \n".join(
        f"{'**met**' if met else '**not met**'}: {text} (measured {measured})"
        for text, met, measured in map_properties(a, b)
    )

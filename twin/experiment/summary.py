"""DIR/summary.json of ``--runs N``: every figure of the draws with its spread.

Per map (``initial`` and ``optimized`` for a compare, the run's map for a run) the figures
:data:`METRICS` of every draw's summary.json, each as ``{"values": [...], "mean": m,
"ci95": [lo, hi]}`` (:func:`twin.core.spread.spread`: Student t interval of the mean over
the draws; ``values[i]`` belongs to ``seeds[i]``, None for a draw without the figure), and for
a compare ``reduction_pct`` the same. A failed draw is listed under ``failed`` and has None
values.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from twin.core.spread import LEVEL, Spread, spread
from twin.experiment.compare import MAPS
from twin.experiment.draws import DrawPlan

METRICS = ("mean_error_m", "max_error_m", "n_printed", "map_error_m")
OPTIONAL_METRICS = {"map_error_m"}  # compare only (a run's map has no truth beside it)
INTERVAL = (f"Student t interval ({LEVEL:.0%}) of the mean over the draws, "
            "m +- t(0.975, n-1) s/sqrt(n)")


@dataclass(frozen=True)
class DrawsSummary:
    kind: str
    seeds: tuple[int, ...]
    failed: tuple[int, ...]
    maps: dict[str, dict[str, Spread]]  # map -> metric -> spread over draws
    reduction_pct: Spread | None

    def as_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"runs": len(self.seeds), "kind": self.kind,
                               "seeds": list(self.seeds), "failed": list(self.failed),
                               "interval": INTERVAL, "maps": list(self.maps)}
        for name, figs in self.maps.items():
            doc[name] = {k: s.as_dict() for k, s in figs.items()}
        if self.reduction_pct is not None:
            doc["reduction_pct"] = self.reduction_pct.as_dict()
        return doc


def _read(path: Path) -> dict[str, Any] | None:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def summarize_draws(plan: DrawPlan, failed: tuple[int, ...]) -> DrawsSummary:
    """The figures of the draws' own summaries (DIR/run_<i>/summary.json)."""
    docs = [None if s in failed else _read(plan.run_dir(i) / "summary.json")
            for i, s in enumerate(plan.seeds)]
    maps: tuple[str, ...]
    if plan.kind == "compare":
        maps = MAPS
        per_map = {m: [None if d is None else d.get(m) for d in docs] for m in maps}
    else:
        maps = (str(plan.options.get("map_source", "optimized")),)
        per_map = {maps[0]: docs}
    figs = {m: {k: spread([None if d is None else d.get(k) for d in per_map[m]])
                for k in METRICS
                if k not in OPTIONAL_METRICS or any(d and d.get(k) is not None
                                                    for d in per_map[m])} for m in maps}
    red = (spread([None if d is None else d.get("reduction_pct") for d in docs])
           if plan.kind == "compare" else None)
    bad = tuple(s for s, d in zip(plan.seeds, docs, strict=True) if d is None)
    return DrawsSummary(plan.kind, plan.seeds, bad, figs, red)


def format_summary(s: DrawsSummary) -> str:
    """The table the CLI prints: mean [95 % interval] per map and figure."""
    lines = [f"{s.kind} over {len(s.seeds)} draws (seeds {s.seeds[0]}..{s.seeds[-1]}); "
             f"mean [{INTERVAL}]"]
    for name, figs in s.maps.items():
        parts = [f"{k} {_fmt(k, v)}" for k, v in figs.items()]
        lines.append(f"{name:>9}: " + "; ".join(parts))
    if s.reduction_pct is not None:
        lines.append(f"{'reduction':>9}: {_fmt('reduction_pct', s.reduction_pct)}")
    if s.failed:
        lines.append(f"failed draws (seeds): {', '.join(map(str, s.failed))}")
    return "\n".join(lines)


def scale(metric: str) -> tuple[float, str]:
    """Display factor and unit of a figure (errors in mm)."""
    if metric.endswith("_m"):
        return 1e3, "mm"
    if metric.endswith("_pct"):
        return 1.0, "%"
    return 1.0, "stations"


def _fmt(metric: str, s: Spread) -> str:
    f, unit = scale(metric)
    if s.mean is None:
        return "-"
    ci = "" if s.ci95 is None else f" [{s.ci95[0] * f:.1f}, {s.ci95[1] * f:.1f}]"
    return f"{s.mean * f:.1f}{ci} {unit}"

"""``twin regress``: did a change make the figures of a ``--runs`` output worse?

Two DIR/summary.json files of ``--runs`` made with the same seeds are paired draw by draw
(seed S+i of the base with seed S+i of the candidate: the survey and the noise streams are
shared, so their variance cancels in the difference). Per map and figure: the base and
candidate means, the 95 % paired t interval of ``candidate - base``
(:func:`twin.core.spread.paired_difference`) and a verdict (:func:`twin.core.spread.verdict`):
``worse`` when the interval of the change lies wholly on the worse side and the mean difference
exceeds the threshold (lower is better for errors, higher for ``n_printed`` and
``reduction_pct``), ``better`` the other way, else ``no change``. For the errors (scale
figures: they grow in proportion to the map's error, whose luck differs from seed to seed)
the interval of the change is the paired ratio's (:func:`twin.core.spread.paired_ratio`,
geometric mean of candidate / base): a survey four times as noisy multiplies every draw's
errors by about four, a constant ratio, while the differences spread as widely as the draws.
The difference's interval is printed for every figure. Thresholds are in display units (mm,
stations, percentage points).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from twin.core.spread import PairedDiff, paired_difference, paired_ratio, verdict
from twin.errors import InputError
from twin.experiment.summary import METRICS, OPTIONAL_METRICS, scale

ALL_METRICS = (*METRICS, "reduction_pct")
HIGHER_IS_BETTER = {"n_printed", "reduction_pct"}
SCALE_FIGURES = {"mean_error_m", "max_error_m", "map_error_m"}  # judged by the paired ratio
BOTH_MAPS = "-"  # the "map" of reduction_pct (it compares the two maps of a compare)


@dataclass(frozen=True)
class Draws:
    path: Path
    seeds: tuple[int, ...]
    figures: dict[tuple[str, str], tuple[float | None, ...]]  # (map, metric) -> per seed


def _values(path: Path, key: str, entry: Any, n: int) -> tuple[float | None, ...]:
    vals = entry.get("values") if isinstance(entry, dict) else None
    if not isinstance(vals, list) or len(vals) != n or not all(
            v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in vals):
        raise InputError(str(path), f"{key}.values", f"a list of {n} numbers or nulls (one "
                         "per draw)")
    return tuple(None if v is None or not math.isfinite(v) else float(v) for v in vals)


def load_draws(directory: str | Path) -> Draws:
    """DIR/summary.json of ``--runs``, checked (one-line errors naming file and key)."""
    path = Path(directory) / "summary.json"
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(str(path), "<file>", "the summary.json of a --runs output "
                         "(twin compare/run --runs N --out DIR)") from None
    except (OSError, ValueError) as exc:
        raise InputError(str(path), "<file>", f"a JSON summary of --runs ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("runs"), int):
        raise InputError(str(path), "runs", "the number of draws (a summary of --runs N; "
                         "a single run's summary has none)")
    n = doc["runs"]
    seeds = doc.get("seeds")
    if (not isinstance(seeds, list) or len(seeds) != n
            or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)):
        raise InputError(str(path), "seeds", f"a list of {n} integer seeds")
    maps = doc.get("maps")
    if not isinstance(maps, list) or not maps or not all(isinstance(m, str) for m in maps):
        raise InputError(str(path), "maps", "a list of map names")
    figures: dict[tuple[str, str], tuple[float | None, ...]] = {}
    for m in maps:
        if not isinstance(doc.get(m), dict):
            raise InputError(str(path), m, "the figures of that map")
        for k in METRICS:
            if k in OPTIONAL_METRICS and k not in doc[m]:
                continue  # a summary of a run, or of a release before the figure
            figures[(m, k)] = _values(path, f"{m}.{k}", doc[m].get(k), n)
    if "reduction_pct" in doc:
        figures[(BOTH_MAPS, "reduction_pct")] = _values(path, "reduction_pct",
                                                        doc["reduction_pct"], n)
    return Draws(path, tuple(seeds), figures)


@dataclass(frozen=True)
class Comparison:
    map: str
    metric: str
    diff: PairedDiff | None  # None: no pair has the figure on both sides
    threshold: float  # in the metric's own unit (m, stations, %)
    verdict: str
    ratio: tuple[float, tuple[float, float]] | None = None  # geometric-mean ratio, interval

    def as_dict(self) -> dict[str, Any]:
        d = self.diff
        return {"map": self.map, "metric": self.metric, "verdict": self.verdict,
                "threshold": self.threshold,
                **({} if d is None else {"n_pairs": d.n, "base_mean": d.base_mean,
                                         "candidate_mean": d.candidate_mean,
                                         "diff_mean": d.diff_mean, "diff_ci95": list(d.ci95)}),
                **({} if self.ratio is None else {"ratio": self.ratio[0],
                                                  "ratio_ci95": list(self.ratio[1])})}


def regress(base: Draws, candidate: Draws, metrics: tuple[str, ...] = ALL_METRICS,
            thresholds: dict[str, float] | None = None) -> list[Comparison]:
    """Pair the draws by seed and compare every (map, metric) both sides have.
    ``thresholds``: metric -> minimum relevant difference in display units (default 0)."""
    if set(base.seeds) != set(candidate.seeds) or len(base.seeds) != len(candidate.seeds):
        raise InputError(str(candidate.path), "seeds", f"the seeds of the base "
                         f"({_seeds(base.seeds)}; got {_seeds(candidate.seeds)}): pair draws "
                         "made with the same --seed and --runs")
    order = [candidate.seeds.index(s) for s in base.seeds]
    keys = [k for k in base.figures if k in candidate.figures and k[1] in metrics]
    if not keys:
        raise InputError(str(candidate.path), "maps", f"a map and figure of the base "
                         f"({', '.join(sorted({m for m, _ in base.figures}))}) among "
                         f"{', '.join(metrics)}")
    out = []
    for m, k in keys:
        f, _ = scale(k)
        thr = (thresholds or {}).get(k, 0.0) / f
        cand = candidate.figures[(m, k)]
        b, c = base.figures[(m, k)], [cand[j] for j in order]
        diff = paired_difference(b, c)
        ratio = paired_ratio(b, c) if k in SCALE_FIGURES else None
        v = "no data" if diff is None else verdict(diff, k in HIGHER_IS_BETTER, thr,
                                                   None if ratio is None else ratio[1])
        out.append(Comparison(m, k, diff, thr, v, ratio))
    return out


def _seeds(seeds: tuple[int, ...]) -> str:
    return ", ".join(map(str, seeds[:6])) + (", ..." if len(seeds) > 6 else "")


def format_comparisons(rows: list[Comparison]) -> str:
    lines = [f"{'map':<10}{'metric':<14}{'base':>9}{'cand':>9}{'diff':>9}"
             f"{'95% interval of diff':>26}{'ratio [95%]':>22}  verdict"]
    for c in rows:
        f, unit = scale(c.metric)
        d = c.diff
        if d is None:
            lines.append(f"{c.map:<10}{c.metric:<14}{'-':>9}{'-':>9}{'-':>9}{'-':>26}"
                         f"{'-':>22}  {c.verdict}")
            continue
        ci = f"[{d.ci95[0] * f:+.2f}, {d.ci95[1] * f:+.2f}] {unit}"
        r = ("-" if c.ratio is None else
             f"{c.ratio[0]:.2f} [{c.ratio[1][0]:.2f}, {c.ratio[1][1]:.2f}]")
        lines.append(f"{c.map:<10}{c.metric:<14}{d.base_mean * f:>9.2f}"
                     f"{d.candidate_mean * f:>9.2f}{d.diff_mean * f:>+9.2f}{ci:>26}{r:>22}  "
                     f"{c.verdict}")
    return "\n".join(lines)

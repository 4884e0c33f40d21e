"""Fit the imperfection magnitudes that make the twin reproduce the paper's Table 3 (issue 11.4).

    .venv/bin/python scripts/fit_paper.py [--samples 3600] [--seed 1] [--out DIR]

Set-up (every choice stated before the fit):

* Maps: the paper's own Table 2, original and optimized columns, are the localizer's maps.
* Truth of the reflectors: unknown. The paper's Fig. 13 "errors of the measured landmarks" are
  exactly |original - optimized| of Table 2 (l6 x 74 mm, l3 y 31.1 mm, l8 78.33 mm, l4 0.99 mm),
  i.e. the paper itself takes the optimized map as the reference. Truth = optimized +
  alpha (original - optimized), alpha a fit parameter in [0, 1] (0: the paper's view; the truth
  lies between its two estimates).
* Stations: Table 3 truth columns, heading 90 deg (the world's assumption), no walls (the paper's
  15 stations were chosen "without considering ... reflectors blocked by the printed buildings").
* Static evaluation: the robot placed at each station, one scan of both scanners, global
  localization without a prior (``twin.core.localizer``), the SAME scans for both maps.
* Imperfections: the ``datasheet`` preset (docs/imperfections.md) plus the fitted terms.
* Targets (Table 3): mean station error of each map (326.2 / 253.8 mm), mean x and y offsets of
  each map ((-15.1, +258.2) / (+43.0, +213.2) mm) and the reduction (22.2 %).

Parameters and their physically plausible bounds, fixed BEFORE the fit:

  mount dx, dy per scanner     +-0.010 m   assumption: bracket holes and hand assembly; a mount a
                                           centimetre off is visible with a ruler
  mount dyaw per scanner       +-0.5 deg   assumption: a bracket turned by more is visible by eye
  range offset per scanner     +-0.030 m   assumption: uncalibrated ToF offset of a few cm (no
                                           R2000 accuracy figure in shared/notes)
  alpha (truth between maps)   0 .. 1      see above
  reflector bumped after survey 0 .. 0.05 m assumption: a pole knocked by up to 5 cm (one of nine,
                                           the datasheet preset's fraction; direction seeded)
  pole tilt                    0 .. 1 deg  assumption: poles plumbed with a bubble level
  frame offset dx, dy          +-0.030 m   NOT a robot imperfection: the truth (motion capture,
                                           Eq. 25 chain calibration bar -> marker -> robot) in
                                           another frame than the map; assumption: a registration
                                           through a calibration bar is good to a few cm

Three fits on the same linearized twin, each re-verified with the full twin:
  A "plausible": the bounds above;
  B "frame": A with the frame offset free (+-0.5 m): what a frame mismatch explains;
  C "needed": the robot's terms (mounts, ranges, bump) x 20, pole tilt x 5 (the world file's
    limit), alpha 0..1, the frame offset within its plausible +-3 cm: what the table would need
    from the robot itself.
Sequential linear surrogate (see ``fit``): forward differences of the full twin with the
absolute steps STEP, common random numbers (one seed for every run), the statistics fitted by
bounded least squares on the linearized station errors, re-evaluated and re-linearized; a weak
pull towards zero (REG) picks the smallest terms that match; a lost station costs as much as a
10 cm miss of a target. (A trust region directly on the twin stalls: the mean of norms is not
smooth near zero and the localizer's outlier rejection makes the twin piecewise.)
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer
from twin.sim.simulation import Simulation
from twin.tools.validate import Node
from twin.world import World, load_world
from twin.world.imperfections_file import parse_imperfections
from twin.world.localization import localizer_config

ROOT = Path(__file__).resolve().parents[1]
# the shared data beside the repository (a worktree sits one level deeper), or the tests' copy
PAPER_DIRS = (ROOT.parent / "shared" / "paper", ROOT.parent.parent / "shared" / "paper",
              ROOT / "tests" / "data")
WORLD = ROOT / "worlds" / "paper_workshop.yaml"
SCANNERS = ("scanner_front_left", "scanner_rear_right")
NAMES = ("fl_dx_m", "fl_dy_m", "fl_dyaw_rad", "rr_dx_m", "rr_dy_m", "rr_dyaw_rad",
         "fl_range_m", "rr_range_m", "alpha", "bump_m", "pole_tilt_rad", "frame_dx_m",
         "frame_dy_m")
DEG = math.radians(1.0)
# the plausible bounds of the module docstring, fixed before the fit: (lower, upper)
LO = np.array([-0.010, -0.010, -0.5 * DEG] * 2 + [-0.030, -0.030, 0.0, 0.0, 0.0, -0.030, -0.030])
HI = np.array([0.010, 0.010, 0.5 * DEG] * 2 + [0.030, 0.030, 1.0, 0.05, 1.0 * DEG, 0.030, 0.030])
STEP = np.array([0.003, 0.003, 0.1 * DEG] * 2 + [0.005, 0.005, 0.2, 0.01, 0.2 * DEG, 0.01, 0.01])
SIM = slice(0, 11)  # parameters the simulation needs; the frame offset is applied afterwards
FRAME = slice(11, 13)
TOL = np.array([0.010, 0.010, 0.010, 0.010, 0.010, 0.010, 0.02])  # weights: 10 mm, 2 % points
REG = 0.05  # weak pull towards zero (relative to each bound): the smallest terms that match


@dataclass(frozen=True)
class Targets:
    mean_m: tuple[float, float]  # original, optimized
    offset_m: tuple[tuple[float, float], tuple[float, float]]
    reduction: float


def read_csv(name: str) -> list[dict[str, str]]:
    for d in PAPER_DIRS:
        if (d / name).is_file():
            with (d / name).open() as f:
                return list(csv.DictReader(f))
    raise FileNotFoundError(f"{name} in none of {[str(d) for d in PAPER_DIRS]}")


def paper_maps() -> tuple[tuple[str, ...], dict[str, np.ndarray]]:
    rows = read_csv("table2_reflectors.csv")
    ids = tuple(r["reflector"] for r in rows)
    return ids, {m: np.array([[float(r[f"x_{m}_m"]), float(r[f"y_{m}_m"])] for r in rows])
                 for m in ("original", "optimized")}


def table3() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    rows = read_csv("table3_stations.csv")
    truth = np.array([[float(r["x_truth_m"]), float(r["y_truth_m"])] for r in rows])
    return truth, {m: np.array([[float(r[f"x_{m}_m"]), float(r[f"y_{m}_m"])] for r in rows])
                   for m in ("original", "optimized")}


def stats(err: dict[str, np.ndarray]) -> np.ndarray:
    """[mean_o, mean_p, dx_o, dy_o, dx_p, dy_p, reduction] of (15, 2) error vectors per map
    (over the localized stations)."""
    o, p = (e[np.all(np.isfinite(e), axis=1)] for e in (err["original"], err["optimized"]))
    mo, mp = np.linalg.norm(o, axis=1).mean(), np.linalg.norm(p, axis=1).mean()
    return np.array([mo, mp, *o.mean(0), *p.mean(0), 1.0 - mp / mo])


def n_lost(err: dict[str, np.ndarray]) -> int:
    return int(sum(np.sum(~np.all(np.isfinite(e), axis=1)) for e in err.values()))


def rigid_residual(est: np.ndarray, truth: np.ndarray) -> float:
    """Mean error after the best rigid transform est -> truth (Kabsch; lost rows left out)."""
    ok = np.all(np.isfinite(est), axis=1)
    est, truth = est[ok], truth[ok]
    me, mt = est.mean(0), truth.mean(0)
    U, _, Vt = np.linalg.svd((est - me).T @ (truth - mt))
    D = np.diag([1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return float(np.linalg.norm((est - me) @ R.T + mt - truth, axis=1).mean())


class Twin:
    """Static station errors of the twin for a parameter vector (see module docstring)."""

    def __init__(self, samples: int, seed: int) -> None:
        base = load_world(WORLD)
        self.world = replace(base, scanner=replace(base.scanner, samples=samples))
        self.seed = seed
        self.ids, self.maps = paper_maps()
        self.truth, _ = table3()
        self.n_evals = 0
        self._cache: dict[tuple[float, ...], dict[str, np.ndarray]] = {}

    def world_for(self, p: np.ndarray) -> World:
        xy = self.maps["optimized"] + p[8] * (self.maps["original"] - self.maps["optimized"])
        refl = tuple(replace(r, xy=(float(xy[self.ids.index(r.id)][0]),
                                    float(xy[self.ids.index(r.id)][1])))
                     for r in self.world.reflectors)
        imp = {"preset": "datasheet", "scanners": {
            s: {"mount_error": [float(v) for v in p[3 * i:3 * i + 3]],
                "range_offset_m": float(p[6 + i])} for i, s in enumerate(SCANNERS)},
            "site": {"bump_m": float(p[9]), "pole_tilt_rad": float(p[10])}}
        imperfections = parse_imperfections(Node("fit_paper", "", {"imperfections": imp},
                                                 ("imperfections",)))
        return replace(self.world, reflectors=refl, imperfections=imperfections)

    def errors(self, p: np.ndarray) -> dict[str, np.ndarray]:
        """(15, 2) estimate minus the paper's truth (its own frame: truth + frame offset)."""
        key = tuple(np.round(p[SIM], 12))
        if key not in self._cache:
            self._cache[key] = self._simulate(p)
        return {m: e - p[FRAME] for m, e in self._cache[key].items()}

    def _simulate(self, p: np.ndarray) -> dict[str, np.ndarray]:
        self.n_evals += 1
        world = self.world_for(p)
        d = float(np.median([r.diameter_m for r in world.reflectors]))
        out = {m: np.full((len(self.truth), 2), np.nan) for m in self.maps}
        with Simulation(world, threads=False) as sim:
            sim.walls.set_all(0)
            locs = {m: Localizer(LandmarkMap(self.ids, xy.copy(), np.full(len(self.ids), d)),
                                 sim.extrinsics(), localizer_config(world))
                    for m, xy in self.maps.items()}
            for i, st in enumerate(world.stations):
                sim.set_base_pose((st.xy[0], st.xy[1], st.yaw_rad))
                scans = sim.scan(np.random.default_rng([self.seed, i]))
                for m, loc in locs.items():
                    est = loc.localize(scans)
                    if math.isfinite(est.x) and est.status not in ("lost", "ambiguous"):
                        out[m][i] = (est.x - st.xy[0], est.y - st.xy[1])
        return out


def flat(e: dict[str, np.ndarray]) -> np.ndarray:
    return np.concatenate([e["original"].ravel(), e["optimized"].ravel()])


def unflat(v: np.ndarray) -> dict[str, np.ndarray]:
    n = v.size // 4
    return {"original": v[:2 * n].reshape(n, 2), "optimized": v[2 * n:].reshape(n, 2)}


def linearize(twin: Twin, p0: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stacked station error vectors at p0 and their Jacobian (forward differences, STEP)."""
    e0 = flat(twin.errors(p0))
    J = np.zeros((e0.size, p0.size))
    for k in range(p0.size):
        h = STEP[k] if p0[k] + STEP[k] <= hi[k] else -STEP[k]
        q = p0.copy()
        q[k] += h
        J[:, k] = (flat(twin.errors(q)) - e0) / h
    return np.nan_to_num(e0), np.nan_to_num(J)


def cost(s: np.ndarray, lost: int, p: np.ndarray, target: np.ndarray, scale: np.ndarray) -> float:
    r = np.r_[(s - target) / TOL, 10.0 * lost, REG * p / scale]
    return float(r @ r)


def fit(twin: Twin, target: np.ndarray, lo: np.ndarray, hi: np.ndarray,
        rounds: int) -> tuple[np.ndarray, list[str]]:
    """Sequential linear surrogate: the station error VECTORS are linearized in the parameters
    (nearly linear: mounts, offsets, the truth's alpha, the frame), the Table 3 statistics
    (means of norms, offsets, reduction: nonlinear but cheap) fitted on that model by bounded
    least squares from several starts, the result evaluated with the full twin, and the model
    linearized again there. The best full-twin point is returned, with a log of the rounds."""
    scale = np.maximum(hi - lo, 1e-9)
    p = np.clip(np.zeros(len(NAMES)), lo, hi)
    e = twin.errors(p)
    best = (cost(stats(e), n_lost(e), p, target, scale), p)
    log = []
    for k in range(rounds):
        e0, J = linearize(twin, p, hi)
        p0 = p.copy()

        def res(q: np.ndarray, e0: np.ndarray = e0, J: np.ndarray = J,
                p0: np.ndarray = p0) -> np.ndarray:
            return np.r_[(stats(unflat(e0 + J @ (q - p0))) - target) / TOL, REG * q / scale]
        starts = [p0, 0.5 * (lo + hi), lo + 0.25 * scale, hi - 0.25 * scale]
        sols = [least_squares(res, np.clip(x, lo, hi), bounds=(lo, hi), x_scale=scale / 4)
                for x in starts]
        p = np.asarray(min(sols, key=lambda r: r.cost).x)
        e = twin.errors(p)
        c = cost(stats(e), n_lost(e), p, target, scale)
        log.append(f"round {k + 1}: model {describe(stats(unflat(e0 + J @ (p - p0))))}\n"
                   f"         twin  {describe(stats(e))}, {n_lost(e)} lost, cost {c:.0f}")
        if c < best[0]:
            best = (c, p)
    return best[1], log


def main(argv: list[str] | None = None) -> int:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=3600)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=3, help="surrogate rounds per case")
    ap.add_argument("--cases", default="ABC", help="which fits (letters, default ABC)")
    ap.add_argument("--out", default=None, help="write fit.json here")
    args = ap.parse_args(argv)
    truth, est = table3()
    err_paper = {m: e - truth for m, e in est.items()}
    target = stats(err_paper)
    print("Table 3: " + describe(target))
    for m in est:
        print(f"  {m}: after the best rigid transform {rigid_residual(est[m], truth) * 1e3:.1f} mm,"
              f" after removing the mean offset "
              f"{np.linalg.norm(err_paper[m] - err_paper[m].mean(0), axis=1).mean() * 1e3:.1f} mm")
    twin = Twin(args.samples, args.seed)
    zero = np.zeros(len(NAMES))
    print("twin, datasheet preset, alpha 0: " + describe(stats(twin.errors(zero))))
    wide = np.r_[np.full(8, 20.0), 1.0, 20.0, 5.0, 1.0, 1.0]  # tilt: the world's own limit
    cases = {"A plausible": (LO, HI),
             "B frame": (np.r_[LO[:11], -0.5, -0.5], np.r_[HI[:11], 0.5, 0.5]),
             "C needed": (np.r_[LO[:8] * 20, 0.0, 0.0, 0.0, LO[11:]], HI * wide)}
    report: dict[str, object] = {"target": target.tolist(), "names": NAMES}
    for name, (lo, hi) in cases.items():
        if args.cases and name[0] not in args.cases:
            continue
        p, log = fit(twin, target, lo, hi, args.rounds)
        e = twin.errors(p)
        s_fit = stats(e)
        print(f"\n{name}: " + ", ".join(f"{n} {_fmt(n, v)}" for n, v in zip(NAMES, p, strict=True)))
        print("\n".join("  " + line for line in log))
        print(f"  best: {describe(s_fit)}; {n_lost(e)} station estimates lost; after the best "
              "rigid transform " + " / ".join(
                  f"{rigid_residual(e[m] + twin.truth, twin.truth) * 1e3:.1f}" for m in e) + " mm")
        report[name] = {"params": p.tolist(), "stats": s_fit.tolist(), "lost": n_lost(e)}
    print(f"\n{twin.n_evals} twin evaluations")
    if args.out:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        (Path(args.out) / "fit.json").write_text(json.dumps(report, indent=1))
    return 0


def describe(s: np.ndarray) -> str:
    mo, mp, xo, yo, xp, yp = s[:6] * 1e3
    return (f"mean orig {mo:.1f} / opt {mp:.1f} mm, offsets orig ({xo:+.1f}, {yo:+.1f}) opt "
            f"({xp:+.1f}, {yp:+.1f}) mm, reduction {s[6] * 100:.1f} %")


def _fmt(name: str, v: float) -> str:
    if name.endswith("_rad"):
        return f"{math.degrees(v):+.3f} deg"
    if name.endswith("_m"):
        return f"{v * 1e3:+.1f} mm"
    return f"{v:.2f}"


if __name__ == "__main__":
    sys.exit(main())

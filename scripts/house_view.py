"""Reflectors in view per station as the imported house rises (make demo-house).

    python scripts/house_view.py WORLD.yaml OUT_DIR [--samples N]

Writes OUT_DIR/reflectors_in_view.txt and OUT_DIR/reflectors_in_view.png (bars: ring and
inside reflectors seen on an empty site and on arrival, in print order).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from twin.building.visibility import reflectors_in_view, view_table  # noqa: E402
from twin.errors import InputError  # noqa: E402
from twin.world import load_world  # noqa: E402


def main() -> int:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world")
    ap.add_argument("out")
    ap.add_argument("--samples", type=int, default=None, help="beams per scan")
    a = ap.parse_args()
    try:
        world = load_world(a.world)
    except InputError as err:
        print(err, file=sys.stderr)
        return 2
    if a.samples:
        world = replace(world, scanner=replace(world.scanner, samples=a.samples))
    rows = reflectors_in_view(world)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    text = view_table(rows)
    (out / "reflectors_in_view.txt").write_text(text + "\n")
    print(text)
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(10, 4))
    for dx, key, label in ((-0.2, "empty", "empty site"), (0.2, "arrival", "on arrival")):
        ring = [sum(i.startswith("r") for i in getattr(r, key)) for r in rows]
        ins = [len(getattr(r, key)) - g for r, g in zip(rows, ring, strict=True)]
        ax.bar(x + dx, ring, 0.4, label=f"ring ({label})", alpha=0.9 if dx > 0 else 0.4,
               color="tab:red")
        ax.bar(x + dx, ins, 0.4, bottom=ring, label=f"inside ({label})",
               alpha=0.9 if dx > 0 else 0.4, color="tab:green")
    ax.axhline(3, color="k", lw=0.8, ls="--", label="3 needed (trilateration)")
    ax.set_xticks(x, [r.station for r in rows])
    ax.set_ylabel("reflectors in view")
    ax.set_title(f"{world.name}: reflectors in view as the walls rise (print order)")
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(out / "reflectors_in_view.png", dpi=120)
    print(f"wrote {out / 'reflectors_in_view.txt'}, {out / 'reflectors_in_view.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

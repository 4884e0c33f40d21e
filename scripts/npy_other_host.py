"""Print the CPU features numpy dispatches above its baseline on this machine's build, for
``NPY_DISABLE_CPU_FEATURES``: with them disabled numpy runs its baseline kernels, as on a host
without them (``make test`` reruns the numeric tests so: ``pytest -m numeric``).

The names come from numpy itself (x86-64: X86_V3 X86_V4 AVX512_...; arm64: ASIMDHP ASIMDDP
SVE ...), so the same line works on either; the baseline cannot be disabled (numpy raises),
and a name numpy does not dispatch only warns. OpenBLAS picks its kernels per CPU too; it is
left alone (``OPENBLAS_CORETYPE`` is never set: some machines set it themselves to avoid
crashes), the tests' tolerances cover it.

    NPY_DISABLE_CPU_FEATURES="$(python scripts/npy_other_host.py)" pytest -q -m numeric
"""

from __future__ import annotations

import importlib


def dispatched_features() -> list[str]:
    """numpy's dispatch targets (``__cpu_dispatch__``) that are not in its baseline."""
    for name in ("numpy._core._multiarray_umath", "numpy.core._multiarray_umath"):
        try:
            mod = importlib.import_module(name)
        except ImportError:
            continue
        base = set(getattr(mod, "__cpu_baseline__", ()))
        return [f for f in getattr(mod, "__cpu_dispatch__", ()) if f not in base]
    return []


if __name__ == "__main__":
    print(" ".join(dispatched_features()))

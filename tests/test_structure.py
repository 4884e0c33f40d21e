"""The simulator's boundary (issue 26, deliverable 2), read from the source: MuJoCo is imported
only under ``twin/sim/`` (an allow-list, each entry with its reason), every ray is cast in one
module (the ray-casting seam ``twin/sim/raycast.py``), and the simulator's own modules keep the
house's sizes (300 lines a module, 150 a class, 8 positional parameters a function)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TWIN = Path(__file__).resolve().parents[1] / "twin"

#: Modules outside twin/sim/ that may import mujoco, and why.
MUJOCO_ALLOWED = {
    # restores MjModel/MjData of a mission checkpoint from their own binary state, by class
    # name, lazily inside the decoder; moving it into twin.sim would make twin.tools depend
    # on twin.sim and, through it, on twin.world (tools/ must stay free of world/)
    "tools/statefile.py": "checkpoint decoder rebuilds MjModel/MjData",
}
RAY_SEAM = "sim/raycast.py"
RAY_CALLS = ("mj_multiRay", "mj_ray")


def _modules() -> dict[str, ast.Module]:
    return {p.relative_to(TWIN).as_posix(): ast.parse(p.read_text(), str(p))
            for p in sorted(TWIN.rglob("*.py"))}


def _imports_mujoco(tree: ast.Module) -> bool:
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "mujoco"
                                                for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "mujoco":
            return True
    return False


def _ray_calls(tree: ast.Module) -> list[str]:
    return [node.attr if isinstance(node, ast.Attribute) else node.id
            for node in ast.walk(tree)
            if (isinstance(node, ast.Attribute) and node.attr in RAY_CALLS)
            or (isinstance(node, ast.Name) and node.id in RAY_CALLS)]


def test_mujoco_is_imported_only_under_sim() -> None:
    mods = _modules()
    importing = {m for m, tree in mods.items() if _imports_mujoco(tree)}
    assert importing, "the scan found no mujoco import at all: the check itself is broken"
    outside = {m for m in importing if not m.startswith("sim/")}
    assert outside <= set(MUJOCO_ALLOWED), sorted(outside - set(MUJOCO_ALLOWED))
    # an allow-list entry that no longer imports mujoco is stale: drop it
    stale = {m for m in MUJOCO_ALLOWED if m in mods and m not in importing}
    assert not stale, sorted(stale)
    assert not any(m.startswith("core/") for m in importing)


def test_every_ray_is_cast_in_the_one_seam() -> None:
    casting = {m for m, tree in _modules().items() if _ray_calls(tree)}
    assert casting == {RAY_SEAM}, sorted(casting)


@pytest.mark.parametrize("text, want", [
    ("import mujoco\n", True), ("import mujoco.viewer as v\n", True),
    ("from mujoco import MjModel\n", True), ("import numpy\n", False),
    ("def f():\n    import mujoco\n", True),
])
def test_the_import_scan_sees_every_form(text: str, want: bool) -> None:
    assert _imports_mujoco(ast.parse(text)) is want


def test_the_ray_scan_sees_calls() -> None:
    assert _ray_calls(ast.parse("mujoco.mj_multiRay(m, d)\n")) == ["mj_multiRay"]
    assert _ray_calls(ast.parse("from mujoco import mj_ray\nmj_ray(m)\n")) == ["mj_ray"]
    assert _ray_calls(ast.parse("x.cast(o, v)\n")) == []


def test_every_module_keeps_the_house_sizes() -> None:
    """Issue 26 item 5, over all of twin/: 300 lines a module, 150 a class, 8 positional
    parameters a function (self and cls not counted)."""
    for name, tree in _modules().items():
        lines = (TWIN / name).read_text().count("\n")
        assert lines <= 300, (name, lines)
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                n = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                assert n <= 150, (name, node.name, n)
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                a = node.args
                pos = [x for x in a.posonlyargs + a.args if x.arg not in ("self", "cls")]
                assert len(pos) <= 8, (name, node.name, len(pos))


def _imported(tree: ast.Module) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


@pytest.mark.parametrize("package, forbidden", [
    ("ros/", ("twin.mission",)),  # a bag replays on the robot's software, not the simulator
    ("tools/", ("twin.world",)),  # file I/O below the world's schema
    ("robot/", ("twin.mission", "twin.sim", "mujoco")),  # the robot's software, no simulator
    ("core/", ("twin.mission", "twin.sim", "twin.robot", "twin.world", "mujoco")),
    ("cli/", ("twin.sim", "mujoco")),  # parse and print; the jobs are library calls
])
def test_the_layers_import_downwards(package: str, forbidden: tuple[str, ...]) -> None:
    bad = sorted((m, i) for m, tree in _modules().items() if m.startswith(package)
                 for i in _imported(tree) if any(i == f or i.startswith(f + ".")
                                                  for f in forbidden))
    assert not bad, bad


def test_the_import_walk_sees_from_imports() -> None:
    assert _imported(ast.parse("from twin.mission.loop import x\nimport twin.sim\n")) == {
        "twin.mission.loop", "twin.sim"}

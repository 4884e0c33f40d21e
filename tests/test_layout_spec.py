"""The imported building's reflector-layout plan spec (issue 29, item 4): ``twin import
--plan-spec`` writes a spec every ``twin plan-layout`` reads, with candidates outside the site
and on the walls' faces inside the building, none where the arm sweeps (``arm_sweeps``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from twin.cli.main import main
from twin.tools.shared import shared_data_dir

pytest.importorskip("ifcopenshell")

from twin.building.reflectors import ARM_GAP_M, arm_fan  # noqa: E402
from twin.building.stations import a1_positions  # noqa: E402
from twin.plan.candidates import build_candidates  # noqa: E402
from twin.plan.spec import load_plan_spec  # noqa: E402

_DATA = shared_data_dir()
FZK = None if _DATA is None else _DATA / "ifc" / "AC20-FZK-Haus.ifc"
pytestmark = pytest.mark.skipif(FZK is None or not FZK.is_file(), reason="shared/data not found")


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("house")
    assert main(["import", "--ifc", str(FZK), "--out", str(d / "house.yaml"),
                 "--plan-spec", str(d / "plans" / "spec.yaml")]) == 0
    return d / "plans" / "spec.yaml"


def test_the_spec_loads_and_keeps_the_gauge(spec_path: Path) -> None:
    spec = load_plan_spec(spec_path)  # base_world relative to the spec's own folder
    assert spec.world.name and spec.fixed == spec.world.survey.gauge
    assert spec.requirements.k == 4 and spec.requirements.one_out
    assert spec.keep_out.arm_sweeps


def test_candidates_inside_and_outside_none_in_an_arms_sweep(spec_path: Path) -> None:
    spec = load_plan_spec(spec_path)
    w = spec.world
    xy = build_candidates(spec).xy
    (x0, y0), (sx, sy) = w.plan.origin_xy, w.plan.size_xy
    out = (xy[:, 0] < x0) | (xy[:, 0] > x0 + sx) | (xy[:, 1] < y0) | (xy[:, 1] > y0 + sy)
    assert out.sum() >= 20 and (~out).sum() >= 20  # the band and the walls' faces
    for s in w.stations:
        a1 = a1_positions(np.array([s.xy]), s.yaw_rad, w.robot.arm_base_xy_m)[0]
        fan = arm_fan(a1, w.unit(s.unit).geometry.points(0.05))
        d = np.linalg.norm(xy[:, None, :] - fan[None], axis=2).min(axis=1)
        assert d.min() >= ARM_GAP_M - 1e-9, (s.id, float(d.min()))


def test_arm_sweeps_off_keeps_more_candidates(spec_path: Path, tmp_path: Path) -> None:
    """The key is optional and off by default: specs written before it are unchanged."""
    text = spec_path.read_text().replace("arm_sweeps: true", "arm_sweeps: false")
    p = spec_path.parent / "off.yaml"
    p.write_text(text)
    assert len(build_candidates(load_plan_spec(p)).xy) > len(
        build_candidates(load_plan_spec(spec_path)).xy)


def test_plan_spec_beside_out_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                         ) -> None:
    out = tmp_path / "w.yaml"
    assert main(["import", "--ifc", str(FZK), "--out", str(out), "--plan-spec", str(out)]) == 2
    assert "--plan-spec" in capsys.readouterr().err and not out.exists()

"""The mapping lap (``MissionConfig.mapping_lap``, ``twin run --mapping-lap``): before the
first print the robot drives its stations once on the site as it stands, refining the map
online (issue 28's back end) from its own scans, so the first stations print on a map refined
by thousands of 5 mm ranges rather than on the survey alone.

Why: with the honest protection level (issue 27) the map's own covariance is most of the bound;
a 1 cm tape survey leaves it 20-40 mm at the first stations, above the DIN 18202 tolerance of
12-24 mm, while the robot's scans bring the map to about a millimetre within a few stations
(docs/slam.md). A crew does the same when it drives the robot round the site before printing.

At each station of the lap the robot stops, takes the repeated measurement (paper Sec. 3.2.2)
and resets its filter from it when the fix is bounded (a finite protection level: the
refiner starts from the first such fix, :func:`twin.robot.estimator.bounded`); nothing is
printed and no station trigger fires (faults and reflectors ``installed_at`` a station wait
for the mission to serve it). The refined map is adopted at every stop, as a station does.
"""

from __future__ import annotations

from twin.mission.checkpoint import MissionRun
from twin.mission.settle import settle_and_measure
from twin.robot.estimator import bounded

LAP = "lap"  # the estimator's tag while lapping: a reflector first seen here says so


def mapping_lap(run: MissionRun) -> int:
    """Drive ``run``'s stations once before printing, refining the map; the number of
    stations reached. Needs the refiner (``MissionConfig.refine_map``)."""
    loop, driver = run.loop, run.driver
    est = loop.estimator
    if est.refiner is None:
        raise ValueError("mapping_lap needs refine_map (the map's survey refined online)")
    loop.event(LAP, "lap", f"mapping lap over {len(run.stations)} stations")
    reached = 0
    for st in run.stations:
        est.tag = LAP
        failure = driver.drive_to(st)
        if failure:
            loop.event(LAP, "lap", f"{st.id} not reached: {failure}")
            continue
        reached += 1
        _adopt(run)
        fix = settle_and_measure(loop, run.config.settle_s, driver.scan_hz)
        if bounded(fix):
            loop.reset_to(fix, LAP)
    _adopt(run)
    loop.event(LAP, "lap", f"mapping lap done: {reached} of {len(run.stations)} stations "
               f"reached, map version {est.store.version}")
    return reached


def _adopt(run: MissionRun) -> None:
    """The refined map into its owner, as a station adopts it; observers hear a change."""
    est = run.loop.estimator
    version = est.store.version
    est.arrived()
    if est.store.version != version:
        run.loop.map_changed(LAP)

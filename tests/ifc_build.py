"""Small IFC files for the import tests, written with ifcopenshell's API (millimetres)."""

from __future__ import annotations

import math

import numpy as np


def new_file(run):
    """An IFC4 file in millimetres with a project and Body/Axis contexts:
    (file, project, body context, axis context)."""
    f = run("project.create_file", version="IFC4")
    project = run("root.create_entity", f, ifc_class="IfcProject", name="p")
    run("unit.assign_unit", f)  # millimetres: the reader must scale
    model = run("context.add_context", f, context_type="Model")
    body = run("context.add_context", f, context_type="Model", context_identifier="Body",
               target_view="MODEL_VIEW", parent=model)
    axis = run("context.add_context", f, context_type="Plan", context_identifier="Axis",
               target_view="GRAPH_VIEW", parent=model)
    return f, project, body, axis


def arc_wall(run, f, body, axis, storey, matrix_m, centre_mm, r_mm, t_mm, deg, n_pts):
    """A curved IfcWall: an annular-sector body (``n_pts`` per face, 2.5 m high) about
    ``centre_mm`` from ``deg[0]`` to ``deg[1]``, its Axis a trimmed IfcCircle; placed by
    ``matrix_m`` (metres, as the API takes it)."""
    w = run("root.create_entity", f, ifc_class="IfcWall", name="round")
    run("geometry.edit_object_placement", f, product=w, matrix=matrix_m)
    run("spatial.assign_container", f, products=[w], relating_structure=storey)
    (cx, cy), r, t = centre_mm, r_mm, t_mm
    ang = np.radians(np.linspace(deg[0], deg[1], n_pts))
    ring = [(cx + (r + t / 2) * math.cos(a), cy + (r + t / 2) * math.sin(a)) for a in ang]
    ring += [(cx + (r - t / 2) * math.cos(a), cy + (r - t / 2) * math.sin(a)) for a in ang[::-1]]
    pts = [f.createIfcCartesianPoint(p) for p in [*ring, ring[0]]]
    profile = f.createIfcArbitraryClosedProfileDef("AREA", None, f.createIfcPolyline(pts))
    solid = f.createIfcExtrudedAreaSolid(
        profile, f.createIfcAxis2Placement3D(f.createIfcCartesianPoint((0.0, 0.0, 0.0))),
        f.createIfcDirection((0.0, 0.0, 1.0)), 2500.0)
    circle = f.createIfcCircle(f.createIfcAxis2Placement2D(
        f.createIfcCartesianPoint((cx, cy))), r)
    curve = f.createIfcTrimmedCurve(circle, [f.create_entity("IfcParameterValue", deg[0])],
                                    [f.create_entity("IfcParameterValue", deg[1])], True,
                                    "PARAMETER")
    w.Representation = f.createIfcProductDefinitionShape(None, None, [
        f.createIfcShapeRepresentation(body, "Body", "SweptSolid", [solid]),
        f.createIfcShapeRepresentation(axis, "Axis", "Curve2D", [curve])])
    return w

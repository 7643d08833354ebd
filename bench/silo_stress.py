#!/usr/bin/python3
"""The stress inside a silo pack from a run's ParaView snapshots (vtk/particles_*.vtp and
vtk/contacts_*.vtp), on a grid of cells over the cylinder.

  bench/silo_stress.py RUN_DIR [--times -0.01,1,3] [--columns 5] [--band 0.1] [--json OUT]

For each snapshot nearest to the requested times (s after the opening) and each cell, the
coarse-grained (Love-Weber) stress of the pebble-pebble contacts whose contact point lies in the
cell, compression positive:

  sigma = (1 / A) sum_c (X_b - X_a) (x) f_b

with f_b the contact force on body b (normal along the pebbles' line of centres, shear along its
quarter turn, from contacts_*.vtp) and X the body reference points (the mean of the body's
pebble centres: any point of a rigid body gives the same sum up to the net force on it, which
vanishes at rest and is small in slow flow). Per cell it prints K = sigma_xx / sigma_yy, the
mobilised internal friction tau_max / p_mean (p_mean = (sigma_xx + sigma_yy) / 2, tau_max the
Mohr circle's radius: its sine-of-friction-angle), the angle of the major principal stress from
the vertical (0: vertical, +-90: horizontal, an arch), and the share of sliding contacts. Beside
each band, the mean vertical stress over the width and the wall pressure of the band's sections
(pressure.csv, the snapshot's window, mean of both walls).

The cells' width is the cylinder's divided by --columns, their height --band (default the
pressure sections' length).

--window T0,T1 adds the mechanism table of the flow: per band, the static state (the last
snapshot before the opening) against the mean over the snapshots from T0 to T1 s after it, of
the mean vertical stress over the width, the wall pressure, their ratio K_w = p / sigma_yy and
the bulk K = sigma_xx / sigma_yy; and, from wall_load.csv over the same window, the cylinder
walls' share of the weight and their tau_w / p_w. Several RUN_DIRs (fill seeds) are averaged.
Needs /usr/bin/python3 with python3-vtk9 and numpy.
"""
import argparse
import json
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader


def read_vtp(path):
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(path)
    reader.Update()
    data = reader.GetOutput()
    points = vtk_to_numpy(data.GetPoints().GetData()) if data.GetPoints() else np.zeros((0, 3))
    point_data = {data.GetPointData().GetArrayName(i): vtk_to_numpy(data.GetPointData().GetArray(i))
                  for i in range(data.GetPointData().GetNumberOfArrays())}
    cell_data = {data.GetCellData().GetArrayName(i): vtk_to_numpy(data.GetCellData().GetArray(i))
                 for i in range(data.GetCellData().GetNumberOfArrays())}
    return points, point_data, cell_data


def snapshots(run):
    series = ET.parse(os.path.join(run, "vtk", "series.pvd")).getroot()
    sets = {}
    for ds in series.iter("DataSet"):
        sets.setdefault(float(ds.get("timestep")), {})[int(ds.get("part"))] = ds.get("file")
    return sets


def body_points(points, body_id):
    """Mean pebble centre of each body, as an array indexed like the pebbles."""
    ids, inverse = np.unique(body_id, return_inverse=True)
    sums = np.zeros((len(ids), 2))
    np.add.at(sums, inverse, points[:, :2])
    counts = np.bincount(inverse)
    return (sums / counts[:, None])[inverse]


def cell_stress(run, t, files, half_width, band, columns, sections):
    pebbles, pd, _ = read_vtp(os.path.join(run, "vtk", files[0]))
    lines, _, cd = read_vtp(os.path.join(run, "vtk", files[1]))
    reference = body_points(pebbles, pd["body_id"])
    index = {(x, y): k for k, (x, y) in enumerate(map(tuple, pebbles[:, :2]))}
    a, b = lines[0::2, :2], lines[1::2, :2]
    pair = cd["is_wall"] == 0
    ia = np.array([index.get((x, y), -1) for x, y in map(tuple, a[pair])], dtype=int)
    ib = np.array([index.get((x, y), -1) for x, y in map(tuple, b[pair])], dtype=int)
    if (ia < 0).any() or (ib < 0).any():
        raise ValueError(f"{files[1]}: a contact's end is not a pebble centre of {files[0]}")
    a, b = a[pair], b[pair]
    normal, shear = cd["normal_force"][pair], cd["shear_force"][pair]
    sliding = cd["sliding"][pair]
    radius = pd["radius"]
    line = b - a
    n = line / np.linalg.norm(line, axis=1)[:, None]
    tangent = np.stack([-n[:, 1], n[:, 0]], axis=1)
    force_b = normal[:, None] * n - shear[:, None] * tangent  # on side b (shear acts along t on a)
    branch = reference[ib] - reference[ia]
    point = a + (radius[ia] / (radius[ia] + radius[ib]))[:, None] * line
    edges = np.linspace(-half_width, half_width, columns + 1)
    rows = []
    for k in range(sections):
        y0, y1 = k * band, (k + 1) * band
        in_band = (point[:, 1] >= y0) & (point[:, 1] < y1)
        cells = []
        for c in range(columns):
            m = in_band & (point[:, 0] >= edges[c]) & (point[:, 0] < edges[c + 1])
            area = band * (edges[c + 1] - edges[c])
            s = np.einsum("ki,kj->ij", branch[m], force_b[m]) / area
            sxx, syy, sxy = s[0, 0], s[1, 1], 0.5 * (s[0, 1] + s[1, 0])
            mean = 0.5 * (sxx + syy)
            radius_mohr = float(np.hypot(0.5 * (sxx - syy), sxy))
            cells.append({
                "sxx": float(sxx), "syy": float(syy), "sxy": float(sxy),
                "K": float(sxx / syy) if syy > 0 else None,
                "mobilised": radius_mohr / mean if mean > 0 else None,
                "major_angle_deg": float(0.5 * np.degrees(np.arctan2(2 * sxy, syy - sxx))),
                "sliding_share": float(sliding[m].mean()) if m.any() else None,
                "contacts": int(m.sum())})
        area = band * 2 * half_width
        rows.append({"band": k + 1, "mean_syy": float(np.sum(branch[in_band, 1] * force_b[in_band, 1]) / area),
                     "mean_sxx": float(np.sum(branch[in_band, 0] * force_b[in_band, 0]) / area),
                     "cells": cells})
    return rows


def wall_pressure(run, t, sections):
    path = os.path.join(run, "pressure.csv")
    data = np.genfromtxt(path, delimiter=",", names=True)
    i = int(np.argmin(np.abs(data["time"] - t)))
    return [0.5 * (data[f"left_{k}"][i] + data[f"right_{k}"][i]) for k in range(1, sections + 1)]


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", nargs="+")
    ap.add_argument("--window", help="T0,T1: the flow's mechanism table over this window (s)")
    ap.add_argument("--times", default="-0.01,1,3", help="s after the opening (nearest snapshots)")
    ap.add_argument("--columns", type=int, default=5)
    ap.add_argument("--band", type=float, help="cell height, m (default: the section length)")
    ap.add_argument("--json", help="write every number here")
    a = ap.parse_args()
    if a.window:
        mechanism_table(a.run, [float(x) for x in a.window.split(",")], a.columns, a.band)
        return
    if len(a.run) != 1:
        sys.exit("silo_stress.py: one RUN_DIR unless --window")
    run = a.run[0]
    summary, band, half_width, sections = silo_of(run, a.band)
    open_time = summary["discharge_start_time"]
    sets = snapshots(run)
    times = sorted(sets)
    out = []
    for want in (float(x) for x in a.times.split(",")):
        t = min(times, key=lambda x: abs(x - open_time - want))
        rows = cell_stress(run, t, sets[t], half_width, band, a.columns, sections)
        pressure = wall_pressure(run, t, sections)
        out.append({"time_after_opening": t - open_time, "bands": rows, "wall_pressure": pressure})
        print(f"{summary.get('case')}: t = {t - open_time:.2f} s after the opening; per cell K / "
              f"mobilised friction / major stress angle from vertical (deg) / sliding share")
        for row, p in zip(rows, pressure):
            if row["mean_syy"] <= 0:
                continue
            cells = " | ".join(
                f"{c['K']:4.2f} {c['mobilised']:4.2f} {c['major_angle_deg']:4.0f} {c['sliding_share']:4.2f}"
                if c["K"] is not None and c["mobilised"] is not None else "   -" for c in row["cells"])
            print(f"  band {row['band']:2d}  mean syy {row['mean_syy']:6.0f} Pa, K {row['mean_sxx'] / row['mean_syy']:4.2f}, "
                  f"wall p {p:6.0f} Pa | {cells}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)


def silo_of(run, band=None):
    with open(os.path.join(run, "summary.json")) as f:
        summary = json.load(f)
    points = summary["monitor_points"]
    sections = len(points)
    band = band or (points["2"]["height"] - points["1"]["height"] if "2" in points else 0.1)
    jan = summary.get("static_pressure", {}).get("janssen") or {}
    half_width = jan.get("half_width")
    if half_width is None:
        sys.exit(f"silo_stress.py: {run}/summary.json has no static_pressure.janssen.half_width")
    return summary, band, half_width, sections


def mechanism_table(runs, window, columns, band_arg, bands=(1, 2, 3, 5, 7)):
    """The static state against the flow's window mean, per band, over the runs."""
    acc = {k: {"static": [], "flow": []} for k in bands}
    walls = {"static": [], "flow": []}
    for run in runs:
        summary, band, half_width, sections = silo_of(run, band_arg)
        open_time = summary["discharge_start_time"]
        sets = snapshots(run)
        times = sorted(sets)
        before = [t for t in times if t <= open_time]
        flow = [t for t in times if window[0] <= t - open_time <= window[1]]
        if not before or not flow:
            sys.exit(f"silo_stress.py: {run} has no snapshot before the opening or in the window")
        for kind, chosen in (("static", [before[-1]]), ("flow", flow)):
            for t in chosen:
                rows = cell_stress(run, t, sets[t], half_width, band, columns, sections)
                pressure = wall_pressure(run, t, sections)
                for k in bands:
                    r = rows[k - 1]
                    acc[k][kind].append((r["mean_syy"], r["mean_sxx"], pressure[k - 1]))
        load = np.genfromtxt(os.path.join(run, "wall_load.csv"), delimiter=",", names=True)
        rel = load["time"] - open_time
        for kind, m in (("static", (rel <= 0) & (rel > -0.25)),
                        ("flow", (rel >= window[0]) & (rel <= window[1]))):
            walls[kind].append((load["cylinder_share"][m].mean(), load["shear_to_normal"][m].mean(),
                                load["sliding_share"][m].mean()))
    print(f"{len(runs)} run(s); flow = mean over {window[0]:g}-{window[1]:g} s after the opening")
    print("| band | sigma_yy static / flow (Pa) | wall p static / flow (Pa) | K_w = p / sigma_yy "
          "static / flow | bulk K static / flow |")
    print("|---|---|---|---|---|")
    for k in bands:
        s = np.mean(acc[k]["static"], axis=0)
        f = np.mean(acc[k]["flow"], axis=0)
        print(f"| {k} | {s[0]:.0f} / {f[0]:.0f} | {s[2]:.0f} / {f[2]:.0f} | "
              f"{s[2] / s[0]:.2f} / {f[2] / f[0]:.2f} | {s[1] / s[0]:.2f} / {f[1] / f[0]:.2f} |")
    s, f = np.mean(walls["static"], axis=0), np.mean(walls["flow"], axis=0)
    print(f"cylinder walls: share of the weight {s[0]:.3f} / {f[0]:.3f}, tau_w / p_w "
          f"{s[1]:.3f} / {f[1]:.3f}, sliding share {s[2]:.3f} / {f[2]:.3f} (static / flow)")


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""Reads a .vtp file (or a .pvd collection) with VTK and prints what VTK saw, as JSON.

Used by tests/test_vtk.cpp, which compares every value with the World it wrote:

  /usr/bin/python3 tests/read_vtp.py FILE.vtp   ->  {"kind": "vtp", "errors": [...], "points": N,
                                                     "cells": M, "point_coords": [[x,y,z],..],
                                                     "cells_points": [[ids],..], "point_data":
                                                     {name: {"type", "components", "values"}},
                                                     "cell_data": {...}, "field_data": {...},
                                                     "active_scalars", "active_vectors", ...}
  /usr/bin/python3 tests/read_vtp.py FILE.pvd   ->  {"kind": "pvd", "errors": [...],
                                                     "datasets": [{"timestep", "part", "file",
                                                     "exists", "data": <vtp result>}]}

VTK's GetErrorCode() stays 0 on a truncated file, so errors are caught with an ErrorEvent
observer (and warnings with a WarningEvent one). VTK stops parsing at the raw appended data and
does not look at what follows it, so a file cut inside its closing tags reads back complete; the
script therefore also checks the layout itself (check_structure): every appended block
[UInt64 nbytes][data] lies inside the data section, the blocks tile it exactly, and the file ends
with </AppendedData></VTKFile>. Problems found there are listed in "errors" too. Exit codes: 0 read (look at "errors"), 2 usage,
3 VTK cannot be imported (install python3-vtk9).
"""
import json
import os
import re
import struct
import sys
import xml.etree.ElementTree as ET

try:
    from vtkmodules.vtkCommonCore import vtkCommand
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
except ImportError as exc:  # the test turns this into a clear failure
    print(json.dumps({"kind": "import_error",
                      "message": f"cannot import vtkmodules ({exc}); install python3-vtk9"}))
    sys.exit(3)


def array_json(array):
    n = array.GetNumberOfTuples()
    c = array.GetNumberOfComponents()
    values = [array.GetComponent(i, k) for i in range(n) for k in range(c)]
    if array.GetDataType() not in (10, 11):  # not float/double: integers, exactly
        values = [int(v) for v in values]
    return {"type": array.GetDataTypeAsString(), "components": c, "tuples": n,
            "values": values}


def attributes_json(data):
    out = {}
    for i in range(data.GetNumberOfArrays()):
        array = data.GetAbstractArray(i)
        if array is None or not hasattr(array, "GetComponent"):
            out[f"<non-numeric {i}>"] = None
            continue
        out[array.GetName()] = array_json(array)
    return out


def check_structure(path):
    """Independent check of a VTK XML file's framing; returns a list of problems."""
    with open(path, "rb") as f:
        data = f.read()
    problems = []
    marker = data.find(b"<AppendedData")
    if marker < 0:  # ASCII (or inline) file: plain XML, parse it whole
        try:
            ET.fromstring(data)
        except ET.ParseError as exc:
            problems.append(f"structure: not well-formed XML: {exc}")
        return problems
    head = data[:marker].decode("utf-8", "replace")
    if 'encoding="raw"' not in data[marker:marker + 100].decode("utf-8", "replace"):
        problems.append("structure: AppendedData is not encoding=\"raw\"")
        return problems
    if 'header_type="UInt64"' not in head:
        problems.append("structure: header_type is not UInt64")
        return problems
    start = data.find(b"_", marker)
    if start < 0:
        return ["structure: no '_' starting the appended data"]
    start += 1
    offsets = sorted(int(m) for m in re.findall(r'offset="(\d+)"', head))
    end = start
    for off in offsets:
        if start + off != end:
            problems.append(f"structure: block at offset {off} does not follow the previous one "
                            f"(expected offset {end - start})")
        if start + off + 8 > len(data):
            problems.append(f"structure: block at offset {off} lies beyond the end of the file")
            return problems
        nbytes = struct.unpack_from("<Q", data, start + off)[0]
        end = start + off + 8 + nbytes
        if end > len(data):
            problems.append(f"structure: block at offset {off} ({nbytes} bytes) is cut short by "
                            f"{end - len(data)} bytes")
            return problems
    tail = data[end:].split()
    if tail != [b"</AppendedData>", b"</VTKFile>"]:
        problems.append(f"structure: after the data the file ends with {data[end:][:60]!r}, "
                        "not </AppendedData></VTKFile> (truncated or damaged)")
    return problems


def read_vtp(path):
    errors, warnings = [], []

    def on_error(_obj, _event):
        errors.append("ErrorEvent")

    def on_warning(_obj, _event):
        warnings.append("WarningEvent")

    reader = vtkXMLPolyDataReader()
    reader.AddObserver(vtkCommand.ErrorEvent, on_error)
    reader.AddObserver(vtkCommand.WarningEvent, on_warning)
    reader.SetFileName(path)
    if not os.path.exists(path):
        return {"kind": "vtp", "errors": [f"no such file: {path}"], "warnings": []}
    reader.Update()
    errors.extend(check_structure(path))
    poly = reader.GetOutput()
    pts = poly.GetPoints()
    n_points = poly.GetNumberOfPoints()
    coords = [list(pts.GetPoint(i)) for i in range(n_points)] if pts is not None else []
    cells = []
    for c in range(poly.GetNumberOfCells()):
        ids = poly.GetCell(c).GetPointIds()
        cells.append([ids.GetId(k) for k in range(ids.GetNumberOfIds())])
    pd, cd = poly.GetPointData(), poly.GetCellData()
    return {
        "kind": "vtp",
        "errors": errors,
        "warnings": warnings,
        "error_code": reader.GetErrorCode(),
        "points": n_points,
        "cells": poly.GetNumberOfCells(),
        "verts": poly.GetNumberOfVerts(),
        "lines": poly.GetNumberOfLines(),
        "point_coords": coords,
        "cells_points": cells,
        "point_data": attributes_json(pd),
        "cell_data": attributes_json(cd),
        "field_data": attributes_json(poly.GetFieldData()),
        "active_scalars": pd.GetScalars().GetName() if pd.GetScalars() else None,
        "active_vectors": pd.GetVectors().GetName() if pd.GetVectors() else None,
        "active_cell_scalars": cd.GetScalars().GetName() if cd.GetScalars() else None,
    }


def read_pvd(path):
    errors, datasets = [], []
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        return {"kind": "pvd", "errors": [f"cannot parse {path}: {exc}"], "datasets": []}
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        errors.append(f"root is <{root.tag} type={root.get('type')}>, not a VTKFile Collection")
    collection = root.find("Collection")
    if collection is None:
        errors.append("no <Collection>")
        collection = []
    base = os.path.dirname(os.path.abspath(path))
    for ds in collection:
        if ds.tag != "DataSet":
            errors.append(f"unexpected <{ds.tag}> in the collection")
            continue
        file = ds.get("file", "")
        full = os.path.join(base, file)
        entry = {"timestep": float(ds.get("timestep", "nan")), "part": int(ds.get("part", "0")),
                 "group": ds.get("group"), "file": file, "exists": os.path.exists(full)}
        entry["data"] = read_vtp(full) if entry["exists"] else None
        datasets.append(entry)
    return {"kind": "pvd", "errors": errors, "datasets": datasets}


def main():
    if len(sys.argv) != 2:
        print("usage: read_vtp.py FILE.vtp|FILE.pvd", file=sys.stderr)
        return 2
    path = sys.argv[1]
    result = read_pvd(path) if path.endswith(".pvd") else read_vtp(path)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Independent check of Spate's ParaView output with meshio (not Spate code).

Usage: python3 read_vtk.py DIR SERIES
Also checks with VTK's XML reader when the `vtk` package is installed.
DIR holds SERIES.pvd + SERIES_*.vtu, the same frames as CSV (frames.csv + frame_*.csv) and
bottom.vtu + bottom.csv. Every VTU array must equal the CSV column bit for bit.
Prints 'OK <n> frames' on success; exits 1 with a message otherwise; exits 3 when meshio
is not installed.
"""
import csv
import math
import struct
import sys
import xml.etree.ElementTree as ET

try:
    import meshio
except ImportError:
    print("meshio not installed", file=sys.stderr)
    sys.exit(3)


def fail(msg):
    print("FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


def same(a, b):
    return struct.pack("<d", float(a)) == struct.pack("<d", float(b))


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = rows[0]
    cols = {}
    for k, n in enumerate(names):
        vals = [r[k] for r in rows[1:]]
        cols[n] = vals if n == "path" else [float(v) for v in vals]
    return names, cols


def check_vtu(vtu_path, csv_path, z_col):
    names, cols = read_csv(csv_path)
    n = len(cols[names[0]])
    mesh = meshio.read(vtu_path)
    if mesh.points.shape != (n, 3):
        fail(f"{vtu_path}: points shape {mesh.points.shape}, expected ({n}, 3)")
    for i in range(n):
        if not same(mesh.points[i, 0], cols["x"][i]):
            fail(f"{vtu_path}: x[{i}] = {mesh.points[i, 0]!r}, csv {cols['x'][i]!r}")
        y = cols["y"][i] if "y" in cols else 0.0
        if not same(mesh.points[i, 1], y):
            fail(f"{vtu_path}: y[{i}]")
        z = cols[z_col][i] if z_col else 0.0
        if not same(mesh.points[i, 2], z):
            fail(f"{vtu_path}: z[{i}] = {mesh.points[i, 2]!r}, expected {z!r}")
    blocks = [c for c in mesh.cells]
    if len(blocks) != 1 or blocks[0].type != "vertex" or len(blocks[0].data) != n:
        fail(f"{vtu_path}: cells {[(c.type, len(c.data)) for c in blocks]}, expected {n} vertex")
    for i, conn in enumerate(blocks[0].data):
        if list(conn) != [i]:
            fail(f"{vtu_path}: cell {i} connects {list(conn)}")
    pd = mesh.point_data
    if "u" in cols:
        vel = pd.get("velocity")
        if vel is None or vel.shape != (n, 3):
            fail(f"{vtu_path}: velocity missing or wrong shape")
        for i in range(n):
            v = cols["v"][i] if "v" in cols else 0.0
            if not (same(vel[i, 0], cols["u"][i]) and same(vel[i, 1], v) and same(vel[i, 2], 0.0)):
                fail(f"{vtu_path}: velocity[{i}] = {vel[i]}")
    for name in names:
        if name in ("x", "y", "u", "v"):
            continue
        arr = pd.get(name)
        if arr is None:
            fail(f"{vtu_path}: point data {name!r} missing (has {sorted(pd)})")
        if arr.ndim == 2 and arr.shape[1] == 1:
            arr = arr.reshape(-1)
        if arr.ndim != 1 or len(arr) != n:
            fail(f"{vtu_path}: {name} has {len(arr)} values")
        for i in range(n):
            if not same(arr[i], cols[name][i]):
                fail(f"{vtu_path}: {name}[{i}] = {arr[i]!r}, csv {cols[name][i]!r}")
    return n


try:
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
    from vtkmodules.util.numpy_support import vtk_to_numpy
except ImportError:
    vtkXMLUnstructuredGridReader = None


def check_with_vtk(vtu_path, csv_path, z_col):
    """Second, VTK-based reader (the library ParaView is built on)."""
    names, cols = read_csv(csv_path)
    n = len(cols[names[0]])
    r = vtkXMLUnstructuredGridReader()
    r.SetFileName(vtu_path)
    r.Update()
    if r.GetErrorCode() != 0:
        fail(f"{vtu_path}: VTK reader error {r.GetErrorCode()}")
    g = r.GetOutput()
    if g.GetNumberOfPoints() != n or g.GetNumberOfCells() != n:
        fail(f"{vtu_path}: VTK sees {g.GetNumberOfPoints()} points, {g.GetNumberOfCells()} cells; expected {n}")
    for c in range(n):
        if g.GetCellType(c) != 1:
            fail(f"{vtu_path}: VTK cell {c} has type {g.GetCellType(c)}, expected VTK_VERTEX (1)")
    pts = vtk_to_numpy(g.GetPoints().GetData()) if n else []
    pd = g.GetPointData()
    for i in range(n):
        if not same(pts[i][0], cols["x"][i]):
            fail(f"{vtu_path}: VTK x[{i}]")
        z = cols[z_col][i] if z_col else 0.0
        if not same(pts[i][2], z):
            fail(f"{vtu_path}: VTK z[{i}]")
    for name in names:
        if name in ("x", "y", "u", "v"):
            continue
        arr = pd.GetArray(name)
        if arr is None:
            fail(f"{vtu_path}: VTK finds no point array {name!r}")
        a = vtk_to_numpy(arr)
        for i in range(n):
            if not same(a[i], cols[name][i]):
                fail(f"{vtu_path}: VTK {name}[{i}] = {a[i]!r}, csv {cols[name][i]!r}")
    if "u" in cols:
        vel = pd.GetArray("velocity")
        if vel is None or vel.GetNumberOfComponents() != 3:
            fail(f"{vtu_path}: VTK velocity missing or not 3 components")
        if pd.GetVectors() is None or pd.GetVectors().GetName() != "velocity":
            fail(f"{vtu_path}: velocity is not the active vector")
        a = vtk_to_numpy(vel)
        for i in range(n):
            if not same(a[i][0], cols["u"][i]):
                fail(f"{vtu_path}: VTK velocity[{i}]")


def check(vtu_path, csv_path, z_col):
    check_vtu(vtu_path, csv_path, z_col)
    if vtkXMLUnstructuredGridReader is not None:
        check_with_vtk(vtu_path, csv_path, z_col)


def main():
    d, series = sys.argv[1], sys.argv[2]
    z_col = sys.argv[3] if len(sys.argv) > 3 else None
    root = ET.parse(f"{d}/{series}.pvd").getroot()
    if root.get("type") != "Collection":
        fail("pvd type is not Collection")
    sets = root.find("Collection").findall("DataSet")
    _, index = read_csv(f"{d}/frames.csv")
    if len(sets) != len(index["frame"]):
        fail(f"pvd lists {len(sets)} datasets, frames.csv {len(index['frame'])}")
    for k, ds in enumerate(sets):
        if not same(float(ds.get("timestep")), index["time"][k]):
            fail(f"dataset {k}: timestep {ds.get('timestep')} vs {index['time'][k]}")
        check(f"{d}/{ds.get('file')}", f"{d}/frame_{k:06d}.csv", z_col)
    check(f"{d}/bottom.vtu", f"{d}/bottom.csv", None)
    readers = "meshio + vtk" if vtkXMLUnstructuredGridReader is not None else "meshio"
    print(f"OK {len(sets)} frames ({readers})")


main()

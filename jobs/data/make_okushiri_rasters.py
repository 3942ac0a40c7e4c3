#!/usr/bin/env python3
"""Writes the Okushiri (Monai valley) 1:400 bathymetry as terrain rasters, for
jobs/okushiri-2d-raster.json: the same bed as okushiri-bed.txt (see make_okushiri.py), as a
GIS holds it.

Usage (Python 3, standard library only):

    python3 jobs/data/make_okushiri_rasters.py SOURCE_DIR

SOURCE_DIR holds Benchmark_2_Bathymetry.txt (393 x 244 nodes on a 0.014 m grid, z = still-water
depth, positive down). Writes, next to this script:

- okushiri-bed.asc: ESRI ASCII grid, one cell per bathymetry node (the node at the cell's
  centre: xllcenter = yllcenter = 0, cellsize 0.014), rows north (y = 3.402) to south,
  b = 0.13535 - z in the same shortest decimal text as okushiri-bed.txt, so every cell reads
  back to the same double as that file's row.
- okushiri-bed.tif: the same grid as a GeoTIFF (one band, 64-bit IEEE floats, uncompressed,
  one strip per row; ModelPixelScaleTag 0.014, 0.014, 0; ModelTiepointTag pixel (0, 0) at
  (-0.007, 3.409), its north-west corner; GeoKeys: projected model, PixelIsArea, metre), each
  value the double nearest to the exact decimal b.

Bottom particles from either raster sit at the cell centres with area 0.014^2 and
h_b = 1.2 x 0.014 = 0.0168, as in okushiri-bed.txt.
"""
import os
import struct
import sys
from decimal import Decimal

DATUM = Decimal("0.13535")
GRID = Decimal("0.014")
NX, NY = 393, 244
HERE = os.path.dirname(os.path.abspath(__file__))


def plain(d):
    d = d.normalize()
    return "0" if d == 0 else format(d, "f")


def bed_rows(src):
    """b[j][i] (j = 0 south) from the x-major bathymetry file."""
    b = [[None] * NX for _ in range(NY)]
    with open(os.path.join(src, "Benchmark_2_Bathymetry.txt")) as f:
        lines = [l for k, l in enumerate(f) if k > 0 and l.strip()]
    if len(lines) != NX * NY:
        sys.exit(f"bathymetry has {len(lines)} nodes, expected {NX * NY}")
    for k, line in enumerate(lines):
        x, y, z = (Decimal(v) for v in line.split())
        i, j = divmod(k, NY)
        if x != i * GRID or y != j * GRID:
            sys.exit(f"node {k} at ({x}, {y}) is off the 0.014 m grid")
        b[j][i] = DATUM - z
    return b


def write_asc(path, b):
    with open(path, "w") as f:
        f.write(f"ncols {NX}\nnrows {NY}\nxllcenter 0\nyllcenter 0\ncellsize {GRID}\n")
        for j in reversed(range(NY)):  # north row first
            f.write(" ".join(plain(v) for v in b[j]) + "\n")


def write_geotiff(path, b):
    """A minimal little-endian baseline TIFF with the GeoTIFF tags (no compression)."""
    half = float(GRID) / 2
    rows = [struct.pack(f"<{NX}d", *(float(v) for v in b[j])) for j in reversed(range(NY))]
    strip = NX * 8
    scale = struct.pack("<3d", float(GRID), float(GRID), 0.0)
    tie = struct.pack("<6d", 0.0, 0.0, 0.0, -half, float((NY - 1) * GRID) + half, 0.0)
    keys = struct.pack("<16H", 1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3076, 0, 1, 9001)
    # layout: header | data | strip offsets | strip byte counts | scale | tie | keys | IFD
    data_at = 8
    offs_at = data_at + strip * NY
    counts_at = offs_at + 4 * NY
    scale_at = counts_at + 4 * NY
    tie_at = scale_at + len(scale)
    keys_at = tie_at + len(tie)
    ifd_at = keys_at + len(keys)
    entries = [  # (tag, type, count, value or offset); types: 3 SHORT, 4 LONG, 12 DOUBLE
        (256, 4, 1, NX), (257, 4, 1, NY), (258, 3, 1, 64), (259, 3, 1, 1), (262, 3, 1, 1),
        (273, 4, NY, offs_at), (277, 3, 1, 1), (278, 4, 1, 1), (279, 4, NY, counts_at),
        (284, 3, 1, 1), (339, 3, 1, 3),
        (33550, 12, 3, scale_at), (33922, 12, 6, tie_at), (34735, 3, 16, keys_at),
    ]
    with open(path, "wb") as f:
        f.write(b"II" + struct.pack("<HI", 42, ifd_at))
        for r in rows:
            f.write(r)
        f.write(struct.pack(f"<{NY}I", *(data_at + k * strip for k in range(NY))))
        f.write(struct.pack(f"<{NY}I", *([strip] * NY)))
        f.write(scale + tie + keys)
        f.write(struct.pack("<H", len(entries)))
        for tag, typ, count, value in entries:
            if typ == 3 and count == 1:
                f.write(struct.pack("<HHIHH", tag, typ, count, value, 0))
            else:
                f.write(struct.pack("<HHII", tag, typ, count, value))
        f.write(struct.pack("<I", 0))


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    b = bed_rows(sys.argv[1])
    write_asc(os.path.join(HERE, "okushiri-bed.asc"), b)
    write_geotiff(os.path.join(HERE, "okushiri-bed.tif"), b)
    flat = [v for row in b for v in row]
    print(f"okushiri-bed.asc/.tif: {NX} x {NY} cells of {GRID} m, b in [{min(flat)}, {max(flat)}] m")


if __name__ == "__main__":
    main()

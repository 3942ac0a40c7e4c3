#!/usr/bin/env python3
"""Writes the synthetic terrain of jobs/valley-dam-break-2d.json (standard library only):

    python3 jobs/data/make_valley.py

- valley-dem.asc: ESRI ASCII grid, 100 x 50 cells of 2 m from (0, 0): a valley falling 1 %
  to the east with a parabolic cross-section, b = 0.01 (200 - x) + 0.004 (y - 50)^2 (m).
  Cells above 9 m
  (the slopes beyond the valley's rim) are nodata (-9999), as a survey clipped to the valley
  would be.
- valley-reservoir.geojson: the reservoir behind a dam at x = 58 that fails at once (the DEM
  is the valley after the break), a polygon from x = 4 to 58, 14 <= y <= 86; the scene fills
  it to a level of 6 m (points where the valley's slopes rise above 6 m stay dry).

Every value is written in its shortest decimal form.
"""
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
NX, NY, CELL = 100, 50, 2.0


def bed(x, y):
    return 0.01 * (200.0 - x) + 0.004 * (y - 50.0) ** 2


def main():
    rows = []
    for r in range(NY):  # north row first
        y = (NY - r - 0.5) * CELL
        row = []
        for c in range(NX):
            x = (c + 0.5) * CELL
            b = bed(x, y)
            row.append("-9999" if b > 9.0 else repr(round(b, 6)))
        rows.append(" ".join(row))
    with open(os.path.join(HERE, "valley-dem.asc"), "w") as f:
        f.write(f"ncols {NX}\nnrows {NY}\nxllcorner 0\nyllcorner 0\ncellsize {CELL}\nNODATA_value -9999\n")
        f.write("\n".join(rows) + "\n")
    ring = [[4.0, 14.0], [58.0, 14.0], [58.0, 86.0], [4.0, 86.0], [4.0, 14.0]]
    poly = {
        "type": "FeatureCollection",
        "features": [{
            "type": "Feature",
            "properties": {"name": "reservoir", "level_m": 6.0},
            "geometry": {"type": "Polygon", "coordinates": [ring]},
        }],
    }
    with open(os.path.join(HERE, "valley-reservoir.geojson"), "w") as f:
        json.dump(poly, f, indent=1)
        f.write("\n")
    print("valley-dem.asc, valley-reservoir.geojson written")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Writes the inputs of the Okushiri (Monai valley) 1:400 tsunami scene from the public
benchmark files (Third International Workshop on Long-Wave Run-up Models, 2004, Benchmark 2;
NTHMP benchmark problem 7; SWE-SPHysics guide 4.3.2).

Usage (Python 3, standard library only):

    python3 jobs/data/make_okushiri.py SOURCE_DIR

SOURCE_DIR holds Benchmark_2_Bathymetry.txt, Benchmark_2_input.txt and
gauges_ch5_ch7_ch9_m.csv (byte copies of rjleveque/nthmp-benchmark-problems,
BP07-DmitryN-Monai_valley_beach, with the gauges converted to metres). Writes, relative to
this script's folder:

- okushiri-bed.txt: Spate's bed file `x y b n h_b area`, one row per bathymetry node
  (393 x 244 = 95,892 on the 0.014 m grid). The source z is the still-water depth, positive
  downwards; Spate wants an elevation, with the datum at the tank floor at x = 0 (where the
  still water is 0.13535 m deep, the guide's surface): b = 0.13535 - z. Manning n = 0.01,
  the roughness of a smooth laboratory model (Chow 1959: glass 0.010, smooth cement 0.011;
  the guide's own bed file is not public, and the PySPH copy's 0.025 is PySPH's default for
  natural channels; measured on 2026-12-24, 0.025 held the gauge peaks 12-20 % low, see
  docs/benchmarks.md). h_b = 0.0168 (1.2 x 0.014), area = 0.014^2 = 1.96e-4 (the PySPH
  copy's values, SCHEME.md 13.5).
- okushiri-wave.txt: the input wave at x = 0 as the open boundary's time series, in the
  SWE-SPHysics `tsunami_obc` layout: first line the row count (451), then `t depth velocity`
  with depth = 0.13535 + level and velocity 0 (only the depth is imposed at an outflow).
- ../../tests/data/okushiri/gauges_ch5_ch7_ch9_m.csv (a copy) and README.md (provenance).

All arithmetic is exact decimal (module decimal), and every number is written in its shortest
plain form, so each value reads back as the double nearest to the exact b, depth or
coordinate implied by the source digits (0.13535 - b gives back the source z exactly in
decimal).
"""
import os
import shutil
import sys
from decimal import Decimal

DATUM = Decimal("0.13535")  # still-water depth at x = 0 (m)
MANNING = "0.01"
H_B = "0.0168"
AREA = "0.000196"
GRID = Decimal("0.014")
NX, NY = 393, 244

HERE = os.path.dirname(os.path.abspath(__file__))
TESTS = os.path.normpath(os.path.join(HERE, "..", "..", "tests", "data", "okushiri"))

README = """\
# Okushiri (Monai valley) 1:400 tsunami benchmark — measured gauges

`gauges_ch5_ch7_ch9_m.csv`: `t_s, eta_ch5_m, eta_ch7_m, eta_ch9_m`, the measured water level
relative to still water at gauges 5, 7 and 9, at (4.521, 1.196), (4.521, 1.696) and
(4.521, 2.196) m, in metres (converted from the benchmark's cm), 0–199.55 s every 0.05 s, same
time origin as the input wave. Peaks in the first 25 s: 3.69 cm at 18.35 s, 3.89 cm at
17.00 s, 4.54 cm at 16.85 s. Valid until about 22.5 s (the wave reflected from the far end
then reaches the paddle). Used by `tests/okushiri_2d.rs` to judge a run, not to tune one.

Source: the laboratory benchmark behind the SWE-SPHysics guide's test case 4.3.2 (Third
International Workshop on Long-Wave Run-up Models, 2004, Benchmark 2; CRIEPI experiment; also
NTHMP benchmark problem 7), from the public benchmark files as kept in the repository
rjleveque/nthmp-benchmark-problems (folder BP07-DmitryN-Monai_valley_beach, commit 6c11fc3f).
Cite Liu, Yeh & Synolakis (2008), *Advanced numerical models for simulating tsunami waves and
runup*, World Scientific, pp. 223–230.

The scene's bed (`jobs/data/okushiri-bed.txt`) and input wave (`jobs/data/okushiri-wave.txt`)
come from `Benchmark_2_Bathymetry.txt` and `Benchmark_2_input.txt` of the same source, written
by `jobs/data/make_okushiri.py SOURCE_DIR`, which also copies this file and the gauges.
"""


def plain(d):
    """Shortest plain decimal text of a Decimal: 0.26035, 0, 5.488, -0.0123."""
    d = d.normalize()
    if d == 0:
        return "0"
    s = format(d, "f")
    return s


def numbers(path, skip):
    """Rows of numbers (as Decimal) of a whitespace-separated file, after `skip` header lines."""
    rows = []
    with open(path) as f:
        for k, line in enumerate(f):
            if k < skip or not line.strip():
                continue
            rows.append([Decimal(v) for v in line.split()])
    return rows


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    src = sys.argv[1]

    bath = numbers(os.path.join(src, "Benchmark_2_Bathymetry.txt"), 1)
    if len(bath) != NX * NY:
        sys.exit(f"bathymetry has {len(bath)} nodes, expected {NX * NY}")
    for k, (x, y, _) in enumerate(bath):
        i, j = divmod(k, NY)  # x-major: x fixed while y runs
        if x != i * GRID or y != j * GRID:
            sys.exit(f"node {k} at ({x}, {y}) is off the 0.014 m grid")
    with open(os.path.join(HERE, "okushiri-bed.txt"), "w") as f:
        f.write(
            "# Okushiri (Monai) 1:400 bed, Benchmark_2_Bathymetry.txt via make_okushiri.py:\n"
            "# b = 0.13535 - z (datum: tank floor at x = 0), 393 x 244 nodes, 0.014 m grid\n"
            "# x y b manning h_b area\n"
        )
        for x, y, z in bath:
            f.write(f"{plain(x)} {plain(y)} {plain(DATUM - z)} {MANNING} {H_B} {AREA}\n")

    wave = numbers(os.path.join(src, "Benchmark_2_input.txt"), 1)
    if len(wave) != 451:
        sys.exit(f"input wave has {len(wave)} samples, expected 451")
    with open(os.path.join(HERE, "okushiri-wave.txt"), "w") as f:
        f.write(f"{len(wave)}\n")
        f.write("# t depth velocity: 0.13535 + level of Benchmark_2_input.txt (make_okushiri.py)\n")
        for t, level in wave:
            f.write(f"{plain(t)} {plain(DATUM + level)} 0\n")

    os.makedirs(TESTS, exist_ok=True)
    shutil.copyfile(
        os.path.join(src, "gauges_ch5_ch7_ch9_m.csv"),
        os.path.join(TESTS, "gauges_ch5_ch7_ch9_m.csv"),
    )
    with open(os.path.join(TESTS, "README.md"), "w") as f:
        f.write(README)

    b = [DATUM - z for _, _, z in bath]
    d = [DATUM + level for _, level in wave]
    print(f"bed: {len(bath)} nodes, b in [{min(b)}, {max(b)}] m")
    print(f"wave: {len(wave)} rows, t in [{wave[0][0]}, {wave[-1][0]}] s, depth in [{min(d)}, {max(d)}] m")


if __name__ == "__main__":
    main()

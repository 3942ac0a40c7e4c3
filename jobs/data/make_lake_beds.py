#!/usr/bin/env python3
"""Writes the bed files of the lake-at-rest scenes (a bowl with a bump in the middle).

1-D: b(x) = 0.5 ((x - 5)/5)^2 + 0.25 exp(-((x - 5)/0.8)^2) on 0..10 m, spacing 0.05 m.
2-D: b(x, y) = 0.5 (r/5)^2 + 0.5 exp(-(r/1.2)^2), r from (5, 5), on 0..10 m squared, spacing 0.1 m
     (with still water at 0.4 m the top of the bump, 0.5 m, stands dry as an island).
Columns as Spate's bed files expect: 1-D `x b n h_b length`, 2-D `x y b n h_b area`.
Run from this folder: python3 make_lake_beds.py
"""
import math


def bed1(x):
    return 0.5 * ((x - 5.0) / 5.0) ** 2 + 0.25 * math.exp(-(((x - 5.0) / 0.8) ** 2))


def bed2(x, y):
    r2 = (x - 5.0) ** 2 + (y - 5.0) ** 2
    return 0.5 * r2 / 25.0 + 0.5 * math.exp(-r2 / 1.44)


with open("lake-1d-bed.txt", "w") as f:
    f.write("# x b manning h_b length  (bowl with a bump, see make_lake_beds.py)\n")
    n, dx = 200, 0.05
    for i in range(n):
        x = (i + 0.5) * dx
        f.write(f"{x!r} {bed1(x)!r} 0 {1.2 * dx!r} {dx!r}\n")

with open("lake-2d-bed.txt", "w") as f:
    f.write("# x y b manning h_b area  (bowl with a dry island, see make_lake_beds.py)\n")
    n, d = 100, 0.1
    for j in range(n):
        for i in range(n):
            x, y = (i + 0.5) * d, (j + 0.5) * d
            f.write(f"{x!r} {y!r} {bed2(x, y)!r} 0 {1.2 * d!r} {d * d!r}\n")

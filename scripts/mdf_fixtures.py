#!/usr/bin/env python3
"""MDF4 test files written by asammdf, and asammdf's own reading of them, for vestim's tests.

Usage:
  mdf_fixtures.py logger OUT_DIR            multi-group logger-style files (see `logger`)
  mdf_fixtures.py bad OUT_DIR               an MDF 3 file and a file with a text channel
  mdf_fixtures.py dump FILE.mf4 OUT.json    asammdf's reading of every channel of FILE
  mdf_fixtures.py from-csv LOG.csv MAP.toml OUT.mf4 [--compression N]
                                            a vestim CSV log renamed and rescaled into
                                            logger channels as MAP describes
  mdf_fixtures.py bench OUT.mf4             1 h at 100 Hz, 60 float channels (benchmark file)
  mdf_fixtures.py time FILE.mf4             seconds asammdf takes to read every channel

`dump` writes, per channel: its group, name, unit, the converted samples and timestamps as
IEEE-754 bit patterns (hex of the little-endian u64 of each float64, so that vestim can compare
bit for bit), and for value-to-text channels the raw samples. Nothing here is random: the
signals are fixed formulas, so every run writes the same values.
"""

import json
import struct
import sys
import time
import tomllib

import numpy as np
from asammdf import MDF, Signal


def bits(a):
    a = np.asarray(a, dtype=np.float64)
    return a.view("<u8").tolist()


def logger(out_dir):
    """Three channel groups at 100, 50 and 10 Hz with logger names and units; raw integer
    channels with linear and rational conversions, a value-to-text gear, float channels with
    no conversion. Written uncompressed, deflate-compressed and transposed-deflate-compressed."""
    t100 = np.arange(0, 4.0, 0.01)
    t50 = np.arange(0, 4.0, 0.02)
    t10 = np.arange(0, 4.0, 0.1)
    speed_kmh = 72.0 + 10.0 * np.sin(0.5 * t100)
    yaw_degs = 8.0 * np.sin(1.3 * t100)
    lat_g = 0.4 * np.sin(1.3 * t100 + 0.2)
    steer_deg = 30.0 * np.sin(1.3 * t50)
    wheel_rpm = 600.0 + 40.0 * np.cos(0.7 * t50)
    # Raw counts with a linear conversion: phys = 0.01 * raw - 2 (g), as a CAN signal would be.
    lon_raw = np.round((0.1 * np.cos(0.9 * t100) + 2.0) / 0.01).astype(np.int16)
    # A rational conversion: phys = (P1 x^2 + P2 x + P3) / (P4 x^2 + P5 x + P6) = (2x + 1) / 4.
    temp_raw = (np.arange(t10.size) % 17).astype(np.uint16)
    gear = np.array([1, 1, 2, 2, 3, 3, 3, 4, 4, 3] * 4, dtype=np.uint8)

    g100 = [
        Signal(speed_kmh, t100, name="VehSpd", unit="km/h", comment="vehicle speed"),
        Signal(yaw_degs, t100, name="YawRate", unit="deg/s"),
        Signal(lat_g.astype(np.float32), t100, name="AccLat", unit="g"),
        Signal(
            lon_raw,
            t100,
            name="AccLon",
            unit="g",
            conversion={"a": 0.01, "b": -2.0},
        ),
    ]
    g50 = [
        Signal(steer_deg, t50, name="SteerWhlAng", unit="deg"),
        Signal(wheel_rpm, t50, name="WhlSpdFL", unit="rpm"),
    ]
    g10 = [
        Signal(
            temp_raw,
            t10,
            name="TyreTempRaw",
            unit="degC",
            conversion={"P1": 0.0, "P2": 2.0, "P3": 1.0, "P4": 0.0, "P5": 0.0, "P6": 4.0},
        ),
        Signal(
            gear,
            t10,
            name="Gear",
            unit="",
            conversion={
                "val_0": 1, "text_0": b"first",
                "val_1": 2, "text_1": b"second",
                "val_2": 3, "text_2": b"third",
                "val_3": 4, "text_3": b"fourth",
                "default": b"neutral",
            },
        ),
    ]
    for compression, tag in [(0, "plain"), (1, "deflate"), (2, "transposed")]:
        mdf = MDF(version="4.10")
        mdf.append(g100, comment="100 Hz bus")
        mdf.append(g50, comment="50 Hz bus")
        mdf.append(g10, comment="10 Hz bus")
        mdf.save(f"{out_dir}/logger-{tag}.mf4", overwrite=True, compression=compression)


def bad(out_dir):
    t = np.arange(0, 1.0, 0.01)
    mdf = MDF(version="3.30")
    mdf.append([Signal(np.sin(t), t, name="VehSpd", unit="km/h")])
    mdf.save(f"{out_dir}/mdf3.mdf", overwrite=True)
    mdf = MDF(version="4.10")
    labels = np.array([b"dry", b"wet"] * 50)
    mdf.append(
        [
            Signal(50.0 + t, t, name="VehSpd", unit="km/h"),
            Signal(labels, t, name="RoadState", unit="", encoding="utf-8"),
        ]
    )
    mdf.save(f"{out_dir}/text.mf4", overwrite=True)


def dump(path, out):
    mdf = MDF(path)
    channels = []
    for gi, group in enumerate(mdf.groups):
        master = mdf.masters_db.get(gi)
        for ci, ch in enumerate(group.channels):
            if ci == master:
                continue
            sig = mdf.get(group=gi, index=ci)
            entry = {
                "group": gi,
                "name": ch.name,
                "unit": sig.unit,
                "comment": sig.comment,
                "timestamps": bits(sig.timestamps),
            }
            if sig.samples.dtype.kind in "SUO":
                raw = mdf.get(group=gi, index=ci, raw=True)
                entry["text"] = True
                if raw.samples.dtype.kind in "SUO":
                    entry["string"] = True
                else:
                    entry["raw"] = bits(raw.samples.astype(np.float64))
            else:
                entry["text"] = False
                entry["samples"] = bits(sig.samples.astype(np.float64))
            channels.append(entry)
    with open(out, "w") as f:
        json.dump({"version": mdf.version, "channels": channels}, f)


def from_csv(csv_path, map_path, out, compression):
    """Renames and rescales a vestim CSV into logger channels: for each [channels.X] entry of
    the map (logger name X, vestim channel and unit), X = SI value / factor(unit), one group."""
    with open(map_path, "rb") as f:
        cmap = tomllib.load(f)
    factors = {
        "s": 1.0, "m/s": 1.0, "km/h": 1 / 3.6, "rad": 1.0, "deg": np.pi / 180,
        "rad/s": 1.0, "deg/s": np.pi / 180, "m/s^2": 1.0, "g": 9.80665,
        "rpm": 2 * np.pi / 60, "N": 1.0, "kN": 1000.0, "-": 1.0, "%": 0.01,
    }
    with open(csv_path) as f:
        header = f.readline().strip().split(",")
    names = [h.split("[")[0].strip() for h in header]
    data = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
    col = {n: data[:, i] for i, n in enumerate(names)}
    t = col["t"]
    sigs = []
    for logger_name, entry in cmap["channels"].items():
        if entry["vestim"] == "t":
            continue
        unit = entry["unit"]
        sigs.append(
            Signal(col[entry["vestim"]] / factors[unit], t, name=logger_name, unit=unit)
        )
    mdf = MDF(version="4.10")
    mdf.append(sigs)
    mdf.save(out, overwrite=True, compression=compression)


def bench(out):
    n = 360_000
    t = np.arange(n) * 0.01
    sigs = [
        Signal(np.sin(t * (0.01 + 0.001 * k)) * (k + 1), t, name=f"Ch{k:02}", unit="m/s")
        for k in range(60)
    ]
    mdf = MDF(version="4.10")
    mdf.append(sigs)
    mdf.save(out, overwrite=True)


def time_read(path):
    best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        mdf = MDF(path)
        wanted = [
            (None, gi, ci)
            for gi, group in enumerate(mdf.groups)
            for ci in range(len(group.channels))
        ]
        sigs = mdf.select(wanted)
        assert all(s.samples.size > 0 for s in sigs)
        mdf.close()
        best = min(best, time.perf_counter() - start)
    print(f"asammdf {path}: {len(sigs)} channels, best of 5 {best:.3f} s")


def main(argv):
    cmd = argv[1] if len(argv) > 1 else ""
    if cmd == "logger":
        logger(argv[2])
    elif cmd == "bad":
        bad(argv[2])
    elif cmd == "dump":
        dump(argv[2], argv[3])
    elif cmd == "from-csv":
        comp = int(argv[6]) if len(argv) > 6 and argv[5] == "--compression" else 0
        from_csv(argv[2], argv[3], argv[4], comp)
    elif cmd == "bench":
        bench(argv[2])
    elif cmd == "time":
        time_read(argv[2])
    else:
        print(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

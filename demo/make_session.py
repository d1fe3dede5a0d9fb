"""Write demo/session.json: a scripted drawing session over tests/data/coffee.png.

An artist's strokes, recorded as data: per stroke the points (reference pixels), the pen
pressure and the time of each point.  Three passes: hatching on the table, hatching on
the saucer, and stippling on the crema.  Hand jitter (position, angle, length) keeps them
from being copies.  Run it again only to change the session; the demo replays the file.
"""

import json
from pathlib import Path

import numpy as np

rng = np.random.default_rng(2026)


def dash(centre, angle, length, n=8):
    t = np.linspace(-0.5, 0.5, n)
    d = np.array([np.cos(angle), np.sin(angle)])
    bow = rng.normal(0, 0.04 * length) * (t ** 2 - 1 / 12)
    normal = np.array([-d[1], d[0]])
    pts = np.asarray(centre) + t[:, None] * length * d + bow[:, None] * normal
    pts += rng.normal(0, 0.15, pts.shape)
    pressure = np.clip(1.0 - 1.2 * np.abs(t) + rng.normal(0, 0.03, n), 0.2, 1.0)
    return pts, pressure


def hatch(start, angle, count, spacing, length, name):
    perp = np.array([-np.sin(angle), np.cos(angle)])
    out = []
    for k in range(count):
        c = np.asarray(start) + k * spacing * perp + rng.normal(0, 0.5, 2)
        pts, pressure = dash(c, angle + rng.normal(0, np.radians(2.5)),
                             length * rng.uniform(0.9, 1.1))
        out.append((name, pts, pressure))
    return out


def stipple(centre, count, spacing, name):
    out = []
    for k in range(count):
        c = np.asarray(centre) + [(k % 3) * spacing + (k // 3 % 2) * spacing / 2,
                                  (k // 3) * spacing * 0.87] + rng.normal(0, 0.4, 2)
        out.append((name, np.array([c, c + [0.4, 0.3]]), np.array([0.8, 0.7])))
    return out


strokes = (hatch((298, 58), 0.35, 7, 6.0, 11, "table")
           + hatch((70, 150), -0.6, 7, 5.5, 10, "saucer")
           + stipple((150, 70), 6, 7.0, "crema"))
t = 0.0
records = []
for region, pts, pressure in strokes:
    times = np.linspace(0, 0.04 * len(pts), len(pts))
    records.append({"region": region, "start_time": round(t, 3),
                    "points": np.round(pts, 2).tolist(),
                    "pressure": np.round(pressure, 3).tolist(),
                    "delta_time": np.round(times, 3).tolist()})
    t += 0.35 + 0.04 * len(pts)
out = Path(__file__).with_name("session.json")
out.write_text(json.dumps({"reference": "tests/data/coffee.png", "strokes": records},
                          indent=1) + "\n")
print(f"written {out} ({len(records)} strokes)")

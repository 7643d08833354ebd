#!/usr/bin/python3
"""Writes tests/data/reference_contacts.json: contact forces worked out here, independently of
the engine's code, that every contact kernel must reproduce (tests/test_reference_contacts.cpp).

  /usr/bin/python3 tests/make_reference_contacts.py > tests/data/reference_contacts.json

The law (Feng & Yuan 2019, Eq. 3-29; PFC's linear model), written out from the formulas:
  n      unit normal from side a to side b (pebble centres; for a wall, from the pebble's centre
         to its closest point on the segment); t = (-n_y, n_x)
  delta  overlap = r_a + r_b - |x_b - x_a| (wall: r_a - distance); no force if delta <= 0
  c      contact point, the middle of the overlap: x_pa + n (r_a - delta / 2)
  v_c    point velocity of each body at c: v + omega (-(c - X)_y, (c - X)_x), X its centroid
  dv     v_c,a - v_c,b; approach = dv . n; tangential = dv . t
  F_n    kn delta (+ 2 beta_n sqrt(m* kn) approach with a dashpot, then max(0, .))
  F_s    stored shear - ks tangential dt; capped at mu kn delta (sliding), sign kept;
         a shear dashpot (- 2 beta_s sqrt(m* ks) tangential) only while not sliding
  force on a = -F_n n + F_s t, on b the opposite; torque = (c - X) x force on each body
Stiffnesses are contact-level (stiffness_combination "contact"). m* = m_a m_b / (m_a + m_b) for a
pair, the body's mass against a wall. Masses: unit thickness, a disk rho pi r^2; the clumps here
are two overlapping pebbles placed symmetrically, whose union's centroid is their midpoint and
whose area is the two disks less their lens.
"""
import json
import math


def lens_area(r, d):
    """Area of the lens of two circles of radius r whose centres are d apart."""
    if d >= 2 * r:
        return 0.0
    return 2 * r * r * math.acos(d / (2 * r)) - 0.5 * d * math.sqrt(4 * r * r - d * d)


def body(kind, x, y, angle, vx, vy, omega, radius, spacing=0.0):
    """kind disk (one pebble) or bar (two pebbles of `radius` at +-spacing along the body's x)."""
    return {"kind": kind, "x": x, "y": y, "angle": angle, "vx": vx, "vy": vy, "omega": omega,
            "radius": radius, "spacing": spacing}


def pebbles_of(b):
    if b["kind"] == "disk":
        return [(b["x"], b["y"])]
    c, s = math.cos(b["angle"]), math.sin(b["angle"])
    return [(b["x"] + k * b["spacing"] * c, b["y"] + k * b["spacing"] * s) for k in (-1, 1)]


def mass_of(b, density):
    r = b["radius"]
    if b["kind"] == "disk":
        return density * math.pi * r * r
    return density * (2 * math.pi * r * r - lens_area(r, 2 * b["spacing"]))


def point_velocity(b, c):
    rx, ry = c[0] - b["x"], c[1] - b["y"]
    return (b["vx"] - b["omega"] * ry, b["vy"] + b["omega"] * rx), (rx, ry)


def law(p, delta, approach, tangential, stored, meff):
    spring = p["kn"] * delta
    normal = spring
    if p.get("normal_ratio", 0.0) > 0.0:
        normal = max(0.0, spring + 2 * p["normal_ratio"] * math.sqrt(meff * p["kn"]) * approach)
    shear = stored - p["ks"] * tangential * p["dt"]
    limit = p["friction"] * spring
    sliding = abs(shear) > limit
    if sliding:
        shear = math.copysign(limit, shear)
    applied = shear
    if p.get("shear_ratio", 0.0) > 0.0 and not sliding:
        applied -= 2 * p["shear_ratio"] * math.sqrt(meff * p["ks"]) * tangential
    return normal, applied, shear, sliding


def pair_case(name, p, a, b, stored, pebble_a=0, pebble_b=0):
    pa, pb = pebbles_of(a)[pebble_a], pebbles_of(b)[pebble_b]
    dx, dy = pb[0] - pa[0], pb[1] - pa[1]
    d = math.hypot(dx, dy)
    ra, rb = a["radius"], b["radius"]
    delta = ra + rb - d
    out = {"name": name, "params": p, "a": a, "b": b, "stored_shear": stored,
           "pebble_a": pebble_a, "pebble_b": pebble_b}
    if delta <= 0:
        out["expect"] = {"touching": False, "force_a": [0.0, 0.0], "torque_a": 0.0,
                         "force_b": [0.0, 0.0], "torque_b": 0.0, "normal_force": 0.0,
                         "shear": 0.0, "sliding": False}
        return out
    n = (dx / d, dy / d)
    t = (-n[1], n[0])
    c = (pa[0] + n[0] * (ra - 0.5 * delta), pa[1] + n[1] * (ra - 0.5 * delta))
    va, la = point_velocity(a, c)
    vb, lb = point_velocity(b, c)
    dv = (va[0] - vb[0], va[1] - vb[1])
    approach = dv[0] * n[0] + dv[1] * n[1]
    tangential = dv[0] * t[0] + dv[1] * t[1]
    ma, mb = mass_of(a, p["density"]), mass_of(b, p["density"])
    normal, applied, shear, sliding = law(p, delta, approach, tangential, stored,
                                          ma * mb / (ma + mb))
    fa = (-normal * n[0] + applied * t[0], -normal * n[1] + applied * t[1])
    out["expect"] = {"touching": True, "force_a": list(fa),
                     "torque_a": la[0] * fa[1] - la[1] * fa[0],
                     "force_b": [-fa[0], -fa[1]], "torque_b": -(lb[0] * fa[1] - lb[1] * fa[0]),
                     "normal_force": normal, "shear": shear, "sliding": sliding}
    return out


def wall_case(name, p, a, wall, stored):
    (x0, y0), (x1, y1) = wall
    px, py = pebbles_of(a)[0]
    ex, ey = x1 - x0, y1 - y0
    s = max(0.0, min(1.0, ((px - x0) * ex + (py - y0) * ey) / (ex * ex + ey * ey)))
    qx, qy = x0 + s * ex, y0 + s * ey
    d = math.hypot(qx - px, qy - py)
    delta = a["radius"] - d
    n = ((qx - px) / d, (qy - py) / d)
    t = (-n[1], n[0])
    c = (px + n[0] * (a["radius"] - 0.5 * delta), py + n[1] * (a["radius"] - 0.5 * delta))
    va, la = point_velocity(a, c)
    approach = va[0] * n[0] + va[1] * n[1]
    tangential = va[0] * t[0] + va[1] * t[1]
    normal, applied, shear, sliding = law(p, delta, approach, tangential, stored,
                                          mass_of(a, p["density"]))
    fa = (-normal * n[0] + applied * t[0], -normal * n[1] + applied * t[1])
    return {"name": name, "params": p, "a": a, "wall": [list(wall[0]), list(wall[1])],
            "stored_shear": stored,
            "expect": {"touching": True, "force_a": list(fa),
                       "torque_a": la[0] * fa[1] - la[1] * fa[0], "normal_force": normal,
                       "shear": shear, "sliding": sliding}}


def main():
    base = {"density": 1000.0, "kn": 1e5, "ks": 5e4, "friction": 0.5, "dt": 1e-5}
    paper = {"density": 1000.0, "kn": 1.6e5, "ks": 8e4, "friction": 0.43, "dt": 1.3e-4}
    viscous = dict(base, normal_ratio=0.2, shear_ratio=0.1)
    n = (0.6, 0.8)
    pairs = [
        pair_case("disks of unequal radii, sticking", base,
                  body("disk", 0.0, 0.0, 0.0, 1.0, 0.5, 2.0, 0.01),
                  body("disk", 0.0145 * n[0], 0.0145 * n[1], 0.0, -1.0, 1.0, 8.0, 0.005), 0.0),
        pair_case("disks of unequal radii, sliding from a stored shear", base,
                  body("disk", 0.0, 0.0, 0.0, 1.0, 0.5, 2.0, 0.01),
                  body("disk", 0.0145 * n[0], 0.0145 * n[1], 0.0, -1.0, 1.0, 8.0, 0.005), 24.9),
        pair_case("paper disks, stored shear against the motion", paper,
                  body("disk", 0.1, 0.2, 0.0, 0.03, -0.02, -4.0, 0.0025),
                  body("disk", 0.1 + 0.00496 * math.cos(2.2), 0.2 + 0.00496 * math.sin(2.2), 0.0,
                       -0.01, 0.04, 3.0, 0.0025), -1.7),
        pair_case("paper disks, sliding the other way", paper,
                  body("disk", -0.05, 0.3, 0.0, 0.2, 0.1, 40.0, 0.0025),
                  body("disk", -0.05 + 0.0049 * math.cos(-0.4), 0.3 + 0.0049 * math.sin(-0.4),
                       0.0, -0.3, 0.2, -30.0, 0.00275), -23.95),
        pair_case("bar's off-centre pebble against a disk, bar turned", base,
                  body("bar", 0.0, 0.0, 0.7, 1.0, 0.5, 2.0, 0.01, 0.0075),
                  body("disk", 0.0075 * math.cos(0.7) + 0.0145 * n[0],
                       0.0075 * math.sin(0.7) + 0.0145 * n[1], 0.0, -1.0, 1.0, 8.0, 0.005),
                  0.3, pebble_a=1),
        pair_case("two bars, end pebbles touching", base,
                  body("bar", 0.0, 0.0, 0.3, 0.2, -0.1, 5.0, 0.004, 0.003),
                  body("bar", 0.003 * math.cos(0.3) + 0.0079 * math.cos(1.1) + 0.003 * math.cos(2.0),
                       0.003 * math.sin(0.3) + 0.0079 * math.sin(1.1) + 0.003 * math.sin(2.0),
                       2.0, -0.2, 0.3, -7.0, 0.004, 0.003), -0.8, pebble_a=1, pebble_b=0),
        pair_case("disks with dashpots, sticking", viscous,
                  body("disk", 0.0, 0.0, 0.0, 0.3, 0.0, 1.0, 0.01),
                  body("disk", 0.0198, 0.0, 0.0, -0.3, 0.05, -2.0, 0.01), 0.0),
        pair_case("disks with dashpots, sliding", viscous,
                  body("disk", 0.0, 0.0, 0.0, 0.3, 2.0, 1.0, 0.01),
                  body("disk", 0.0198, 0.0, 0.0, -0.3, -2.0, -2.0, 0.01), 24.9),
        pair_case("disks with dashpots separating fast: no tension", viscous,
                  body("disk", 0.0, 0.0, 0.0, -3.0, 0.0, 0.0, 0.01),
                  body("disk", 0.0199, 0.0, 0.0, 3.0, 0.0, 0.0, 0.01), 0.0),
        pair_case("disks apart: no force, the history cleared", base,
                  body("disk", 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.01),
                  body("disk", 0.0202, 0.0, 0.0, -1.0, 0.0, 0.0, 0.01), 3.0),
    ]
    walls = [
        wall_case("disk on a floor, sticking", base,
                  body("disk", 0.0, 0.0099, 0.0, 0.05, -0.2, 3.0, 0.01),
                  ((-0.1, 0.0), (0.1, 0.0)), 0.0),
        wall_case("paper disk on a wall, rolling down it", paper,
                  body("disk", -0.25 + 0.00248, 0.3, 0.0, 0.0, -0.05, -20.0, 0.0025),
                  ((-0.25, 0.0), (-0.25, 1.0)), 0.4),
        wall_case("disk sliding down a 30 deg hopper wall", base,
                  body("disk", 0.0, 0.0, 0.0, 0.8, -0.5, 0.0, 0.01),
                  ((-0.1, -0.0098 / math.cos(math.radians(30)) + 0.1 * math.tan(math.radians(30))),
                   (0.1, -0.0098 / math.cos(math.radians(30)) - 0.1 * math.tan(math.radians(30)))),
                  -9.9),
    ]
    print(json.dumps({"about": "contact forces of tests/make_reference_contacts.py (the law in its "
                               "docstring); SI units per metre of thickness",
                      "pairs": pairs, "walls": walls}, indent=1))


if __name__ == "__main__":
    main()

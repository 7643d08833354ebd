#!/usr/bin/python3
"""The fill study: how the fill protocol sets the static pack and what the discharge then does.

For each paper case (cases/paper_ball.json, cases/paper_clump.json) the study runs protocol
variants, each with several fill seeds, and tabulates what the static state and the discharge
give beside the paper's and the experiment's figures:

  storage height, porosity 2D / 3D (Eq. 36, D_r = 0), coordination, the cylinder walls' share of
  the pack's weight and the mobilised wall friction at the opening, static pressures at monitor
  points 1/3/5/7, Janssen's K fitted with the nominal and with the mobilised wall friction, the
  peak pressures at 1/3/5/7 (running means over 10, 50 and 100 ms), Eq. 34 against the test and
  against the paper's simulation (Table 3), the discharge time and the contacts 2.4 s after the
  opening.

A variant is a set of overrides of the base case (key paths as in cases/README.md). Every
(variant, seed) run is one `grainflow run` into WORK/<variant>_s<seed>; a finished run (its
summary.json marked complete) is reused, so the study can be stopped and continued.

  bench/fill_study.py --model ball  --variants literal,friction,spread,friction_spread \\
      --seeds 1,2,3 --work /tmp/fill_study --table /tmp/fill_study/ball.md
  bench/fill_study.py --model clump --variants literal --seeds 1,2,3 --work /tmp/fill_study
  bench/fill_study.py --collect --work /tmp/fill_study --table T.md --plot P.png

--collect reads whatever runs are in WORK without running anything. --plot draws the static
profiles (mean over seeds) of the variants beside Janssen's curve. Runs use --threads (default 2),
--quiet --no-pictures, and the case's snapshot interval unless --no-vtk (then 0: no VTK files).
"""
import argparse
import copy
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

# The base cases hold the paper's literal protocol and its outlet; every variant sets the whole
# protocol (the fill's friction and the size spread), so a variant does not depend on what the
# base case ships.
BASE = {"ball": "cases/paper_ball_literal.json", "clump": "cases/paper_clump_literal.json",
        "small_ball": "cases/small_ball.json", "small_clump": "cases/small_clump.json"}
FRICTION = {"ball": 0.43, "clump": 0.3}  # Table 1's inter-particle friction


def protocol(model, friction_on, spread, **extra):
    out = {"stages.fill.friction": FRICTION[model] if friction_on else 0.0,
           "generation[*].size_spread": 0.1 if spread else 0.0}
    out.update(extra)
    return out


VARIANTS = {
    "literal": {
        "doc": "the paper's protocol: inter-particle friction 0 during the fill, one size",
        "ball": protocol("ball", False, False), "clump": protocol("clump", False, False)},
    "friction": {
        "doc": "the case's (Table 1) inter-particle friction kept on during the fill, one size",
        "ball": protocol("ball", True, False), "clump": protocol("clump", True, False)},
    "spread": {
        "doc": "the experiment's size range: sizes uniform in +-10 % (5 mm disks: 4.5-5.5 mm; "
               "the grain's scale likewise), friction 0 during the fill",
        "ball": protocol("ball", False, True), "clump": protocol("clump", False, True)},
    "friction_spread": {
        "doc": "friction on during the fill and the +-10 % size range (the shipped protocol)",
        "ball": protocol("ball", True, True), "clump": protocol("clump", True, True)},
    "friction_spread_slow": {
        "doc": "as friction_spread, poured at about a third of the rate (stages.fill.insertion_rate)",
        "ball": protocol("ball", True, True, **{"stages.fill.insertion_rate": "800 1/s"}),
        "clump": protocol("clump", True, True, **{"stages.fill.insertion_rate": "500 1/s"})},
    "friction_spread_fast": {
        "doc": "as friction_spread, poured from an inlet band twice as wide and tall",
        "ball": protocol("ball", True, True, **{"stages.fill.inlet_width": "200 mm",
                                                "stages.fill.inlet_height": "200 mm"}),
        "clump": protocol("clump", True, True, **{"stages.fill.inlet_width": "400 mm",
                                                  "stages.fill.inlet_height": "400 mm"})},
}

POINTS = (1, 3, 5, 7)
WINDOWS = (0.01, 0.05, 0.1)  # s, running-mean widths for the peaks


def set_path(case, path, value):
    parts = path.split(".")
    node = case
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    last = parts[-1]
    if last.endswith("[*]"):
        raise ValueError(path)
    node[last] = value


def apply_overrides(case, overrides):
    for path, value in overrides.items():
        if path.startswith("generation[*]."):
            key = path.split(".", 1)[1]
            dust = {t for t, d in case["templates"].items() if d.get("label") == "dust"}
            for entry in case["generation"]:
                if entry["template"] not in dust:
                    entry[key] = value
        else:
            set_path(case, path, value)


def overrides_of(variant, model):
    """A small model takes its paper model's overrides, but for the inlet's size."""
    table = VARIANTS[variant]
    if model in table:
        return table[model]
    base = dict(table[model.split("_", 1)[1]])
    if any(k.startswith("stages.fill.inlet_") for k in base):
        raise SystemExit(f"variant {variant} resizes the paper case's inlet: not for {model}")
    return base


def variant_case(model, variant, seed, no_vtk, outlet, discharge_time=None):
    with open(os.path.join(ROOT, BASE[model])) as f:
        case = json.load(f)
    case = copy.deepcopy(case)
    apply_overrides(case, overrides_of(variant, model))
    case["stages"]["fill"]["seed"] = seed
    if outlet:
        case["silo"]["outlet_width"] = outlet
    if no_vtk:
        case["output"]["snapshot_interval"] = "0 s"
    if discharge_time:
        case["stages"]["discharge"]["max_time"] = discharge_time
    case["name"] = f"{model}_{variant}_s{seed}"
    return case


def run_one(exe, work, model, variant, seed, threads, no_vtk, outlet, tag, discharge_time=None):
    name = f"{model}_{variant}{tag}_s{seed}"
    out = os.path.join(work, name)
    summary = os.path.join(out, "summary.json")
    if os.path.exists(summary):
        with open(summary) as f:
            if json.load(f).get("complete"):
                return out
    os.makedirs(work, exist_ok=True)
    case_path = os.path.join(work, name + ".json")
    with open(case_path, "w") as f:
        json.dump(variant_case(model, variant, seed, no_vtk, outlet, discharge_time), f, indent=1)
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
    start = time.time()
    with open(os.path.join(work, name + ".log"), "w") as log:
        code = subprocess.call([exe, "run", case_path, "--out", out, "--threads", str(threads),
                                "--quiet", "--no-pictures"], stdout=log, stderr=subprocess.STDOUT,
                               env=env)
    print(f"{name}: exit {code} after {time.time() - start:.0f} s", flush=True)
    return out


def read_pressure(path):
    with open(path) as f:
        head = f.readline().strip().split(",")
        rows = [[float(x) for x in line.split(",")] for line in f if line.strip()]
    return head, rows


def running_peak(times, values, open_time, width):
    """Largest running mean of `values` over `width` seconds, after the opening."""
    best, acc, begin = 0.0, 0.0, 0
    sel = [(t, v) for t, v in zip(times, values) if t > open_time]
    if not sel:
        return 0.0
    dt = sel[1][0] - sel[0][0] if len(sel) > 1 else width
    n = max(1, int(round(width / dt)))
    for k, (_, v) in enumerate(sel):
        acc += v
        if k - begin + 1 > n:
            acc -= sel[begin][1]
            begin += 1
        if k - begin + 1 == n:
            best = max(best, acc / n)
    return best


def janssen(depth, unit_weight, half_width, mu, k):
    return unit_weight * half_width / mu * (1 - math.exp(-mu * k * depth / half_width)) if depth > 0 else 0.0


def fit_k(depths, pressures, unit_weight, half_width, mu):
    """Janssen's K by least squares over the sections below the surface, as the engine fits it
    (engine/measure.cpp, fit_janssen_ratio: golden-section search over 0.05-3)."""
    def misfit(k):
        return sum((janssen(d, unit_weight, half_width, mu, k) - p) ** 2 for d, p in zip(depths, pressures))
    lo, hi, g = 0.05, 3.0, (math.sqrt(5) - 1) / 2
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = misfit(a), misfit(b)
    for _ in range(100):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = misfit(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = misfit(b)
    return 0.5 * (lo + hi)


def snapshot_surface(out, time, half_width, bins=20):
    """The storage height from the VTK snapshot at the static state, by the engine's rule (the
    mean over 20 columns of the highest top of a body touching something), or None without the
    snapshot. Runs written by an engine that also counted bodies in flight (dust bouncing on the
    clump pack's surface) are measured so alike with today's."""
    series = os.path.join(out, "vtk", "series.pvd")
    if not os.path.exists(series):
        return None
    if HERE not in sys.path:
        sys.path.insert(0, HERE)
    import numpy as np
    import silo_stress
    sets = silo_stress.snapshots(out)
    near = min(sets, key=lambda t: abs(t - time))
    if abs(near - time) > 1e-6:
        return None
    points, data, _ = silo_stress.read_vtp(os.path.join(out, "vtk", sets[near][0]))
    body = data["body_id"].astype(np.int64)
    touching = np.zeros(body.max() + 1, bool)
    np.logical_or.at(touching, body, data["contact_count"] > 0)
    x, top = points[:, 0], points[:, 1] + data["radius"]
    keep = touching[body] & (x >= -half_width) & (x < half_width)
    column = np.minimum(((x[keep] + half_width) / (2 * half_width / bins)).astype(int), bins - 1)
    tops = np.full(bins, -np.inf)
    np.maximum.at(tops, column, top[keep])
    tops = tops[np.isfinite(tops)]
    return float(tops.mean()) if len(tops) else None


def metrics(out):
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    head, rows = read_pressure(os.path.join(out, "pressure.csv"))
    times = [r[0] for r in rows]
    col = {name: i for i, name in enumerate(head)}
    open_time = s["discharge_start_time"]
    st = s["static"]
    wl = st.get("wall_load", {})
    sp = s["static_pressure"]
    m = {
        "storage_height": st["storage_height"],
        "porosity_2d": st["porosity_2d"],
        "porosity_3d": st["porosity_3d"],
        "coordination": st["coordination"],
        "wall_share": wl.get("cylinder_share", float("nan")),
        "mobilised_friction": wl.get("mobilised_friction", float("nan")),
        "shear_to_normal": wl.get("shear_to_normal", float("nan")),
        "K": (sp.get("janssen") or {}).get("K", float("nan")),
        "K_mobilised": (sp.get("janssen_mobilised") or {}).get("K", float("nan")),
        "p_infinity": (sp.get("janssen") or {}).get("p_infinity", float("nan")),
        "discharge_time": s["discharge"]["discharge_time"]
        if not s["discharge"].get("end_reason", "").startswith("stages.discharge.max_time")
        else float("nan"),
        "contacts_2_4s": s["force_chain"]["contacts"],
        "wall_clock": s["wall_clock_seconds"],
        "complete": s.get("complete", False),
    }
    # The storage height from the static snapshot, and K refitted to it where it moved.
    height = snapshot_surface(out, st["time"], (sp.get("janssen") or {}).get("half_width", 0.25))
    if height is not None and abs(height - m["storage_height"]) > 1e-9:
        m["storage_height"] = height
        centres, pressures = sp["section_centre_height"], sp["pressure"]
        below = [(height - h, p) for h, p in zip(centres, pressures) if h <= height]
        for key, fit in (("K", sp.get("janssen")), ("K_mobilised", sp.get("janssen_mobilised"))):
            if fit:
                m[key] = fit_k([d for d, _ in below], [p for _, p in below], fit["unit_weight"],
                               fit["half_width"], fit["wall_friction"])
    static = {k: s["monitor_points"][str(k)]["static"] for k in POINTS}
    m["static"] = static
    m["max_static_over_p_inf"] = max(
        s["monitor_points"][str(k)]["static"] for k in range(1, 11)) / m["p_infinity"]
    for w in WINDOWS:
        peaks = {}
        for k in POINTS:
            mean = [(r[col[f"left_{k}"]] + r[col[f"right_{k}"]]) / 2 for r in rows]
            peaks[k] = running_peak(times, mean, open_time, w)
        m[f"peak_{int(round(w * 1000))}ms"] = peaks
    # The test silo is a cylinder (radius R), the model a slot (half-width R): Janssen's hydraulic
    # radius is R / 2 against R. Per monitor point, the cylinder's static pressure over the slot's
    # with the same unit weight, K (fitted with the nominal mu_w) and storage height; applied to the
    # peaks it is an estimate that assumes the overpressure factor does not depend on the geometry.
    fit = sp.get("janssen") or {}
    m["cylinder_ratio"] = {}
    if fit:
        r, mu, k_fit = fit["half_width"], fit["wall_friction"], m["K"]
        for k in POINTS:
            depth = m["storage_height"] - sp["section_centre_height"][k - 1]
            m["cylinder_ratio"][k] = (janssen(depth, 1.0, r / 2, mu, k_fit) /
                                      janssen(depth, 1.0, r, mu, k_fit))
    paper = s.get("paper", {}).get("values") or {}
    test = paper.get("peak_pressure_test")
    if test and m["cylinder_ratio"]:
        peaks = m["peak_10ms"]
        m["eq34_test_cylinder_10ms"] = sum(
            abs(peaks[k] * m["cylinder_ratio"][k] - test[str(k)]) / test[str(k)] for k in POINTS) / len(POINTS)
    for key, ref in (("test", paper.get("peak_pressure_test")),
                     ("paper", paper.get("peak_pressure"))):
        if not ref:
            continue
        for w in WINDOWS:
            peaks = m[f"peak_{int(round(w * 1000))}ms"]
            errors = [abs(peaks[k] - ref[str(k)]) / ref[str(k)] for k in POINTS]
            m[f"eq34_{key}_{int(round(w * 1000))}ms"] = sum(errors) / len(errors)
    return m


def mean_sd(values):
    values = [v for v in values if v == v]
    if not values:
        return float("nan"), float("nan")
    mean = sum(values) / len(values)
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1)) if len(values) > 1 else 0.0
    return mean, sd


def fmt(values, digits):
    mean, sd = mean_sd(values)
    if mean != mean:
        return "-"
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {sd:.{digits}f}"


def collect(work):
    groups = {}
    for name in sorted(os.listdir(work)):
        path = os.path.join(work, name)
        if not os.path.isdir(path) or not os.path.exists(os.path.join(path, "summary.json")):
            continue
        try:
            m = metrics(path)
        except (KeyError, ValueError, ZeroDivisionError) as e:
            print(f"{name}: skipped ({e})", file=sys.stderr)
            continue
        if not m["complete"]:
            continue
        group = name.rsplit("_s", 1)[0]
        groups.setdefault(group, []).append((name, m))
    return groups


def table(groups, window_ms=10):
    lines = []
    head = ("| variant | runs | storage height m | porosity 2D | porosity 3D | coordination | "
            "wall share | mobilised friction | K (mu_w) | K (mobilised) | max static / p_inf | "
            "static 1 / 3 / 5 / 7 Pa | peak 1 / 3 / 5 / 7 Pa | Eq. 34 vs test | "
            "Eq. 34 vs paper | Eq. 34 vs test, peaks x cylinder / slot (estimate) | "
            "discharge time s | contacts 2.4 s |")
    lines.append(head)
    lines.append("|" + "---|" * (head.count("|") - 1))
    for group, runs in groups.items():
        ms = [m for _, m in runs]
        g = lambda key: [m[key] for m in ms]
        static = " / ".join(f"{mean_sd([m['static'][k] for m in ms])[0]:.0f}" for k in POINTS)
        peaks = " / ".join(
            f"{mean_sd([m[f'peak_{window_ms}ms'][k] for m in ms])[0]:.0f}" for k in POINTS)
        lines.append(
            f"| {group} | {len(ms)} | {fmt(g('storage_height'), 3)} | {fmt(g('porosity_2d'), 3)} | "
            f"{fmt(g('porosity_3d'), 3)} | {fmt(g('coordination'), 2)} | {fmt(g('wall_share'), 3)} | "
            f"{fmt(g('mobilised_friction'), 3)} | {fmt(g('K'), 2)} | {fmt(g('K_mobilised'), 2)} | "
            f"{fmt(g('max_static_over_p_inf'), 2)} | "
            f"{static} | {peaks} | {fmt([m.get(f'eq34_test_{window_ms}ms', float('nan')) for m in ms], 2)} | "
            f"{fmt([m.get(f'eq34_paper_{window_ms}ms', float('nan')) for m in ms], 2)} | "
            f"{fmt([m.get('eq34_test_cylinder_10ms', float('nan')) for m in ms], 2)} | "
            f"{fmt(g('discharge_time'), 2)} | {fmt(g('contacts_2_4s'), 0)} |")
    return "\n".join(lines)


def window_table(groups):
    lines = ["| variant | window | peak 1 / 3 / 5 / 7 Pa | Eq. 34 vs test | Eq. 34 vs paper |",
             "|---|---|---|---|---|"]
    for group, runs in groups.items():
        ms = [m for _, m in runs]
        for w in WINDOWS:
            key = int(round(w * 1000))
            peaks = " / ".join(
                f"{mean_sd([m[f'peak_{key}ms'][k] for m in ms])[0]:.0f}" for k in POINTS)
            lines.append(
                f"| {group} | {key} ms | {peaks} | "
                f"{fmt([m.get(f'eq34_test_{key}ms', float('nan')) for m in ms], 2)} | "
                f"{fmt([m.get(f'eq34_paper_{key}ms', float('nan')) for m in ms], 2)} |")
    return "\n".join(lines)


def model_of(group):
    return max((m for m in BASE if group.startswith(m + "_")), key=len)


def plot(groups, work, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    models = sorted({model_of(g) for g in groups})
    fig, axes = plt.subplots(1, len(models), figsize=(6 * len(models), 5.5), squeeze=False)
    for ax, model in zip(axes[0], models):
        for group, runs in groups.items():
            if model_of(group) != model:
                continue
            profiles = []
            for name, m in runs:  # m: collect's metrics, the storage height and K as tabulated
                with open(os.path.join(work, name, "summary.json")) as f:
                    s = json.load(f)
                sp = s["static_pressure"]
                fit = dict(sp.get("janssen_mobilised") or {})
                if fit:
                    fit["K"] = m["K_mobilised"]
                profiles.append((sp["section_centre_height"], sp["pressure"], fit, m["storage_height"]))
            n = min(len(p[0]) for p in profiles)
            heights = profiles[0][0][:n]
            mean = [sum(p[1][i] for p in profiles) / len(profiles) for i in range(n)]
            line, = ax.plot(mean, heights, "o-", label=f"{group[len(model) + 1:]} ({len(runs)} seeds)")
            fits = [p[2] for p in profiles if p[2]]
            if fits:
                # Janssen's slot curve with the seeds' mean K, mobilised friction, unit weight
                # and storage height.
                k = sum(f["K"] for f in fits) / len(fits)
                mu = sum(f["wall_friction"] for f in fits) / len(fits)
                gamma = sum(f["unit_weight"] for f in fits) / len(fits)
                top = sum(p[3] for p in profiles) / len(profiles)
                r = fits[0]["half_width"]
                hs = [top * i / 50 for i in range(51)]
                ps = [janssen(top - h, gamma, r, mu, k) for h in hs]
                ax.plot(ps, hs, "--", color=line.get_color(), lw=1,
                        label=f"  Janssen: K = {k:.2f} fitted with the mobilised mu = {mu:.2f}")
        ax.set_xlabel("static wall pressure, mean of both walls (Pa)")
        ax.set_ylabel("height above the hopper transition (m)")
        ax.set_title(f"{model if model.startswith('small') else 'paper_' + model}: static profiles "
                     "by fill protocol (seed means)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", choices=sorted(BASE))
    ap.add_argument("--variants", default="literal")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--work", required=True)
    ap.add_argument("--exe", default=os.path.join(ROOT, "build", "grainflow"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--outlet", help="outlet width for every run (e.g. '42 mm'); default the case's")
    ap.add_argument("--tag", default="", help="suffix of the variant's folder name (e.g. _o42)")
    ap.add_argument("--no-vtk", action="store_true")
    ap.add_argument("--discharge-time", help="stop each discharge after this long (e.g. '5 s'): "
                    "the static state, the peaks and the contacts at 2.4 s, no discharge time")
    ap.add_argument("--collect", action="store_true")
    ap.add_argument("--table")
    ap.add_argument("--plot")
    a = ap.parse_args()
    if not a.collect:
        if not a.model:
            ap.error("--model is needed unless --collect")
        for variant in a.variants.split(","):
            if variant not in VARIANTS:
                ap.error(f"unknown variant {variant} ({', '.join(VARIANTS)})")
            for seed in (int(s) for s in a.seeds.split(",")):
                run_one(a.exe, a.work, a.model, variant, seed, a.threads, a.no_vtk, a.outlet, a.tag,
                        a.discharge_time)
    groups = collect(a.work)
    text = [f"Fill study, collected {datetime.datetime.utcnow():%Y-%m-%d %H:%M} UTC on "
            f"{platform.node()} ({os.cpu_count()} CPUs)", "", "Variants:", ""]
    text += [f"- `{v}`: {d['doc']}" for v, d in VARIANTS.items()]
    text += ["", "Peaks are running means over 10 ms (the pressure.csv windows).", "", table(groups),
             "", "Peaks by averaging window:", "", window_table(groups)]
    out = "\n".join(text)
    print(out)
    if a.table:
        with open(a.table, "w") as f:
            f.write(out + "\n")
    if a.plot:
        plot(groups, a.work, a.plot)


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""Speed against error: sweep the time step and the Verlet skin of a silo case.

For a base case (default cases/small_ball.json) the script writes one variant case file per
(safety factor, skin) pair into a work folder outside the repository, runs each variant with the
grainflow executable one at a time (``--threads 1``, ``OMP_WAIT_POLICY=PASSIVE``, at low CPU
priority), and compares every run against a reference run: the smallest safety factor at the
default skin and the base case's fill seed.

Cost
----
For every run the script records the wall-clock and the CPU seconds of the child process: the
delta of ``resource.getrusage(RUSAGE_CHILDREN)`` (user + system) around the run. On a shared
machine CPU time is the robust cost measure: wall-clock also counts the time the run waits for a
core that another process holds, CPU time only counts the time the run itself computes. CPU time
still carries noise from what the other processes do to shared caches, memory bandwidth and the
virtual machine's host, so ``--repeat K`` runs each variant K times (the ensemble's extra seeds
once) and the cost is the minimum over the repeats (the least disturbed run); the median and the
maximum are reported beside it.

Errors (each variant against the reference)
-------------------------------------------
e_static
    Eq. 34 of Feng & Yuan (2019), the mean relative error over monitor points,
    ``e = (1/n) sum_i |p_i - p_ref,i| / p_ref,i``, applied to the static wall pressures just before
    the outlet opens (summary.json ``monitor_points[i].static``, the mean of the left and right
    wall sections i), over sections ``--static-sections`` (default 1..9). Sections whose reference
    pressure is 0 are skipped.
e_curve
    Eq. 34 applied to the pressure curves during the discharge. For each monitor section s the
    curve is p_s(t) = (left_s + right_s) / 2 from pressure.csv, with t counted from the opening of
    the outlet (summary.json ``discharge_start_time``; each run has its own). Both curves are put on
    the reference's sampling grid (linear interpolation, 0 after a run's last sample: the silo is
    empty), then smoothed with a centred moving average of ``--smooth`` seconds (default 0.1 s:
    the raw 0.01 s windows are dominated by the noise of single contacts). Then
    ``e_s = mean_t |p_s(t) - p_ref,s(t)| / mean_t p_ref,s(t)`` over the discharge, from the opening
    to the end of the longer of the two discharges (on a common window the two time means are a
    ratio of integrals, so the window's length cancels). e_curve is the mean of e_s over sections
    ``--curve-sections`` (default 1, 3, 5, 7: the paper's monitor points, all inside the small
    case's pack).
e_T
    relative error of the discharge time, ``|T - T_ref| / T_ref`` (summary.json
    ``discharge.discharge_time``).
d_por
    absolute difference of the mean 2D porosity of the measurement circles before discharge
    (the mean of ``static.circles[].porosity_2d``).
d_coord
    absolute difference of the coordination number in the circles before discharge
    (``static.coordination``).

Noise floor
-----------
Granular discharge is chaotic: any change, even one in the last bit, gives another trajectory
after a few thousand steps. So the reference configuration is also run with other fill seeds
(``--seeds``), and the same errors are computed between every ordered pair of seeds (the
reference's seed included; each seed is the "reference" of the pair in turn, since the relative
errors divide by the reference's value and are not symmetric). The mean and the maximum over those
pairs are the noise floor. A variant whose error
is at most the floor's maximum has no error measurable with this case; only an error above it is
a systematic effect of the variant.

Ensemble (``--ensemble``)
-------------------------
With one seed per variant, an effect smaller than the noise floor is invisible. ``--ensemble``
runs every variant with the extra seeds too and reports, per configuration, the seed means and
standard deviations of the discharge time, the circles' porosity and coordination, the mean static
wall pressure over the static sections and the discharge wall impulse (time integral of the
smoothed section pressure over the discharge, mean over the curve sections), each with the
difference from the reference configuration's seed mean and Welch's t (|t| > 3 is flagged as a
systematic effect). It also gives each Eq. 34 error averaged over all (variant seed, reference
seed) pairs, beside the floor's mean (the same average over pairs of reference seeds).

Outputs
-------
* ``--table`` (markdown): machine, command line, reference, noise floor, the table of all variants
  (variant, dt, dt/critical, steps, rebuilds per step, CPU s, wall s, each error with its floor),
  a stability table, the Pareto front (variants not dominated in CPU time and e_curve), failures.
* ``--plot`` (PNG, matplotlib Agg): CPU time against e_curve, Pareto front marked, noise floor as
  a band.
* ``--json``: every measured number (default WORK/sweep_results.json).

A variant that the engine refuses (exit code 2, e.g. a safety factor above 1) or that fails, times
out or loses bodies is kept in the tables with its status; it is never dropped.

Example::

    nice -n 19 /usr/bin/python3 bench/sweep.py --exe build/grainflow --case cases/small_ball.json \\
        --factors 0.05,0.1,0.25,0.4,0.6,0.8,1.0 --skins "0.5 mm,1 mm,2 mm,3 mm" \\
        --skin-factors 0.25,0.6 --seeds 2,3,4 --work /tmp/sweep \\
        --table bench/sweep_small_ball.md --plot bench/pictures/speed_vs_error_small_ball.png
"""

import argparse
import copy
import datetime
import json
import math
import os
import platform
import re
import resource
import shlex
import statistics
import subprocess
import sys
import time

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402

DEFAULT_SKIN = "default"
METRICS = ["e_static", "e_curve", "e_T", "d_por", "d_coord"]
METRIC_TITLE = {
    "e_static": "e_static (Eq. 34, static p, sections {static})",
    "e_curve": "e_curve (Eq. 34, p(t) during discharge, sections {curve})",
    "e_T": "e_T (discharge time, relative)",
    "d_por": "d_por (mean 2D porosity of the circles, absolute)",
    "d_coord": "d_coord (coordination number, absolute)",
}


# ----------------------------------------------------------------------------- arguments


def parse_float_list(text):
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of numbers: {text!r}")


def parse_int_list(text):
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of integers: {text!r}")


def parse_sections(text):
    """'1-9' or '1,3,5,7' or '1-3,7'."""
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        m = re.fullmatch(r"(\d+)-(\d+)", part)
        if m:
            out.extend(range(int(m.group(1)), int(m.group(2)) + 1))
        elif part.isdigit():
            out.append(int(part))
        else:
            raise argparse.ArgumentTypeError(f"bad section list {text!r} (use e.g. 1-9 or 1,3,5,7)")
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(f"bad section list {text!r}")
    return out


def parse_skin_list(text):
    """Skins as case strings: '0.5 mm,2mm,default'. 0 or 'default' is the engine's default."""
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if part.lower() in ("default", "0", "0.0"):
            out.append(DEFAULT_SKIN)
            continue
        m = re.fullmatch(r"([0-9.eE+-]+)\s*(m|cm|mm|um)", part)
        if not m:
            raise argparse.ArgumentTypeError(
                f"bad skin {part!r}: give a length with a unit, e.g. '2 mm', or 'default'")
        out.append(f"{float(m.group(1)):g} {m.group(2)}")
    return out


def build_parser():
    p = argparse.ArgumentParser(
        description="Speed against error sweep of grainflow's time step (safety factor) and Verlet "
                    "skin, against a small-time-step reference, with a seed noise floor. "
                    "See the module docstring (head of this file) for the error definitions.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--exe", required=True, help="the grainflow executable")
    p.add_argument("--case", default="cases/small_ball.json", help="base silo case (JSON)")
    p.add_argument("--factors", type=parse_float_list, default=[0.05, 0.1, 0.25, 0.4, 0.6, 0.8, 1.0],
                   help="safety factors swept at the default skin (comma-separated)")
    p.add_argument("--ref-factor", type=float, default=None,
                   help="safety factor of the reference (default: the smallest of --factors)")
    p.add_argument("--skins", type=parse_skin_list, default=parse_skin_list("0.5 mm,1 mm,2 mm,3 mm"),
                   help="Verlet skins swept at each of --skin-factors ('default' = the engine's)")
    p.add_argument("--skin-factors", type=parse_float_list, default=[0.25, 0.6],
                   help="safety factors at which the skins are swept")
    p.add_argument("--seeds", type=parse_int_list, default=[2, 3, 4],
                   help="extra fill seeds of the reference configuration, for the noise floor "
                        "(the base case's own seed is the reference)")
    p.add_argument("--ensemble", action="store_true",
                   help="also run every variant with each of --seeds and report seed means against "
                        "the reference's seed means (Welch t), which resolves systematic effects "
                        "smaller than the single-run noise floor")
    p.add_argument("--work", default="/tmp/sweep", help="work folder: WORK/cases, WORK/runs")
    p.add_argument("--table", default=None, help="markdown report (default WORK/sweep.md)")
    p.add_argument("--plot", default=None, help="PNG plot (default WORK/speed_vs_error.png)")
    p.add_argument("--json", default=None, help="all results (default WORK/sweep_results.json)")
    p.add_argument("--threads", type=int, default=1, help="grainflow --threads")
    p.add_argument("--nice", type=int, default=19, help="raise this script's niceness to this")
    p.add_argument("--repeat", type=int, default=1,
                   help="run every variant this many times; cost = median (results must agree)")
    p.add_argument("--timeout", type=float, default=3600.0, help="seconds per run before it is killed")
    p.add_argument("--reuse", action="store_true",
                   help="reuse a finished run whose case file is unchanged (to redo the report)")
    p.add_argument("--keep-snapshots", action="store_true",
                   help="keep the case's VTK snapshots (default: output.snapshot_interval = 0, so "
                        "the cost is the simulation's, not the disk's)")
    p.add_argument("--static-sections", type=parse_sections, default=parse_sections("1-9"),
                   help="monitor sections of e_static")
    p.add_argument("--curve-sections", type=parse_sections, default=parse_sections("1,3,5,7"),
                   help="monitor sections of e_curve")
    p.add_argument("--smooth", type=float, default=0.1,
                   help="moving-average width (s) applied to the pressure curves before e_curve")
    p.add_argument("--title", default=None, help="title of the report (default from the case)")
    p.add_argument("--notes", default=None,
                   help="a markdown file appended to the report (e.g. the findings read from it)")
    return p


# ----------------------------------------------------------------------------- variants


def fmt_factor(f):
    return f"{f:g}"


def skin_tag(skin):
    return "default" if skin == DEFAULT_SKIN else skin.replace(" ", "")


def make_variants(args, base_seed):
    """List of dicts: name, kind ('ref', 'seed', 'variant'), factor, skin, seed."""
    ref_factor = args.ref_factor if args.ref_factor is not None else min(args.factors)
    variants = [dict(name=f"ref_f{fmt_factor(ref_factor)}", kind="ref", factor=ref_factor,
                     skin=DEFAULT_SKIN, seed=base_seed)]
    for s in args.seeds:
        if s == base_seed:
            continue
        variants.append(dict(name=f"ref_f{fmt_factor(ref_factor)}_seed{s}", kind="seed",
                             factor=ref_factor, skin=DEFAULT_SKIN, seed=s))
    seen = {(ref_factor, DEFAULT_SKIN)}
    for f in args.factors:
        if (f, DEFAULT_SKIN) not in seen:
            seen.add((f, DEFAULT_SKIN))
            variants.append(dict(name=f"f{fmt_factor(f)}_skin-default", kind="variant", factor=f,
                                 skin=DEFAULT_SKIN, seed=base_seed))
    for f in args.skin_factors:
        for sk in args.skins:
            if (f, sk) not in seen:
                seen.add((f, sk))
                variants.append(dict(name=f"f{fmt_factor(f)}_skin-{skin_tag(sk)}", kind="variant",
                                     factor=f, skin=sk, seed=base_seed))
    if args.ensemble:
        for v in [v for v in variants if v["kind"] == "variant"]:
            for s in args.seeds:
                if s != base_seed:
                    variants.append(dict(v, name=f"{v['name']}_seed{s}", kind="ens", seed=s))
    return variants


def write_variant_case(base, v, path, keep_snapshots):
    case = copy.deepcopy(base)
    integ = case.setdefault("integration", {})
    integ.pop("time_step", None)
    integ["safety_factor"] = v["factor"]
    if v["skin"] == DEFAULT_SKIN:
        integ.pop("skin", None)
    else:
        integ["skin"] = v["skin"]
    case.setdefault("stages", {}).setdefault("fill", {})["seed"] = v["seed"]
    if not keep_snapshots:
        case.setdefault("output", {})["snapshot_interval"] = 0
    text = json.dumps(case, indent=2) + "\n"
    old = open(path).read() if os.path.exists(path) else None
    if old != text:
        with open(path, "w") as fh:
            fh.write(text)
    return old == text


# ----------------------------------------------------------------------------- running


def child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def engine_check(exe, case_path, env):
    """`grainflow check`: the effective skin and the critical step, or None on refusal."""
    out = subprocess.run([exe, "check", case_path], capture_output=True, text=True, env=env)
    info = {"check_rc": out.returncode, "check_message": (out.stdout + out.stderr).strip()}
    m = re.search(r"skin ([0-9.eE+-]+) mm", out.stdout)
    if m:
        info["skin_m"] = float(m.group(1)) * 1e-3
    m = re.search(r"critical ([0-9.eE+-]+) s", out.stdout)
    if m:
        info["critical_check"] = float(m.group(1))
    return info


def run_one(args, v, case_path, out_dir, env, reused_case):
    timing_path = os.path.join(out_dir, "sweep_timing.json")
    summary_path = os.path.join(out_dir, "summary.json")
    if args.reuse and reused_case and os.path.exists(timing_path):
        rec = json.load(open(timing_path))
        if rec.get("status") != "ok" or os.path.exists(summary_path):
            rec["reused"] = True
            return cost_stats(rec)
    cmd = [args.exe, "run", case_path, "--out", out_dir, "--threads", str(args.threads), "--quiet",
           "--no-pictures"]
    cpus, walls, rcs, sigs = [], [], [], []
    rec = {"command": " ".join(shlex.quote(c) for c in cmd)}
    repeat = 1 if v["kind"] == "ens" else args.repeat
    for k in range(repeat):
        if os.path.exists(summary_path):
            os.remove(summary_path)
        c0, w0 = child_cpu(), time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=args.timeout)
            rc, err = proc.returncode, (proc.stderr or "").strip()
        except subprocess.TimeoutExpired as exc:
            rc, err = "timeout", f"killed after {args.timeout:g} s"
            if isinstance(exc.stderr, bytes):
                err += " " + exc.stderr.decode(errors="replace").strip()[-300:]
        w1, c1 = time.perf_counter(), child_cpu()
        cpus.append(c1 - c0)
        walls.append(w1 - w0)
        rcs.append(rc)
        if rc != 0:
            rec["stderr"] = err[-2000:]
            break
        s = json.load(open(summary_path))
        sigs.append((s.get("steps"), s["discharge"]["discharge_time"], s.get("pair_list_rebuilds")))
    rec["cpu_runs"] = cpus
    rec["wall_runs"] = walls
    rec["rc"] = rcs[-1]
    if rcs[-1] == 0:
        rec["status"] = "ok"
        if len(set(sigs)) > 1:
            rec["status"] = "ok"
            rec["nondeterministic"] = [list(x) for x in sigs]
    elif rcs[-1] == 2:
        rec["status"] = "refused"
    elif rcs[-1] == "timeout":
        rec["status"] = "timeout"
    else:
        rec["status"] = f"failed (exit {rcs[-1]})"
    with open(timing_path, "w") as fh:
        json.dump(rec, fh, indent=1)
    return cost_stats(rec)


def cost_stats(rec):
    """Cost of a run: the minimum over its repeats (the least disturbed one), and the median."""
    rec["cpu_s"] = min(rec["cpu_runs"])
    rec["wall_s"] = min(rec["wall_runs"])
    rec["cpu_median"] = statistics.median(rec["cpu_runs"])
    rec["cpu_max"] = max(rec["cpu_runs"])
    return rec


# ----------------------------------------------------------------------------- errors


def load_pressure(path):
    """time (s) and a dict side_section -> pressure (Pa) from pressure.csv."""
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], {name: data[:, i] for i, name in enumerate(header) if i > 0}


def section_curve(cols, s):
    left, right = cols.get(f"left_{s}"), cols.get(f"right_{s}")
    if left is None or right is None:
        raise KeyError(f"pressure.csv has no left_{s}/right_{s}")
    return 0.5 * (left + right)


def moving_average(y, n):
    if n <= 1:
        return y.copy()
    kernel = np.ones(n)
    num = np.convolve(y, kernel, mode="same")
    den = np.convolve(np.ones_like(y), kernel, mode="same")
    return num / den


class RunData:
    def __init__(self, out_dir):
        self.summary = json.load(open(os.path.join(out_dir, "summary.json")))
        self.time, self.cols = load_pressure(os.path.join(out_dir, "pressure.csv"))
        s = self.summary
        self.t_open = s["discharge_start_time"]
        self.t_end = s["simulated_time"]
        self.discharge_time = s["discharge"]["discharge_time"]
        self.interval = float(np.median(np.diff(self.time))) if len(self.time) > 1 else 0.01
        circles = s["static"]["circles"]
        self.porosity = float(np.mean([c["porosity_2d"] for c in circles]))
        self.coordination = s["static"]["coordination"]
        self.static = {int(k): v["static"] for k, v in s["monitor_points"].items()}

    def discharge_impulse(self, sections, smooth=0.1):
        """Mean over sections of the time integral of p_s over the discharge (Pa s)."""
        dt = self.interval
        grid = np.arange(0.0, self.t_end - self.t_open + dt, dt)
        return float(np.mean([np.sum(self.curve_on(s, grid)) * dt for s in sections]))

    def curve_on(self, s, tau_grid):
        """p_s on tau = t - t_open, sampled at window centres, 0 after the last sample."""
        tau = self.time - 0.5 * self.interval - self.t_open
        y = section_curve(self.cols, s)
        return np.interp(tau_grid, tau, y, left=y[0], right=0.0)


def compare(run, ref, args):
    out = {}
    rel = []
    for i in args.static_sections:
        pr = ref.static.get(i)
        if pr is None or pr <= 0:
            continue
        rel.append(abs(run.static.get(i, 0.0) - pr) / pr)
    out["e_static"] = float(np.mean(rel)) if rel else float("nan")

    dt = ref.interval
    t_max = max(run.t_end - run.t_open, ref.t_end - ref.t_open)
    pad = args.smooth
    grid = np.arange(-pad, t_max + pad + dt, dt)
    inside = (grid >= 0.0) & (grid <= t_max)
    n = max(1, int(round(args.smooth / dt)))
    per_section = {}
    for s in args.curve_sections:
        a = moving_average(run.curve_on(s, grid), n)[inside]
        b = moving_average(ref.curve_on(s, grid), n)[inside]
        denom = float(np.mean(b))
        per_section[s] = float(np.mean(np.abs(a - b)) / denom) if denom > 0 else float("nan")
    out["e_curve_sections"] = per_section
    out["e_curve"] = float(np.nanmean(list(per_section.values())))
    out["e_T"] = abs(run.discharge_time - ref.discharge_time) / ref.discharge_time
    out["d_por"] = abs(run.porosity - ref.porosity)
    out["d_coord"] = abs(run.coordination - ref.coordination)
    return out


# ----------------------------------------------------------------------------- ensemble

ENS_QUANTITIES = [
    ("fill_end", "fill end s (simulated)", lambda d, a: d.summary["fill_end_time"]),
    ("T", "discharge time s", lambda d, a: d.discharge_time),
    ("por", "porosity 2D", lambda d, a: d.porosity),
    ("coord", "coordination", lambda d, a: d.coordination),
    ("p_static", "static p Pa (mean of sections)",
     lambda d, a: float(np.mean([d.static.get(i, 0.0) for i in a.static_sections]))),
    ("impulse", "discharge wall impulse Pa s (mean of curve sections)",
     lambda d, a: d.discharge_impulse(a.curve_sections)),
]


def welch(a, b):
    """Mean difference a - b and Welch's t (nan if a group has fewer than 2 values)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = float(a.mean() - b.mean())
    if len(a) < 2 or len(b) < 2:
        return d, float("nan")
    se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
    return d, (d / se if se > 0 else float("inf") if d else 0.0)


def ensemble(results, args):
    """Per configuration (factor, skin): seed means of the ENS_QUANTITIES, Welch t against the
    reference configuration, and the Eq. 34 errors averaged over all (variant seed, reference
    seed) pairs, to set beside the within-reference pair mean (the floor's mean)."""
    groups = {}
    order = []
    for r in results:
        key = (r["factor"], r["skin"])
        if key not in groups:
            groups[key] = []
            order.append(key)
        if r["status"] == "ok":
            groups[key].append(r)
    ref = next(r for r in results if r["kind"] == "ref")
    ref_key = (ref["factor"], ref["skin"])
    R = groups[ref_key]
    out = []
    for key in order:
        G = groups[key]
        n_all = sum(1 for r in results if (r["factor"], r["skin"]) == key)
        row = {"factor": key[0], "skin": key[1], "n": len(G), "n_runs": n_all,
               "n_warn": sum(1 for r in G if r.get("warnings")),
               "is_ref": key == ref_key, "name": next(r["name"] for r in results
                                                      if (r["factor"], r["skin"]) == key)}
        if G:
            row["skin_label"] = skin_label(G[0])
            row["cpu_mean"] = float(np.mean([r["cpu_s"] for r in G]))
            row["steps_per_rebuild"] = float(np.mean(
                [r["summary"]["steps"] / max(1, r["summary"]["pair_list_rebuilds"]) for r in G]))
            for q, _, f in ENS_QUANTITIES:
                vals = [f(r["data"], args) for r in G]
                refv = [f(r["data"], args) for r in R]
                d, t = welch(vals, refv)
                row[q] = {"mean": float(np.mean(vals)),
                          "sd": float(np.std(vals, ddof=1)) if len(vals) > 1 else float("nan"),
                          "diff": d, "rel": d / float(np.mean(refv)), "t": t}
            if key != ref_key:
                cross = [compare(g["data"], r["data"], args) for g in G for r in R]
                row["cross"] = {m: float(np.mean([c[m] for c in cross])) for m in METRICS}
        out.append(row)
    return out


def trend(results, args):
    """Least-squares line of each ENS_QUANTITIES value against the safety factor, over the runs at
    the default skin that finished without warnings (all seeds): slope, its standard error, t, and
    the change the line gives from the smallest to the largest such factor."""
    runs = [r for r in results if r["status"] == "ok" and r["skin"] == DEFAULT_SKIN
            and not r.get("warnings")]
    f = np.array([r["factor"] for r in runs])
    if len(runs) < 4 or len(set(f)) < 2:
        return None
    X = np.vstack([np.ones_like(f), f]).T
    out = {"n": len(runs), "factors": sorted(set(f.tolist())), "rows": {}}
    for q, lab, fn in ENS_QUANTITIES:
        y = np.array([fn(r["data"], args) for r in runs])
        beta = np.linalg.lstsq(X, y, rcond=None)[0]
        resid = y - X @ beta
        s2 = resid @ resid / (len(y) - 2)
        se = math.sqrt(s2 * np.linalg.inv(X.T @ X)[1, 1])
        lo, hi = f.min(), f.max()
        at_lo = beta[0] + beta[1] * lo
        out["rows"][q] = {"label": lab, "slope": float(beta[1]), "se": se,
                          "t": float(beta[1] / se) if se > 0 else float("nan"),
                          "change": float(beta[1] * (hi - lo)),
                          "rel_change": float(beta[1] * (hi - lo) / at_lo) if at_lo else float("nan")}
    return out


def ensemble_report(rows, floor, args, tr=None):
    L = ["## Ensemble over seeds\n"]
    L.append(f"Every configuration run with fill seeds {', '.join(map(str, sorted(set([args.base_seed] + args.seeds))))}. "
             "Seed means (sd) and, in brackets, the relative difference of the mean from the "
             "reference configuration's mean (absolute for fill end, porosity and coordination) and "
             "Welch's t (**bold** when |t| > 3: a systematic effect; below that the difference is "
             "not resolved by these seeds; with this many tests one |t| > 3 can be chance). "
             "\"seeds ok\" counts the runs that finished; \"with warnings\" those among them with "
             "kinematic warnings, lost bodies or an unconverged settle. "
             "Impulse = the time integral of the smoothed section pressure over the discharge "
             "(mean of the curve sections).\n")
    head = ["configuration", "seeds ok", "CPU s (mean)", "steps/rebuild"]
    head += [lab for _, lab, _ in ENS_QUANTITIES]
    L.append("| " + " | ".join(head) + " |")
    L.append("|---" * len(head) + "|")
    for row in rows:
        name = f"safety {fmt_factor(row['factor'])}, skin {row.get('skin_label', row['skin'])}"
        if row["is_ref"]:
            name += " (ref)"
        if row["n"] == 0:
            L.append(f"| {name} | 0 of {row['n_runs']} | — | — | " + " | ".join("—" for _ in ENS_QUANTITIES) + " |")
            continue
        ok_txt = f"{row['n']} of {row['n_runs']}"
        if row["n_warn"]:
            ok_txt += f" ({row['n_warn']} with warnings)"
        cells = [name, ok_txt, f"{row['cpu_mean']:.1f}",
                 f"{row['steps_per_rebuild']:.2f}"]
        for q, _, _ in ENS_QUANTITIES:
            x = row[q]
            digits = 4 if q in ("por", "coord", "T") else 4
            txt = f"{x['mean']:.{digits}g} ({f3(x['sd'], 2)})"
            if not row["is_ref"]:
                if q in ("por", "coord", "fill_end"):
                    rel = f"{x['diff']:+.3g}"
                else:
                    rel = f"{100 * x['rel']:+.1f} %"
                tt = f"t {x['t']:+.1f}"
                if abs(x["t"]) > 3:
                    tt = f"**{tt}**"
                txt += f" [{rel}, {tt}]"
            cells.append(txt)
        L.append("| " + " | ".join(cells) + " |")
    L.append("")
    if tr:
        L.append("Trend with the time step: a least-squares line of each quantity against the safety "
                 f"factor over the {tr['n']} runs at the default skin that finished without warnings "
                 f"(factors {', '.join(fmt_factor(x) for x in tr['factors'])}, all seeds). "
                 "**Bold** when |t| > 3.\n")
        L.append("| quantity | slope per unit factor (se) | t | change over the factor range |")
        L.append("|---|---|---|---|")
        for q, x in tr["rows"].items():
            tt = f"{x['t']:+.1f}"
            if abs(x["t"]) > 3:
                tt = f"**{tt}**"
            L.append(f"| {x['label']} | {x['slope']:+.4g} ({x['se']:.2g}) | {tt} | "
                     f"{x['change']:+.4g} ({100 * x['rel_change']:+.1f} %) |")
        L.append("")
    L.append("Eq. 34 errors averaged over every (variant seed, reference seed) pair, against the "
             "mean over pairs of reference seeds (the floor's mean, first row). Equal values mean "
             "the variant's runs scatter about the reference's like the reference's own seeds.\n")
    head = ["configuration"] + METRICS
    L.append("| " + " | ".join(head) + " |")
    L.append("|---" * len(head) + "|")
    L.append("| floor mean (ordered reference seed pairs) | "
             + " | ".join(f3(floor[m]["mean"]) for m in METRICS) + " |")
    for row in rows:
        if row["is_ref"] or "cross" not in row:
            continue
        name = f"safety {fmt_factor(row['factor'])}, skin {row.get('skin_label', row['skin'])}"
        L.append(f"| {name} | " + " | ".join(
            f"{f3(row['cross'][m])} ({row['cross'][m] / floor[m]['mean']:.2f} x)" for m in METRICS)
            + " |")
    L.append("")
    return L


# ----------------------------------------------------------------------------- report


def machine_info():
    model = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu_model": model, "host": platform.node(),
            "kernel": platform.release(),
            "date": datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M:%S %Z"),
            "python": platform.python_version(), "numpy": np.__version__,
            "matplotlib": matplotlib.__version__}


def git_commit(path):
    try:
        out = subprocess.run(["git", "-C", path, "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def pareto(points):
    """Indices of points (cost, error) not dominated: no other point is <= in both and < in one."""
    front = []
    for i, (c, e) in enumerate(points):
        dominated = any((c2 <= c and e2 <= e) and (c2 < c or e2 < e)
                        for j, (c2, e2) in enumerate(points) if j != i)
        if not dominated:
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def f3(x, digits=3):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return f"{x:.{digits}g}"


def cpu_cell(r):
    if len(r.get("cpu_runs", [])) > 1:
        return f"{r['cpu_s']:.1f} ({r['cpu_s']:.1f}-{r['cpu_max']:.1f})"
    return f"{r['cpu_s']:.1f}"


def skin_label(v):
    if v.get("skin_m") is not None:
        mm = v["skin_m"] * 1e3
        return f"{mm:g} mm" + (" (default)" if v["skin"] == DEFAULT_SKIN else "")
    return v["skin"]


def write_report(path, args, results, floor, pairs, front_names, machine, command, base_case_path,
                 commit, plot_path, ens_rows=None):
    ok = [r for r in results if r["status"] == "ok"]
    ref = next(r for r in results if r["kind"] == "ref")
    secs = {"static": ",".join(map(str, args.static_sections)),
            "curve": ",".join(map(str, args.curve_sections))}
    L = []
    title = args.title or f"Speed against error: {os.path.basename(base_case_path)}"
    L.append(f"# {title}\n")
    L.append("Generated by `bench/sweep.py` (error definitions in its docstring). "
             "Each run: fill, settle and discharge of the whole case, "
             f"{threads_label(args.threads)}.\n")
    L.append("## Machine and command\n")
    L.append(f"- date: {machine['date']}")
    L.append(f"- nproc: {machine['nproc']}; CPU: {machine['cpu_model']}; kernel {machine['kernel']}")
    L.append(f"- grainflow commit: {commit or 'unknown'}; executable `{args.exe}`")
    L.append(f"- base case: `{base_case_path}`; variants written to `{os.path.join(args.work, 'cases')}`"
             + ("" if args.keep_snapshots else " with `output.snapshot_interval` = 0 (no VTK output)"))
    L.append(f"- runs: `grainflow run CASE --threads {args.threads} --quiet --no-pictures`, "
             f"env OMP_WAIT_POLICY=PASSIVE, niceness {args.nice}, one run at a time, "
             f"{args.repeat} repeat(s) per variant (CPU s and wall s = the minimum over the repeats; "
             f"the CPU column's range is min-max)")
    L.append(f"- python {machine['python']}, numpy {machine['numpy']}, matplotlib {machine['matplotlib']}")
    L.append("- command:\n")
    L.append("```")
    L.append(command)
    L.append("```\n")
    L.append("CPU s is the child's user + system time (getrusage RUSAGE_CHILDREN delta): the robust "
             "cost on a shared machine, since wall-clock also counts the time spent waiting for a "
             "core held by other processes.\n")

    rs = ref["summary"]
    L.append("## Reference\n")
    L.append(f"`{ref['name']}`: safety factor {fmt_factor(ref['factor'])}, skin {skin_label(ref)}, "
             f"fill seed {ref['seed']}; dt = {rs['time_step']:.4g} s (critical "
             f"{rs['critical_time_step']:.4g} s), {rs['steps']} steps, discharge time "
             f"{rs['discharge']['discharge_time']:.3f} s, mean circle porosity (2D) "
             f"{ref['porosity']:.4f}, coordination {ref['coordination']:.3f}, CPU {ref['cpu_s']:.1f} s.\n")

    L.append("## Noise floor (fill seeds of the reference configuration)\n")
    seed_runs = [r for r in results if r["kind"] in ("ref", "seed") and r["status"] == "ok"]
    L.append(f"Seeds {', '.join(str(r['seed']) for r in seed_runs)} at the reference's step and "
             f"skin; errors over all {len(pairs)} ordered pairs of seeds (run b against run a, each seed "
             "in turn as a; the relative errors divide by a's value). A variant's error at or below "
             "the floor's max is not measurable with this case.\n")
    L.append("| error | floor mean | floor median | floor max | floor min |")
    L.append("|---|---|---|---|---|")
    for m in METRICS:
        L.append(f"| {METRIC_TITLE[m].format(**secs)} | {f3(floor[m]['mean'])} | "
                 f"{f3(floor[m]['median'])} | {f3(floor[m]['max'])} | {f3(floor[m]['min'])} |")
    L.append("")
    L.append("Per ordered pair (a, b):\n")
    L.append("| pair (a, b) | " + " | ".join(METRICS) + " |")
    L.append("|---" * (1 + len(METRICS)) + "|")
    for p in pairs:
        L.append(f"| {p['pair'][0]}, {p['pair'][1]} | " + " | ".join(f3(p[m]) for m in METRICS)
                 + " |")
    L.append("")
    L.append("Seed runs themselves (against the reference, seed "
             f"{ref['seed']}):\n")
    L.append("| seed | steps | discharge time s | porosity 2D | coordination | CPU s | "
             + " | ".join(METRICS) + " |")
    L.append("|---" * (6 + len(METRICS)) + "|")
    for r in seed_runs:
        s = r["summary"]
        errs = r.get("errors", {})
        L.append(f"| {r['seed']} | {s['steps']} | {s['discharge']['discharge_time']:.3f} | "
                 f"{r['porosity']:.4f} | {r['coordination']:.3f} | {r['cpu_s']:.1f} | "
                 + " | ".join(f3(errs.get(m)) if r['kind'] != 'ref' else "(ref)" for m in METRICS)
                 + " |")
    L.append("")

    L.append("## All variants\n")
    L.append("Errors against the reference; the floor (max over seed pairs) is in the column head. "
             "**Bold**: above the floor's max (a measurable error). rebuilds/step = pair-list "
             "rebuilds / steps over the whole run (fill, settle, discharge).\n")
    head = ["variant", "safety", "skin", "dt s", "dt/crit", "steps", "rebuilds/step",
            "CPU s (range)", "wall s"]
    head += [f"{m} (floor {f3(floor[m]['max'], 2)})" for m in METRICS]
    head += ["status"]
    L.append("| " + " | ".join(head) + " |")
    L.append("|---" * len(head) + "|")
    for r in results:
        if r["kind"] in ("seed", "ens"):
            continue
        name = r["name"] + (" (ref)" if r["kind"] == "ref" else "")
        if r["status"] == "ok":
            s = r["summary"]
            dt, crit = s["time_step"], s["critical_time_step"]
            cells = [name, fmt_factor(r["factor"]), skin_label(r), f"{dt:.3e}", f"{dt / crit:.3g}",
                     str(s["steps"]), f"{s['pair_list_rebuilds'] / s['steps']:.3f}",
                     cpu_cell(r), f"{r['wall_s']:.1f}"]
            for m in METRICS:
                if r["kind"] == "ref":
                    cells.append("0 (ref)")
                    continue
                e = r["errors"][m]
                txt = f3(e)
                cells.append(f"**{txt}**" if e > floor[m]["max"] else txt)
            status = "ok"
            if r.get("warnings"):
                status = "ok; " + "; ".join(r["warnings"])
            cells.append(status)
        else:
            crit = r.get("critical_check") or ref["summary"]["critical_time_step"]
            msg = (r.get("stderr") or r.get("check_message") or "").splitlines()
            msg = msg[-1] if msg else ""
            cells = [name, fmt_factor(r["factor"]), skin_label(r),
                     f"({r['factor'] * crit:.3e})", f"({r['factor']:g})", "—", "—",
                     f"{r['cpu_s']:.1f}", f"{r['wall_s']:.1f}"]
            cells += ["—"] * len(METRICS)
            cells.append(f"{r['status']}: {msg}".replace("|", "/"))
        L.append("| " + " | ".join(cells) + " |")
    L.append("")

    L.append("## Stability and cost split\n")
    L.append("max speed = summary `checks.max_speed` (largest body speed seen); settle = simulated "
             "seconds from the end of the fill to the opening; steps/rebuild = the mean pair-list "
             "rebuild interval; stage CPU = summary `stage_seconds` (broadphase / forces / "
             "integrate, s).\n")
    L.append("| variant | max speed m/s | fill end s | settle s | settle converged | kinematic warnings "
             "| lost bodies | overflow contacts | e_curve per section | steps/rebuild | CPU us/step | stage s (bp / f / int) |")
    L.append("|---" * 12 + "|")
    for r in results:
        if r["status"] != "ok" or r["kind"] == "ens":
            continue
        s = r["summary"]
        ch = s.get("checks", {})
        st = s.get("stage_seconds", {})
        sec = r.get("errors", {}).get("e_curve_sections", {})
        sec_txt = ", ".join(f"{k}: {f3(v, 2)}" for k, v in sec.items()) if sec else "(ref)"
        L.append(f"| {r['name']} | {ch.get('max_speed', float('nan')):.3g} | "
                 f"{s['fill_end_time']:.3f} | {s['settle_end_time'] - s['fill_end_time']:.3f} | "
                 f"{s.get('settle_converged')} | {ch.get('kinematic_warnings')} | "
                 f"{ch.get('lost_bodies')} | {ch.get('overflow_contacts')} | {sec_txt} | "
                 f"{s['steps'] / max(1, s['pair_list_rebuilds']):.2f} | "
                 f"{1e6 * r['cpu_s'] / s['steps']:.1f} | "
                 f"{st.get('broadphase', 0):.2f} / {st.get('forces', 0):.2f} / "
                 f"{st.get('integrate', 0):.2f} |")
    L.append("")

    L.append("## Pareto front (CPU s against e_curve)\n")
    unclean = [r["name"] for r in results if r["kind"] == "variant" and r["status"] == "ok"
               and r.get("warnings")]
    L.append("Variants that no other variant beats in both CPU time and e_curve, cheapest first; "
             "the reference, the seed runs, failed runs and runs with warnings are left out"
             + (f" (left out with warnings: {', '.join(unclean)})" if unclean else "")
             + ". The e_curve noise floor is "
             f"{f3(floor['e_curve']['mean'])} (mean) / {f3(floor['e_curve']['max'])} (max).\n")
    L.append("| variant | safety | skin | CPU s | e_curve | within floor (all five errors) | status |")
    L.append("|---|---|---|---|---|---|---|")
    by_name = {r["name"]: r for r in results}
    for n in front_names:
        r = by_name[n]
        within = all(r["errors"][m] <= floor[m]["max"] for m in METRICS)
        over = [m for m in METRICS if r["errors"][m] > floor[m]["max"]]
        L.append(f"| {n} | {fmt_factor(r['factor'])} | {skin_label(r)} | {r['cpu_s']:.1f} | "
                 f"{f3(r['errors']['e_curve'])} | "
                 + ("yes" if within else "no: " + ", ".join(over)) + " | "
                 + ("ok" + ("; " + "; ".join(r["warnings"]) if r.get("warnings") else "")) + " |")
    L.append("")
    if plot_path:
        L.append(f"Plot: `{plot_path}`\n")
    if ens_rows:
        L.extend(ensemble_report(ens_rows, floor, args, trend(results, args)))
    failed = [r for r in results if r["status"] != "ok"]
    if failed:
        L.append("## Refused or failed variants\n")
        for r in failed:
            L.append(f"- `{r['name']}`: {r['status']}")
            txt = (r.get("stderr") or r.get("check_message") or "").strip()
            if txt:
                L.append("  ```")
                L.extend("  " + line for line in txt.splitlines()[-6:])
                L.append("  ```")
        L.append("")
    if args.notes:
        with open(args.notes) as fh:
            L.append(fh.read().rstrip() + "\n")
    with open(path, "w") as fh:
        fh.write("\n".join(L))


def threads_label(threads):
    return "one thread" if threads == 1 else f"{threads} threads"


def make_plot(path, results, floor, front_names, title, threads=1):
    fig, ax = plt.subplots(figsize=(10, 6.5), dpi=120)
    lo, hi = floor["e_curve"]["min"], floor["e_curve"]["max"]
    ax.axhspan(lo, hi, color="0.85", zorder=0,
               label=f"seed noise floor (pairs: {lo:.3g} – {hi:.3g})")
    ax.axhline(floor["e_curve"]["mean"], color="0.5", lw=1, ls="--", zorder=1,
               label=f"noise floor mean {floor['e_curve']['mean']:.3g}")
    groups = {}
    for r in results:
        if r["status"] != "ok" or r["kind"] in ("ref", "ens"):
            continue
        if r["kind"] == "seed":
            key = "seeds (reference step)"
        elif r["skin"] == DEFAULT_SKIN:
            key = "safety factor sweep, default skin"
        else:
            key = f"skin sweep at safety {fmt_factor(r['factor'])}"
        groups.setdefault(key, []).append(r)
    markers = ["o", "s", "^", "D", "v", "P"]
    for k, (key, rs) in enumerate(sorted(groups.items())):
        x = [r["cpu_s"] for r in rs]
        y = [r["errors"]["e_curve"] for r in rs]
        ax.scatter(x, y, marker=markers[k % len(markers)], s=40, zorder=3, label=key,
                   color="0.45" if key.startswith("seeds") else None)
        for r in rs:
            if r["kind"] == "seed":
                lab = f"seed {r['seed']}"
            elif r["skin"] == DEFAULT_SKIN:
                lab = f"f={fmt_factor(r['factor'])}"
            else:
                lab = f"f={fmt_factor(r['factor'])}, {skin_label(r).replace(' (default)', '')}"
            if r.get("warnings"):
                lab += " (" + "; ".join(r["warnings"]) + ")"
            ax.annotate(lab, (r["cpu_s"], r["errors"]["e_curve"]), textcoords="offset points",
                        xytext=(4, 4), fontsize=7)
    bad = [r for r in results if r["status"] == "ok" and r["kind"] == "variant" and r.get("warnings")]
    if bad:
        ax.scatter([r["cpu_s"] for r in bad], [r["errors"]["e_curve"] for r in bad], marker="x",
                   s=90, color="k", zorder=5, label="run with warnings (not on the front)")
    by_name = {r["name"]: r for r in results}
    fx = [by_name[n]["cpu_s"] for n in front_names]
    fy = [by_name[n]["errors"]["e_curve"] for n in front_names]
    if fx:
        ax.step(fx, fy, where="post", color="crimson", lw=1.2, zorder=2)
        ax.scatter(fx, fy, s=140, facecolors="none", edgecolors="crimson", lw=1.5, zorder=4,
                   label="Pareto front")
    ref = next(r for r in results if r["kind"] == "ref")
    ax.axvline(ref["cpu_s"], color="k", lw=0.8, ls=":",
               label=f"reference (f={fmt_factor(ref['factor'])}) CPU {ref['cpu_s']:.1f} s")
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.FuncFormatter(
        lambda v, _: f"{v:g}" if f"{v:.0e}"[0] in "2357" else ""))
    ax.set_ylim(bottom=0)
    ax.set_xlabel("CPU time of the whole run (s, user + system"
                  + (")" if threads == 1 else f" over its {threads} threads)"))
    ax.set_ylabel("e_curve: Eq. 34 on the discharge pressure curves")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# ----------------------------------------------------------------------------- main


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    args.exe = os.path.abspath(args.exe)
    if not (os.path.isfile(args.exe) and os.access(args.exe, os.X_OK)):
        parser.error(f"the grainflow executable {args.exe!r} does not exist or is not executable "
                     "(build it: cmake --build BUILD --target grainflow)")
    if not os.path.isfile(args.case):
        parser.error(f"the case file {args.case!r} does not exist")
    if args.notes and not os.path.isfile(args.notes):
        parser.error(f"the notes file {args.notes!r} does not exist")
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    if not args.factors:
        parser.error("--factors is empty")
    try:
        base = json.load(open(args.case))
    except json.JSONDecodeError as exc:
        parser.error(f"{args.case}: not valid JSON: {exc}")
    if "stages" not in base:
        parser.error(f"{args.case}: not a silo case (no 'stages'); the sweep needs a discharge")
    base_seed = base.get("stages", {}).get("fill", {}).get("seed", 1)
    args.base_seed = base_seed

    if args.nice > os.nice(0):
        os.nice(args.nice - os.nice(0))
    work = os.path.abspath(args.work)
    args.work = work
    os.makedirs(os.path.join(work, "cases"), exist_ok=True)
    os.makedirs(os.path.join(work, "runs"), exist_ok=True)
    table_path = args.table or os.path.join(work, "sweep.md")
    plot_path = args.plot or os.path.join(work, "speed_vs_error.png")
    json_path = args.json or os.path.join(work, "sweep_results.json")
    for p in (table_path, plot_path, json_path):
        os.makedirs(os.path.dirname(os.path.abspath(p)), exist_ok=True)

    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
    variants = make_variants(args, base_seed)
    print(f"{len(variants)} runs; work folder {work}", flush=True)
    results = []
    for k, v in enumerate(variants):
        case_path = os.path.join(work, "cases", v["name"] + ".json")
        out_dir = os.path.join(work, "runs", v["name"])
        os.makedirs(out_dir, exist_ok=True)
        unchanged = write_variant_case(base, v, case_path, args.keep_snapshots)
        info = engine_check(args.exe, case_path, env)
        rec = run_one(args, v, case_path, out_dir, env, unchanged)
        r = dict(v, **info, **rec, case_file=case_path, out_dir=out_dir)
        if r["status"] == "ok":
            data = RunData(out_dir)
            r["data"] = data
            r["summary"] = data.summary
            r["porosity"] = data.porosity
            r["coordination"] = data.coordination
            s = data.summary
            warn = []
            ch = s.get("checks", {})
            if ch.get("lost_bodies"):
                warn.append(f"{ch['lost_bodies']} bodies lost")
            if ch.get("kinematic_warnings"):
                warn.append(f"{ch['kinematic_warnings']} kinematic warnings")
            if ch.get("overflow_contacts"):
                warn.append(f"{ch['overflow_contacts']} overflow contacts")
            if not s.get("settle_converged", True):
                warn.append("settle not converged")
            if s["discharge"].get("end_reason") != "silo empty":
                warn.append(f"discharge ended: {s['discharge'].get('end_reason')}")
            if r.get("nondeterministic"):
                warn.append("repeats disagree")
            r["warnings"] = warn
            tag = f"{s['steps']} steps, T {s['discharge']['discharge_time']:.3f} s"
        else:
            tag = (r.get("stderr") or "").splitlines()[-1:] or [""]
            tag = tag[0]
        print(f"[{k + 1}/{len(variants)}] {v['name']}: {r['status']}, CPU {r['cpu_s']:.1f} s, "
              f"wall {r['wall_s']:.1f} s{' (reused)' if r.get('reused') else ''}; {tag}", flush=True)
        results.append(r)

    ref = results[0]
    if ref["status"] != "ok":
        sys.exit(f"the reference run failed ({ref['status']}): {ref.get('stderr', '')}")
    for r in results[1:]:
        if r["status"] == "ok":
            r["errors"] = compare(r["data"], ref["data"], args)

    seed_runs = [r for r in results if r["kind"] in ("ref", "seed") and r["status"] == "ok"]
    pairs = []
    for i in range(len(seed_runs)):
        for j in range(len(seed_runs)):
            if i != j:
                e = compare(seed_runs[j]["data"], seed_runs[i]["data"], args)
                e["pair"] = (seed_runs[i]["seed"], seed_runs[j]["seed"])
                pairs.append(e)
    if not pairs:
        sys.exit("no noise floor: give at least one extra seed (--seeds) whose run succeeds")
    floor = {m: {"mean": float(np.mean([p[m] for p in pairs])),
                 "median": float(np.median([p[m] for p in pairs])),
                 "max": float(np.max([p[m] for p in pairs])),
                 "min": float(np.min([p[m] for p in pairs]))} for m in METRICS}

    cand = [r for r in results if r["kind"] == "variant" and r["status"] == "ok"
            and not r.get("warnings")]
    idx = pareto([(r["cpu_s"], r["errors"]["e_curve"]) for r in cand])
    front_names = [cand[i]["name"] for i in idx]

    machine = machine_info()
    command = (f"nice -n {args.nice} /usr/bin/python3 "
               + " ".join(shlex.quote(a) for a in sys.argv))
    commit = git_commit(os.path.dirname(os.path.abspath(args.case)))
    title = args.title or (f"grainflow {base.get('name', os.path.basename(args.case))}: CPU time "
                           f"against pressure-curve error ({machine['cpu_model']}, "
                           f"{threads_label(args.threads).replace('one ', '1 ')})")
    ens_rows = ensemble(results, args) if args.ensemble else None
    make_plot(plot_path, results, floor, front_names, title, args.threads)
    write_report(table_path, args, results, floor, pairs, front_names, machine, command, args.case,
                 commit, plot_path, ens_rows)

    def clean(r):
        return {k: v for k, v in r.items() if k not in ("data",)}

    with open(json_path, "w") as fh:
        json.dump({"machine": machine, "command": command, "commit": commit,
                   "floor": floor, "seed_pairs": pairs, "pareto_front": front_names,
                   "ensemble": ens_rows,
                   "runs": [clean(r) for r in results]}, fh, indent=1, default=str)
    print(f"wrote {table_path}, {plot_path}, {json_path}")
    print("noise floor (mean / max over seed pairs): "
          + ", ".join(f"{m} {floor[m]['mean']:.3g} / {floor[m]['max']:.3g}" for m in METRICS))
    print("Pareto front: " + ", ".join(front_names))


if __name__ == "__main__":
    main()

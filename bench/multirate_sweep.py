#!/usr/bin/python3
"""Multi-rate against single-rate on a reduced clump silo.

Runs one case (default cases/small_clump.json: 1200 three-pebble grains + 120 dust disks) as
  - the single-rate reference: integration.multi_rate false, one global step h;
  - multi-rate with the same dust sub-step h and a grain step of N h for each N of --substeps
    (integration.time_step = N h, integration.substeps = N, integration.inner_substeps 1: one
    level of sub-steps, every dust contact at h);
  - the default multi-rate configuration with other fill seeds, for the noise floor;
  - with --nested (the default), the case's own multi-rate scheme: its grain step and the
    sub-step levels the engine derives (nested: dust on grains on a coarse level, dust against
    dust and walls on the inner one), with the same seeds;
  - with --fast-factors F1,F2,..., the case's scheme with integration.fast_safety_factor set to
    each (the dust's sub-steps at that fraction of each level's limit), with the same seeds;
and reports CPU seconds and the errors of bench/sweep.py (e_static, e_curve, e_T, d_por,
d_coord; definitions in its docstring) against the reference, as a markdown table and a plot.
h defaults to fast_safety_factor (0.25) x the dust's stable limit, read from `grainflow check`.
"""
import argparse
import copy
import json
import os
import re
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sweep  # noqa: E402  (RunData, compare, child_cpu, machine_info)


def fast_limit(exe, case_path):
    text = subprocess.run([exe, "check", case_path], capture_output=True, text=True,
                          check=True).stdout
    m = re.search(r"limit ([0-9.eE+-]+) s \(dust - dust contact\)", text)
    if not m:
        raise SystemExit("multirate_sweep: `grainflow check` printed no fast-class limit: is the "
                         "case multi-rate?\n" + text)
    return float(m.group(1))


def write_case(base, path, multi, time_step, substeps, seed, fast_factor=None):
    """substeps None: the case's own step and sub-step levels (multi-rate on), with
    fast_safety_factor set to fast_factor if given."""
    case = copy.deepcopy(base)
    integ = case.setdefault("integration", {})
    integ["multi_rate"] = multi
    if fast_factor is not None:
        integ["fast_safety_factor"] = fast_factor
    if substeps is not None:
        integ.pop("safety_factor", None)
        integ["time_step"] = f"{time_step!r} s"
    if multi and substeps is not None:
        integ["substeps"] = substeps
        integ["inner_substeps"] = 1  # the sweep's N counts sub-steps of h on one level
    case["stages"]["fill"]["seed"] = seed
    case.setdefault("output", {})["snapshot_interval"] = 0
    with open(path, "w") as fh:
        json.dump(case, fh, indent=2)


def levels(data):
    """The dust's sub-step scheme a run used: N (one level) or N x M, or 1 (single rate)."""
    m = data.summary.get("multi_rate")
    if not m:
        return "1"
    return f"{m['substeps']}" if m["inner_substeps"] == 1 else \
        f"{m['substeps']} x {m['inner_substeps']}"


def run(exe, case_path, out_dir):
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
    cpu0, wall0 = sweep.child_cpu(), time.time()
    proc = subprocess.run([exe, "run", case_path, "--out", out_dir, "--threads", "1", "--quiet",
                           "--no-pictures"], env=env, capture_output=True, text=True)
    cpu, wall = sweep.child_cpu() - cpu0, time.time() - wall0
    if proc.returncode != 0:
        return None, cpu, wall, proc.stderr.strip().splitlines()[-1:] or ["failed"]
    return sweep.RunData(out_dir), cpu, wall, []


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exe", required=True, help="the grainflow executable")
    ap.add_argument("--case", default="cases/small_clump.json")
    ap.add_argument("--substeps", default="5,10,20,40", help="grain step = N x dust sub-step")
    ap.add_argument("--default-substeps", type=int, default=20,
                    help="the configuration the seeds are run with")
    ap.add_argument("--seeds", default="2,3", help="extra fill seeds for the noise floor")
    ap.add_argument("--nested", action=argparse.BooleanOptionalAction, default=True,
                    help="also run the case's own scheme (nested sub-steps), with the seeds")
    ap.add_argument("--fast-factors", default="",
                    help="also the case's scheme at these fast_safety_factor values, with the seeds")
    ap.add_argument("--no-reference", action="store_true",
                    help="skip the single-rate reference and the N rows (errors then against the "
                    "first run)")
    ap.add_argument("--work", default="/tmp/multirate_sweep")
    ap.add_argument("--table", default=None)
    ap.add_argument("--plot", default=None)
    args = ap.parse_args(argv)
    for path, what in [(args.exe, "executable"), (args.case, "case")]:
        if not os.path.exists(path):
            raise SystemExit(f"multirate_sweep: no {what} at {path}")
    os.makedirs(os.path.join(args.work, "cases"), exist_ok=True)
    base = json.load(open(args.case))
    seed = base["stages"]["fill"].get("seed", 1)
    h = 0.25 * fast_limit(args.exe, args.case)
    counts = [int(x) for x in args.substeps.split(",") if x]
    seeds = [int(x) for x in args.seeds.split(",") if x]
    # Same metrics code as the time-step sweep.
    metric_args = argparse.Namespace(static_sections=list(range(1, 10)),
                                     curve_sections=[1, 3, 5, 7], smooth=0.1)
    factors = [float(x) for x in args.fast_factors.split(",") if x]
    jobs = []
    if not args.no_reference:
        jobs += [("single-rate (reference)", False, 1, seed, None)]
        jobs += [(f"multi-rate N = {n}", True, n, seed, None) for n in counts]
        if counts:
            jobs += [(f"multi-rate N = {args.default_substeps}, seed {s}", True,
                      args.default_substeps, s, None) for s in seeds]
    if args.nested:
        jobs += [("case's scheme (nested)" + (f", seed {s}" if s != seed else ""), True, None, s,
                  None) for s in [seed] + seeds]
    jobs += [(f"fast_safety_factor {f:g}" + (f", seed {s}" if s != seed else ""), True, None, s, f)
             for f in factors for s in [seed] + seeds]
    rows, ref = [], None
    for name, multi, n, s, f in jobs:
        tag = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
        case_path = os.path.join(args.work, "cases", tag + ".json")
        write_case(base, case_path, multi, n * h if n else None, n, s, f)
        data, cpu, wall, err = run(args.exe, case_path, os.path.join(args.work, tag))
        print(f"{name}: cpu {cpu:.1f} s, wall {wall:.1f} s {' '.join(err)}", flush=True)
        if ref is None:
            ref = data
        dt = n * h if n else (data.summary["time_step"] if data else float("nan"))
        rows.append(dict(name=name, n=n, dt=dt, cpu=cpu, wall=wall, data=data, error=err, seed=s))
    lines = [f"# Multi-rate against single-rate: {os.path.basename(args.case)}", "",
             "Machine: nproc {nproc}, {cpu_model}, {date}; ".format(**sweep.machine_info()) +
             f"command: `{' '.join(sys.argv)}`.",
             f"Dust sub-step h = {h:.4g} s (0.25 x the dust-dust limit) in the N rows; grain step "
             "N h. The nested rows keep the case's grain step and the engine's derived sub-step "
             "levels. CPU s of the child (one thread). Errors against the "
             + ("first row" if args.no_reference else "single-rate reference") +
             " (bench/sweep.py's definitions); the seed rows are the default configuration with "
             "other fills: differences at their level are not resolved by this case.", "",
             "| run | grain step (s) | dust sub-steps | steps | CPU s | speed-up | e_static | "
             "e_curve | e_T | d_por | d_coord | discharge time (s) | settled | warnings |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d = r["data"]
        if d is None:
            lines.append(f"| {r['name']} | {r['dt']:.3g} | | | {r['cpu']:.1f} | | | | | | | | | "
                         f"failed: {' '.join(r['error'])} |")
            continue
        e = sweep.compare(d, ref, metric_args) if d is not ref else {}
        checks = d.summary["checks"]
        lines.append(
            f"| {r['name']} | {r['dt']:.3g} | {levels(d)} | {d.summary['steps']} | {r['cpu']:.1f} | "
            f"{rows[0]['cpu'] / r['cpu']:.1f} | {e.get('e_static', 0):.3f} | "
            f"{e.get('e_curve', 0):.3f} | {e.get('e_T', 0):.3f} | {e.get('d_por', 0):.4f} | "
            f"{e.get('d_coord', 0):.3f} | {d.discharge_time:.3f} | "
            f"{'yes' if d.summary['settle_converged'] else 'NO'} | "
            f"lost {checks['lost_bodies']}, kinematic {checks['kinematic_warnings']}, "
            f"skin overruns {checks.get('skin_overruns', 0)} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.table:
        with open(args.table, "w") as fh:
            fh.write(text)
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 4))
        for r in rows[1:]:
            if r["data"] is None:
                continue
            e = sweep.compare(r["data"], ref, metric_args)
            colour = "C2" if "nested" in r["name"] else ("0.5" if "seed" in r["name"] else "C0")
            ax.plot(r["cpu"], e["e_curve"], "o" if "seed" not in r["name"] else "x", color=colour)
            ax.annotate(r["name"].replace("multi-rate ", ""), (r["cpu"], e["e_curve"]),
                        fontsize=7)
        ax.axvline(rows[0]["cpu"], color="C3", ls="--",
                   label="first row" if args.no_reference else "single-rate reference")
        ax.set_xlabel("CPU s (one thread)")
        ax.set_ylabel("e_curve against the reference")
        ax.set_title("Multi-rate dust: speed against error")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""Plots of a silo run: plot.py OUTDIR (run with /usr/bin/python3; matplotlib, Agg backend).

Reads
  OUTDIR/pressure.csv    time,left_1..left_N,right_1..right_N      (s, Pa)     required
  OUTDIR/discharge.csv   time,bodies_in_silo,mass_in_silo,discharged_mass,mass_flow_rate
                         (s, -, kg/m, kg/m, kg/s/m)                            required
  OUTDIR/summary.json    discharge_start_time, paper peaks (Table 3), static_pressure with
                         Janssen's curve                                       optional
and writes OUTDIR/pictures/
  pressure_monitor_points.png  monitor points 1, 3, 5, 7 (mean of left_k and right_k) against
                               the time since the outlet opened, the paper's Table 3 peaks as
                               dashed (simulation) and dotted (test) lines in the same colour,
                               and our own peak marked (as Feng & Yuan 2019, Figs. 11 and 12)
  pressure_all_sections.png    every section of each wall against time
  static_pressure_profile.png  static wall pressure against height, with Janssen's curve
  discharge_curve.png          mass in the silo and the mass flow rate against time

Exit code 3: matplotlib or numpy cannot be imported. Missing optional inputs are skipped with a
message. A missing, malformed or empty CSV is an
error: its plots are skipped, the others are still drawn, and the exit code is 2. A plot that
fails on odd data is reported and skipped (exit code 1); 0 means every plot was written.
"""
import csv
import json
import math
import os
import sys

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: E402
    import numpy as np  # noqa: E402
except ImportError as _exc:  # grainflow plot turns exit code 3 into "install python3-matplotlib"
    print(f"plot.py: cannot import matplotlib/numpy ({_exc})", file=sys.stderr)
    sys.exit(3)

MONITOR_POINTS = (1, 3, 5, 7)
COLOURS = {1: "#1f77b4", 3: "#d62728", 5: "#2ca02c", 7: "#9467bd"}
DISCHARGE_COLUMNS = ["time", "bodies_in_silo", "mass_in_silo", "discharged_mass",
                     "mass_flow_rate"]


class InputError(Exception):
    pass


def note(message):
    print(f"plot.py: {message}", file=sys.stderr)


def read_csv(path):
    """Returns (header, 2D float array); raises InputError with a clear message."""
    if not os.path.isfile(path):
        raise InputError(f"{path} not found")
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"{path} is empty (no header)")
    header = [c.strip() for c in rows[0]]
    data = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"{path}:{line}: {len(row)} columns, the header has {len(header)}")
        try:
            data.append([float(c) if c.strip() else math.nan for c in row])
        except ValueError as exc:
            raise InputError(f"{path}:{line}: {exc}") from None
    if not data:
        raise InputError(f"{path} has a header but no data rows")
    return header, np.array(data, dtype=float)


def read_pressure(path):
    header, data = read_csv(path)
    if not header or header[0] != "time":
        raise InputError(f"{path}: the first column must be 'time', not {header[:1]}")
    left = [h for h in header if h.startswith("left_")]
    right = [h for h in header if h.startswith("right_")]
    n = len(left)
    expected = ["time"] + [f"left_{k}" for k in range(1, n + 1)] + \
        [f"right_{k}" for k in range(1, n + 1)]
    if n == 0 or header != expected:
        raise InputError(f"{path}: header must be time,left_1..left_N,right_1..right_N "
                         f"(got {','.join(header[:4])}{',...' if len(header) > 4 else ''}; "
                         f"{len(left)} left and {len(right)} right columns)")
    return {"time": data[:, 0], "left": data[:, 1:1 + n], "right": data[:, 1 + n:1 + 2 * n],
            "sections": n}


def read_discharge(path):
    header, data = read_csv(path)
    missing = [c for c in DISCHARGE_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} "
                         f"(header: {','.join(header)})")
    return {c: data[:, header.index(c)] for c in DISCHARGE_COLUMNS}


def read_summary(path):
    if not os.path.isfile(path):
        note(f"{path} not found: no paper values, no static profile, times are absolute")
        return {}
    try:
        with open(path) as f:
            summary = json.load(f)
    except (OSError, ValueError) as exc:
        note(f"cannot read {path} ({exc}): ignoring it")
        return {}
    if not isinstance(summary, dict):
        note(f"{path} is not a JSON object: ignoring it")
        return {}
    return summary


def as_number(value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def paper_peaks(summary):
    """Table 3 peaks as {'simulation': {k: Pa}, 'test': {k: Pa}}.

    Accepts "paper": {"peak_pressure": {"1": Pa}, "peak_pressure_test": {"1": Pa}} and the
    comparison form "paper": {"peak_pressure": {"1": {"paper_simulation": Pa, "test": Pa}},
    "values": {...}} that the run writes.
    """
    paper = summary.get("paper")
    out = {"simulation": {}, "test": {}}
    if not isinstance(paper, dict):
        return out
    sources = [paper]
    if isinstance(paper.get("values"), dict):
        sources.append(paper["values"])
    for src in sources:
        for key, kind in (("peak_pressure", "simulation"), ("peak_pressure_test", "test")):
            table = src.get(key)
            if not isinstance(table, dict):
                continue
            for point, value in table.items():
                try:
                    k = int(point)
                except ValueError:
                    continue
                if isinstance(value, dict):  # comparison form
                    sim, test = as_number(value.get("paper_simulation")), \
                        as_number(value.get("test"))
                    if sim is not None:
                        out["simulation"].setdefault(k, sim)
                    if test is not None:
                        out["test"].setdefault(k, test)
                elif as_number(value) is not None:
                    out[kind].setdefault(k, as_number(value))
    return out


EXTRA_FORMAT = None  # "svg" or "pdf": also written beside every PNG (--format)


def finish(fig, path):
    fig.savefig(path, dpi=150)
    print(f"plot.py: wrote {path}")
    if EXTRA_FORMAT:
        vector = os.path.splitext(path)[0] + "." + EXTRA_FORMAT
        fig.savefig(vector)
        print(f"plot.py: wrote {vector}")
    plt.close(fig)


def monitor_peaks(p, t0, summary_points=None):
    """Per monitor point: (static, peak, peak time). The static value is the summary's (the mean
    of the last windows before the outlet opened), or else the last window before it; the peak
    is the largest window after the opening (output.pressure_interval, 10 ms by default)."""
    time = p["time"] - t0
    monitor = 0.5 * (p["left"] + p["right"])
    before, after = time <= 0.0, time > 0.0
    out = {}
    for k in MONITOR_POINTS:
        if k > p["sections"]:
            continue
        y = monitor[:, k - 1]
        static = as_number((summary_points or {}).get(str(k), {}).get("static"))
        if static is None:
            static = float(y[before][-1]) if before.any() else math.nan
        if after.any() and np.isfinite(y[after]).any():
            i = int(np.nanargmax(y[after]))
            out[k] = (static, float(y[after][i]), float(time[after][i]))
        else:
            out[k] = (static, math.nan, math.nan)
    return out


def plot_monitor_points(p, t0, peaks, path, summary_points=None):
    time = p["time"] - t0
    monitor = 0.5 * (p["left"] + p["right"])
    after = time >= 0.0
    if not after.any():
        note("no pressure rows after the outlet opened: plotting the whole record")
        after = np.ones_like(time, dtype=bool)
    fig, ax = plt.subplots(figsize=(9, 6.6), constrained_layout=True)
    ours = monitor_peaks(p, t0, summary_points)
    drew_sim = drew_test = False
    for k in MONITOR_POINTS:
        if k > p["sections"]:
            note(f"monitor point {k} skipped: pressure.csv has {p['sections']} sections")
            continue
        c = COLOURS[k]
        y = monitor[after, k - 1] / 1e3
        static, peak, peak_time = ours[k]
        parts = []
        if math.isfinite(static):
            ax.plot(0.0, static / 1e3, "s", color=c, ms=5, mec="white", mew=0.8, zorder=5)
            parts.append(f"static {static / 1e3:.3g}")
        if math.isfinite(peak):
            ax.plot(peak_time, peak / 1e3, "o", color=c, ms=6, mec="white", mew=0.8, zorder=5)
            ratio = f", x{peak / static:.2f}" if math.isfinite(static) and static > 0 else ""
            parts.append(f"peak {peak / 1e3:.3g} at {peak_time:.2g} s{ratio}")
        if k in peaks["simulation"]:
            parts.append(f"paper {peaks['simulation'][k] / 1e3:.3g}")
        if k in peaks["test"]:
            parts.append(f"test {peaks['test'][k] / 1e3:.3g}")
        label = f"point {k}" + (" (" + ", ".join(parts) + " kPa)" if parts else "")
        ax.plot(time[after], y, color=c, lw=1.2, label=label)
        if k in peaks["simulation"]:
            ax.axhline(peaks["simulation"][k] / 1e3, color=c, ls="--", lw=1.0, alpha=0.9)
            drew_sim = True
        if k in peaks["test"]:
            ax.axhline(peaks["test"][k] / 1e3, color=c, ls=":", lw=1.4, alpha=0.9)
            drew_test = True
    handles, labels = ax.get_legend_handles_labels()
    from matplotlib.lines import Line2D
    handles.append(Line2D([], [], color="0.3", marker="s", ls="none", ms=5, mec="white"))
    labels.append("static: just before the opening (summary.json)")
    handles.append(Line2D([], [], color="0.3", marker="o", ls="none", ms=6, mec="white"))
    labels.append("peak: the largest window after the opening (x its ratio to the static)")
    if drew_sim:
        handles.append(Line2D([], [], color="0.3", ls="--"))
        labels.append("peak, the paper's simulation (Table 3)")
    if drew_test:
        handles.append(Line2D([], [], color="0.3", ls=":", lw=1.4))
        labels.append("peak, the paper's test (Table 3)")
    ax.legend(handles, labels, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12),
              ncol=2, frameon=False)
    if not drew_sim and not drew_test:
        ax.text(0.99, 0.98, "no paper values for this case (Table 3 is for the paper cases)",
                transform=ax.transAxes, ha="right", va="top", fontsize=8, color="0.35")
    window = float(np.median(np.diff(p["time"]))) if len(p["time"]) > 1 else math.nan
    ax.set_xlabel("time since the outlet opened (s)")
    ax.set_ylabel("wall normal pressure (kPa)")
    ax.set_title("Wall pressure at the monitor points during discharge\n"
                 f"(mean of the left and right walls, {window * 1e3:.3g} ms windows)", fontsize=11)
    ax.set_xlim(left=-0.02 * float(np.nanmax(time[after])))
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    finish(fig, path)


def pressure_axis_limit(p):
    """Upper limit (kPa) of a pressure axis shared by both walls: 5 % above the larger wall's
    largest value, so that neither wall is clipped."""
    values = np.concatenate([p["left"].ravel(), p["right"].ravel()]) / 1e3
    values = values[np.isfinite(values)]
    top = float(values.max()) if values.size else 0.0
    return 1.05 * top if top > 0.0 else 1.0


def plot_all_sections(p, t0, have_t0, path):
    time = p["time"] - t0
    n = p["sections"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True, constrained_layout=True)
    cmap = plt.get_cmap("viridis")
    for ax, side in zip(axes, ("left", "right")):
        for k in range(1, n + 1):
            # viridis up to 0.9: its last yellow is hard to see on white
            ax.plot(time, p[side][:, k - 1] / 1e3, color=cmap(0.9 * (k - 1) / max(1, n - 1)),
                    lw=0.9, label=f"{k}")
        if have_t0 and time.min() < 0.0 < time.max():
            ax.axvline(0.0, color="0.3", ls="--", lw=0.8)
            ax.text(0.0, 1.0, " outlet opens", transform=ax.get_xaxis_transform(),
                    ha="left", va="top", fontsize=8, color="0.3")
        ax.set_title(f"{side} wall", fontsize=11)
        ax.set_xlabel("time since the outlet opened (s)" if have_t0 else "time (s)")
        ax.grid(alpha=0.3)
    # Set once both walls are drawn: a limit set after the first panel freezes the shared axis
    # at that wall's maximum.
    axes[0].set_ylim(0.0, pressure_axis_limit(p))
    axes[0].set_ylabel("wall normal pressure (kPa)")
    axes[1].legend(fontsize=7, ncol=2, loc="upper right", title="section (1 = lowest)",
                   title_fontsize=7)
    fig.suptitle("Wall pressure of every section", fontsize=12)
    finish(fig, path)


def plot_static_profile(summary, path):
    sp = summary.get("static_pressure")
    if not isinstance(sp, dict):
        note("summary.json has no static_pressure: static_pressure_profile.png skipped")
        return
    h = sp.get("section_centre_height")
    pr = sp.get("pressure")
    if isinstance(pr, dict):  # tolerate {"left": [...], "right": [...]}
        parts = [np.asarray(v, dtype=float) for v in pr.values() if isinstance(v, list)]
        pr = np.mean(parts, axis=0).tolist() if parts else None
    if not isinstance(h, list) or not isinstance(pr, list) or len(h) != len(pr) or not h:
        note("static_pressure has no matching section_centre_height/pressure lists: "
             "static_pressure_profile.png skipped")
        return
    h = np.asarray(h, dtype=float)
    pr = np.asarray(pr, dtype=float)
    fig, ax = plt.subplots(figsize=(6, 6.5), constrained_layout=True)
    ax.plot(pr / 1e3, h, "o-", color="#1f77b4", lw=1.2, ms=6, label="this run (section means)")
    # Janssen's curve fitted twice: with the friction the walls mobilised at the opening (the
    # pack's own state: solid) and with the case's nominal wall friction (dashed).
    drew = False
    for key, colour, style, what in (("janssen_mobilised", "#d62728", "-", "mobilised"),
                                     ("janssen", "#7f7f7f", "--", "nominal")):
        janssen = sp.get(key)
        if not (isinstance(janssen, dict) and isinstance(janssen.get("height"), list) and
                isinstance(janssen.get("pressure"), list) and janssen["height"]):
            continue
        k = as_number(janssen.get("K"))
        mu = as_number(janssen.get("wall_friction"))
        p_inf = as_number(janssen.get("p_infinity"))
        label = "Janssen"
        if k is not None:
            label += f", K = {k:.2f} fitted"
        if mu is not None and what == "mobilised":
            label += rf" with the mobilised $\tau_w/p_w$ = {mu:.2f}"
        elif mu is not None:
            label += rf" with the nominal $\mu_w$ = {mu:.2f}"
        ax.plot(np.asarray(janssen["pressure"], dtype=float) / 1e3,
                np.asarray(janssen["height"], dtype=float), style, color=colour, lw=1.4,
                label=label)
        if p_inf is not None and what == "nominal":
            ax.axvline(p_inf / 1e3, color=colour, ls=":", lw=1.0,
                       label=rf"$p_\infty = \gamma R / \mu_w$ = {p_inf / 1e3:.3g} kPa (nominal $\mu_w$)")
        drew = True
    if not drew:
        note("static_pressure has no Janssen curve: drawn without it")
    storage = summary.get("static", {}).get("storage_height") \
        if isinstance(summary.get("static"), dict) else None
    if as_number(storage) is not None:
        ax.axhline(float(storage), color="0.4", ls="--", lw=0.8,
                   label=f"fill surface ({float(storage):.3g} m)")
    ax.set_xlabel("static wall normal pressure (kPa)")
    ax.set_ylabel("height above the hopper transition (m)")
    ax.set_title("Static wall pressure before discharge", fontsize=11)
    ax.set_xlim(left=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper right")
    finish(fig, path)


def plot_discharge(d, t0, have_t0, path, summary=None):
    time = d["time"] - t0
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    a1.plot(time, d["mass_in_silo"], color="#1f77b4", lw=1.4, label="mass in the silo")
    a1.plot(time, d["discharged_mass"], color="#ff7f0e", lw=1.2, ls="--",
            label="discharged mass")
    a1.set_ylabel("mass (kg per m thickness)")
    a1.set_ylim(bottom=0.0)
    a1.grid(alpha=0.3)
    a1.legend(fontsize=9)
    a1.set_title("Discharge", fontsize=11)
    a2.plot(time, d["mass_flow_rate"], color="#2ca02c", lw=1.0, label="mass flow rate")
    # The steady rate, between 20 % and 80 % of the discharged mass (summary.json
    # discharge.steady_flow_rate has the same definition), and the mean over the discharge.
    m = d["discharged_mass"]
    total = np.nanmax(m) if np.isfinite(m).any() else 0.0
    if total > 0.0:
        lo, hi = np.searchsorted(m, 0.2 * total), np.searchsorted(m, 0.8 * total)
        if 0 <= lo < hi < len(m) and time[hi] > time[lo]:
            rate = (m[hi] - m[lo]) / (time[hi] - time[lo])
            a2.hlines(rate, time[lo], time[hi], color="k", lw=1.5, ls="--",
                      label=f"steady rate, 20-80 % of the mass out: {rate:.3g} kg/s/m")
    mean = as_number((summary.get("discharge") or {}).get("mean_flow_rate")) if summary else None
    if mean is not None and mean > 0.0:
        a2.axhline(mean, color="0.5", lw=1.0, ls=":",
                   label=f"mean rate, mass out / discharge time: {mean:.3g} kg/s/m")
    a2.set_ylabel("mass flow rate (kg/s per m thickness)")
    a2.set_xlabel("time since the outlet opened (s)" if have_t0 else "time (s)")
    a2.set_ylim(bottom=0.0)
    a2.grid(alpha=0.3)
    a2.legend(fontsize=9)
    for ax in (a1, a2):
        if have_t0 and time.min() < 0.0 < time.max():
            ax.axvline(0.0, color="0.3", ls=":", lw=0.8)
    finish(fig, path)


def plot_wall_load(w, t0, have_t0, path):
    """The walls' share of the weight and the mobilised wall friction against time."""
    time = w["time"] - t0
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    a1.plot(time, w["cylinder_share"], color="#1f77b4", lw=1.2, label="cylinder walls")
    a1.plot(time, w["hopper_share"], color="#ff7f0e", lw=1.2, label="hopper walls")
    a1.plot(time, w["outlet_share"], color="#2ca02c", lw=1.0, label="outlet plate")
    a1.set_ylabel("share of the weight in the silo")
    a1.set_ylim(-0.05, 1.05)
    a1.grid(alpha=0.3)
    a1.legend(fontsize=9)
    a1.set_title("What the walls carry", fontsize=11)
    a2.plot(time, w["mobilised_friction"], color="#1f77b4", lw=1.2,
            label=r"mobilised friction $\Sigma|F_t| / \Sigma F_n$ (cylinder contacts)")
    a2.plot(time, w["shear_to_normal"], color="#9467bd", lw=1.0,
            label=r"$\tau_w / p_w$ (cylinder walls' net forces)")
    a2.plot(time, w["sliding_share"], color="#d62728", lw=0.9, ls="--",
            label="share of cylinder wall contacts sliding")
    a2.set_ylabel("ratio")
    a2.set_ylim(bottom=0.0)
    a2.set_xlabel("time since the outlet opened (s)" if have_t0 else "time (s)")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8.5)
    for ax in (a1, a2):
        if have_t0 and time.min() < 0.0 < time.max():
            ax.axvline(0.0, color="0.3", ls=":", lw=0.8)
    finish(fig, path)


WALL_LOAD_COLUMNS = ["time", "cylinder_share", "hopper_share", "outlet_share",
                     "mobilised_friction", "shear_to_normal", "sliding_share"]


def main(argv):
    global EXTRA_FORMAT
    if len(argv) == 4 and argv[2] == "--format" and argv[3] in ("png", "svg", "pdf"):
        EXTRA_FORMAT = None if argv[3] == "png" else argv[3]
        argv = argv[:2]
    if len(argv) != 2 or argv[1] in ("-h", "--help"):
        print("usage: plot.py OUTDIR [--format svg|pdf]  (reads pressure.csv, discharge.csv, "
              "summary.json; writes OUTDIR/pictures/*.png, and *.svg or *.pdf beside them)",
              file=sys.stderr)
        return 2
    out = argv[1]
    if not os.path.isdir(out):
        note(f"{out} is not a directory")
        return 2
    pictures = os.path.join(out, "pictures")
    os.makedirs(pictures, exist_ok=True)
    summary = read_summary(os.path.join(out, "summary.json"))
    t0 = as_number(summary.get("discharge_start_time"))
    have_t0 = t0 is not None
    if not have_t0:
        if summary:
            note("summary.json has no discharge_start_time: times are absolute")
        t0 = 0.0
    peaks = paper_peaks(summary)  # none for a case without paper values: the figure says so

    status = 0

    def draw(function, *args):
        # One plot failing (odd data) must not cost the others; it makes the exit code 1.
        nonlocal status
        try:
            function(*args)
        except Exception as exc:  # noqa: BLE001
            plt.close("all")
            note(f"error: {function.__name__} failed: {type(exc).__name__}: {exc}")
            status = max(status, 1)

    try:
        p = read_pressure(os.path.join(out, "pressure.csv"))
    except InputError as exc:
        note(f"error: {exc}; pressure plots skipped")
        status = 2
    else:
        points = summary.get("monitor_points") if isinstance(summary.get("monitor_points"), dict) \
            else None
        draw(plot_monitor_points, p, t0, peaks,
             os.path.join(pictures, "pressure_monitor_points.png"), points)
        draw(plot_all_sections, p, t0, have_t0,
             os.path.join(pictures, "pressure_all_sections.png"))
    draw(plot_static_profile, summary, os.path.join(pictures, "static_pressure_profile.png"))
    try:
        d = read_discharge(os.path.join(out, "discharge.csv"))
    except InputError as exc:
        note(f"error: {exc}; discharge plot skipped")
        status = 2
    else:
        draw(plot_discharge, d, t0, have_t0, os.path.join(pictures, "discharge_curve.png"),
             summary)
    wall_load = os.path.join(out, "wall_load.csv")
    if os.path.isfile(wall_load):
        try:
            header, data = read_csv(wall_load)
            missing = [c for c in WALL_LOAD_COLUMNS if c not in header]
            if missing:
                raise InputError(f"{wall_load}: missing column(s) {', '.join(missing)}")
            w = {c: data[:, header.index(c)] for c in WALL_LOAD_COLUMNS}
        except InputError as exc:
            note(f"error: {exc}; wall load plot skipped")
            status = 2
        else:
            draw(plot_wall_load, w, t0, have_t0, os.path.join(pictures, "wall_load.png"))
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv))

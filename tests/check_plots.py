#!/usr/bin/python3
"""Checks of io/plot.py's figures on made-up data (CTest: plots).

- pressure_all_sections: the shared pressure axis holds both walls' largest value, whichever
  wall it is on (the limit must not freeze at the first panel's).
- pressure_monitor_points: the peak is the largest window after the opening, the static value
  the summary's; a case without paper values says so in the figure.
- static_pressure_profile: the legend says that K is fitted, and with which wall friction.
Exit 0 when every check passes; each failure is printed.
"""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "io"))

import numpy as np  # noqa: E402
import plot  # noqa: E402

failures = []


def check(condition, what):
    if not condition:
        failures.append(what)
        print(f"FAILED: {what}")


captured = []
plot.finish = lambda fig, path: captured.append(fig)  # keep the figure instead of writing it

# Two walls of 3 sections; the right wall's section 1 reaches 4.1 kPa, the left only 2.6 kPa.
time = np.linspace(-0.5, 2.0, 251)
left = np.zeros((time.size, 3))
right = np.zeros((time.size, 3))
left[:, 0] = 2600.0 * np.exp(-np.maximum(time, 0.0))
right[:, 0] = 1000.0 + 3100.0 * (time > 0.5) * (time < 0.6)
left[:, 1] = right[:, 1] = 500.0
p = {"time": time, "left": left, "right": right, "sections": 3}

check(plot.pressure_axis_limit(p) >= 4.1, "pressure_axis_limit holds the right wall's 4.1 kPa")
plot.plot_all_sections(p, 0.0, True, "unused.png")
fig = captured.pop()
tops = [ax.get_ylim()[1] for ax in fig.axes[:2]]
check(all(top >= 4.1 for top in tops), f"both panels' top {tops} >= 4.1 kPa (the right wall)")

peaks = plot.monitor_peaks(p, 0.0, {"1": {"static": 2600.0}})
static, peak, at = peaks[1]
mean = 0.5 * (left[:, 0] + right[:, 0])
expected = mean[time > 0.0].max()  # the walls' mean: about 2830 Pa at 0.51 s
check(static == 2600.0, "the static value is the summary's")
check(abs(peak - expected) < 1e-9 and 0.5 < at < 0.6 and expected > mean[time <= 0.0].max(),
      f"the peak is the largest window after the opening (got {peak} Pa at {at} s)")
plot.plot_monitor_points(p, 0.0, {"simulation": {}, "test": {}}, "unused.png",
                         {"1": {"static": 2600.0}})
fig = captured.pop()
texts = [t.get_text() for t in fig.axes[0].texts]
check(any("no paper values" in t for t in texts), f"a case without paper values says so: {texts}")

summary = {"static": {"storage_height": 0.3},
           "static_pressure": {
               "section_centre_height": [0.05, 0.15, 0.25], "pressure": [900.0, 700.0, 300.0],
               "janssen": {"K": 1.4, "wall_friction": 0.62, "p_infinity": 800.0,
                           "height": [0.0, 0.3], "pressure": [850.0, 0.0]},
               "janssen_mobilised": {"K": 0.6, "wall_friction": 0.21, "p_infinity": 2400.0,
                                     "height": [0.0, 0.3], "pressure": [950.0, 0.0]}}}
plot.plot_static_profile(summary, "unused.png")
fig = captured.pop()
labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
check(any("K = 0.60 fitted" in t and "mobilised" in t and "0.21" in t for t in labels),
      f"the legend names the mobilised fit: {labels}")
check(any("K = 1.40 fitted" in t and "nominal" in t and "0.62" in t for t in labels),
      f"the legend names the nominal fit: {labels}")

print("check_plots.py: " + ("all checks passed" if not failures else f"{len(failures)} failed"))
sys.exit(1 if failures else 0)

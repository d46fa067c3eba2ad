#!/usr/bin/env python3
"""Paper-like figures from any flockd flight recording (recording.path).

    python3 scripts/plot_flight.py RECORDING.csv --out PREFIX [--report REPORT.json]
                                  [--title TEXT] [--keep-out 0.6] [--d-min 0.5]
                                  [--whole-flight] [--summary FILE.json]

writes, as PNG and SVG:

  PREFIX-zenithal   the x-y (zenithal) view: every drone's measured path coloured by its
                    speed ||P_i^W'|| while the VC flies its trajectory (take-off, assembly
                    and landing in thin grey), the VC's path dashed, and the formation drawn
                    at the start, middle and end of the trajectory (as the paper's Figs. 4,
                    6, 10, 12).
  PREFIX-speed      each drone's speed ||P_i^W'|| (solid), its speed relative to the VC
                    ||P_i^VC'|| (dotted) and the VC's speed ||P_VC^W'|| (thick yellow), over
                    the trajectory (as the paper's Figs. 5, 7, 9, 11); --whole-flight plots
                    from take-off to landing.
  PREFIX-reshape    only for a flight in which a drone was lost: the drones at the fault,
                    when the loss was detected and when the reshape was complete, the
                    lost drone and the keep-out circle around its last known position, in
                    the world frame and in the VC frame (as the paper's Fig. 8).

The recording's columns (daemon/recorder.hpp):

    t,who,state,role,link,x,y,z,yaw,vx,vy,vz,px,py,pz,pvx,pvy,pvz

who = "vc" (x.. the VC's pose and velocity, state the mission state) or a drone's name (x..
its reference, p.. its measured position and velocity, empty when unknown). The velocity
relative to the VC is computed from the recording exactly as flockd's alignment metric:
R^T (v_i - v_VC - w x (p_i - p_VC)), R = Rz(yaw_VC), w = (0, 0, d yaw_VC / dt).

The fault time is not in the recording: with --report (the run's report, or an aggregate
of --runs, whose first run is used) the reshape's fault, detection and completion times are
the report's; without it, detection is when the drone's role became "lost", the fault is
estimated as its first DEGRADED tick minus health.degraded_after_s (--degraded-after,
default 0.1 s), and completion as the first tick after detection at which every member's
reference is at rest in the VC frame.

Needs numpy and matplotlib (Debian: python3-numpy, python3-matplotlib; scripts/install-deps).
"""

import argparse
import csv
import json
import math
import sys

try:
    import numpy as np

    import matplotlib
except ImportError as e:  # pragma: no cover
    sys.exit(f"plot_flight: {e.name} is missing: it needs numpy and matplotlib (Debian: apt-get "
             f"install python3-numpy python3-matplotlib, or scripts/install-deps); this is "
             f"{sys.executable}, try /usr/bin/python3")

matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "flockd"  # the same recording gives the same SVG
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402
from mpl_toolkits.axes_grid1 import make_axes_locatable  # noqa: E402

AIRBORNE_ROLES = ("member", "solo")


# ---- reading ---------------------------------------------------------------------------


class Flight:
    """The recording as arrays: one row per tick for the VC, and per drone."""

    def __init__(self, path):
        cols = "x y z yaw vx vy vz px py pz pvx pvy pvz".split()
        vc = {"t": [], "state": []}
        for c in cols[:7]:
            vc[c] = []
        drones = {}
        order = []
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            missing = {"t", "who", "state", "role", "link", *cols} - set(reader.fieldnames or [])
            if missing:
                sys.exit(f"plot_flight: {path}: not a flockd recording (missing {sorted(missing)})")
            tick = -1
            for r in reader:
                who = r["who"]
                if who == "vc":
                    tick += 1
                    vc["t"].append(float(r["t"]))
                    vc["state"].append(r["state"])
                    for c in cols[:7]:
                        vc[c].append(float(r[c]))
                    continue
                if tick < 0:
                    continue
                d = drones.get(who)
                if d is None:
                    d = {"tick": [], "role": [], "link": []}
                    for c in cols:
                        d[c] = []
                    drones[who] = d
                    order.append(who)
                d["tick"].append(tick)
                d["role"].append(r["role"])
                d["link"].append(r["link"])
                for c in cols:
                    v = r[c]
                    d[c].append(float(v) if v != "" else math.nan)
        if not vc["t"]:
            sys.exit(f"plot_flight: {path}: no VC rows")
        self.path = path
        self.t = np.array(vc["t"])
        n = len(self.t)
        self.state = np.array(vc["state"], dtype=object)
        self.vc_p = np.column_stack([vc["x"], vc["y"], vc["z"]])
        self.vc_v = np.column_stack([vc["vx"], vc["vy"], vc["vz"]])
        self.vc_yaw = np.unwrap(np.array(vc["yaw"]))
        self.vc_w = np.gradient(self.vc_yaw, self.t) if n > 1 else np.zeros(n)
        self.names = order
        self.d = {}
        for name in order:
            src = drones[name]
            # Align on the VC's ticks (every tick has one row per drone; be tolerant anyway).
            idx = np.array(src["tick"])
            role = np.full(n, "", dtype=object)
            link = np.full(n, "", dtype=object)
            role[idx] = src["role"]
            link[idx] = src["link"]
            arr = {}
            for c in cols:
                a = np.full(n, math.nan)
                a[idx] = src[c]
                arr[c] = a
            self.d[name] = {
                "role": role,
                "link": link,
                "ref": np.column_stack([arr["x"], arr["y"], arr["z"]]),
                "ref_v": np.column_stack([arr["vx"], arr["vy"], arr["vz"]]),
                "p": np.column_stack([arr["px"], arr["py"], arr["pz"]]),
                "v": np.column_stack([arr["pvx"], arr["pvy"], arr["pvz"]]),
            }

    # Velocity relative to the VC frame, R^T (v - v_VC - w x (p - p_VC)), at every tick: p and
    # v are whole columns (one row per tick).
    def relative_velocity(self, p, v):
        r = p - self.vc_p
        w_cross_r = np.column_stack([-self.vc_w * r[:, 1], self.vc_w * r[:, 0], np.zeros(len(r))])
        u = v - self.vc_v - w_cross_r
        c, s = np.cos(self.vc_yaw), np.sin(self.vc_yaw)
        return np.column_stack([c * u[:, 0] + s * u[:, 1], -s * u[:, 0] + c * u[:, 1], u[:, 2]])

    def in_vc_frame(self, p, k):
        r = p - self.vc_p[k]
        c, s = math.cos(self.vc_yaw[k]), math.sin(self.vc_yaw[k])
        return np.array([c * r[0] + s * r[1], -s * r[0] + c * r[1], r[2]])

    def flying(self):
        k = np.nonzero(self.state == "flying")[0]
        return (int(k[0]), int(k[-1])) if len(k) else None

    def airborne_span(self):
        k = [i for i, s in enumerate(self.state) if s not in ("connecting", "ready", "landed", "idle")]
        return (k[0], k[-1]) if k else (0, len(self.t) - 1)

    def index(self, t):
        return int(min(max(np.searchsorted(self.t, t - 1e-9), 0), len(self.t) - 1))

    def members(self, k):
        return [n for n in self.names if self.d[n]["role"][k] == "member"]


# ---- helpers ---------------------------------------------------------------------------


def colours(n):
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    return [cmap(i % cmap.N) for i in range(n)]


def hull(points):
    """Convex hull of 2D points (monotone chain), counter-clockwise; 1 or 2 points as is."""
    pts = sorted(set(map(tuple, np.round(points, 6))))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-9:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-9:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def draw_shape(ax, xy, colour, alpha=0.18, lw=1.6, ls="-", zorder=3, label=None):
    h = hull(xy)
    if len(h) >= 3:
        ax.fill(h[:, 0], h[:, 1], color=colour, alpha=alpha, zorder=zorder, lw=0)
        closed = np.vstack([h, h[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color=colour, lw=lw, ls=ls, zorder=zorder + 0.1, label=label)
    elif len(h) == 2:
        ax.plot(h[:, 0], h[:, 1], color=colour, lw=lw + 1.0, ls=ls, zorder=zorder + 0.1, label=label)


def save(fig, prefix, what):
    out = []
    for ext in ("png", "svg"):
        path = f"{prefix}-{what}.{ext}"
        kw = {"dpi": 130} if ext == "png" else {}
        if ext == "svg":
            kw["metadata"] = {"Date": None}  # reproducible SVGs
        fig.savefig(path, bbox_inches="tight", **kw)
        out.append(path)
    plt.close(fig)
    return out


def airborne_mask(f, name):
    role = f.d[name]["role"]
    p = f.d[name]["p"]
    return np.isin(role, AIRBORNE_ROLES) & np.isfinite(p[:, 0])


# ---- zenithal view ---------------------------------------------------------------------


def draw_arena(ax, arena):
    """The arena of the report: its walls (solid) and margin (dashed), its obstacles (grey)
    with theirs. A default arena (none in the config) is not drawn: it is not a room."""
    if not arena or arena.get("default", True):
        return
    m = arena.get("margin", 0.0)
    (x0, y0), (x1, y1) = arena["min"][:2], arena["max"][:2]
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="0.25", lw=1.2, zorder=2,
                           label="arena"))
    ax.add_patch(Rectangle((x0 + m, y0 + m), x1 - x0 - 2 * m, y1 - y0 - 2 * m, fill=False,
                           ec="0.45", lw=0.7, ls="--", zorder=2))
    if arena.get("polygon"):
        ax.add_patch(Polygon(arena["polygon"], closed=True, fill=False, ec="0.25", lw=1.2,
                             zorder=2))
    for i, o in enumerate(arena.get("obstacles", [])):
        label = "obstacle (margin dashed)" if i == 0 else None
        if o["kind"] == "cylinder":
            (cx, cy), r = o["center"], o["radius"]
            ax.add_patch(Circle((cx, cy), r, fc="0.55", ec="0.3", zorder=2, label=label))
            ax.add_patch(Circle((cx, cy), r + m, fill=False, ec="0.45", lw=0.7, ls="--",
                                zorder=2))
        else:
            (bx0, by0), (bx1, by1) = o["min"][:2], o["max"][:2]
            ax.add_patch(Rectangle((bx0, by0), bx1 - bx0, by1 - by0, fc="0.55", ec="0.3",
                                   zorder=2, label=label))
            ax.add_patch(Rectangle((bx0 - m, by0 - m), bx1 - bx0 + 2 * m, by1 - by0 + 2 * m,
                                   fill=False, ec="0.45", lw=0.7, ls="--", zorder=2))
        ax.annotate(o["name"], (o["max"][0], o["max"][1]), fontsize=7, zorder=7)


def plot_zenithal(f, prefix, title, arena=None):
    span = f.flying()
    if span is None:
        print("plot_flight: no 'flying' state in the recording: the zenithal view is of the whole flight")
        a, b = f.airborne_span()
    else:
        a, b = span
    # Size the figure to the flight, so that an equal-aspect plot of a long line is not a
    # thin strip in a tall empty box.
    pts = [f.vc_p[a : b + 1, :2]]
    for name in f.names:
        m = airborne_mask(f, name)
        pts.append(f.d[name]["p"][m, :2])
    allp = np.vstack([q for q in pts if len(q)])
    lo, hi = allp.min(axis=0) - 0.6, allp.max(axis=0) + 0.6
    dx, dy = hi - lo
    if dy < 0.45 * dx:  # room for the legend under the paths
        lo[1] -= (0.45 * dx - dy) / 2
        hi[1] += (0.45 * dx - dy) / 2
        dy = hi[1] - lo[1]
    width = 8.6
    height = min(10.0, max(3.6, (width - 1.6) * dy / dx + 1.0))
    fig, ax = plt.subplots(figsize=(width, height))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    cols = colours(len(f.names))
    speeds = []
    for name in f.names:
        m = airborne_mask(f, name)
        m[:a] = False
        m[b + 1 :] = False
        if m.any():
            speeds.append(np.nanmax(np.linalg.norm(f.d[name]["v"][m], axis=1)))
    vmax = max(speeds) if speeds else 1.0
    vmax = max(0.05, math.ceil(vmax * 10.0) / 10.0)
    norm = plt.Normalize(0.0, vmax)
    cmap = plt.get_cmap("viridis")
    lc_last = None
    for i, name in enumerate(f.names):
        dd = f.d[name]
        air = airborne_mask(f, name)
        p = dd["p"]
        # Take-off, assembly, landing: thin grey.
        other = air.copy()
        other[a : b + 1] = False
        pg = np.where(other[:, None], p, np.nan)
        ax.plot(pg[:, 0], pg[:, 1], color="0.7", lw=0.7, zorder=1)
        fl = air.copy()
        fl[:a] = False
        fl[b + 1 :] = False
        if fl.sum() < 2:
            continue
        k = np.nonzero(fl)[0]
        # Segments between consecutive flying ticks only, about 900 in all (the SVGs stay
        # small; 100 Hz is far finer than the figure).
        step = max(1, len(k) // max(80, 900 // len(f.names)))
        k = k[::step]
        seg_k = k[:-1][np.diff(k) == step]
        segs = np.stack([p[seg_k, :2], p[seg_k + step, :2]], axis=1)
        sp = np.linalg.norm(dd["v"][seg_k], axis=1)
        lc = LineCollection(segs, cmap=cmap, norm=norm, linewidths=2.2, zorder=2,
                            capstyle="round", joinstyle="round")
        lc.set_array(sp)
        ax.add_collection(lc)
        lc_last = lc
    vcm = np.zeros(len(f.t), dtype=bool)
    vcm[a : b + 1] = True
    ax.plot(f.vc_p[vcm, 0], f.vc_p[vcm, 1], "k--", lw=1.0, zorder=2.5, label="VC path")
    # The formation at the start, middle and end of the trajectory.
    snap_cols = ["tab:blue", "tab:orange", "tab:red"]
    extent = np.ptp(f.vc_p[vcm, :2], axis=0).max() if vcm.any() else 1.0
    arrow = max(0.4, 0.06 * extent)
    for label, k, c in zip(("start", "middle", "end"), (a, (a + b) // 2, b), snap_cols):
        mem = f.members(k) or [n for n in f.names if airborne_mask(f, n)[k]]
        if not mem:
            continue
        xy = np.array([f.d[n]["p"][k, :2] for n in mem])
        draw_shape(ax, xy, c, ls="--" if label == "end" else "-",
                   label=f"formation at the {label} (t = {f.t[k]:.1f} s)")
        ax.scatter(xy[:, 0], xy[:, 1], s=26, color=c, edgecolor="k", lw=0.5, zorder=5)
        vx, vy = f.vc_p[k, :2]
        ax.scatter([vx], [vy], s=30, color="k", marker="o", zorder=6)
        ax.annotate(
            "",
            xy=(vx + arrow * math.cos(f.vc_yaw[k]), vy + arrow * math.sin(f.vc_yaw[k])),
            xytext=(vx, vy),
            arrowprops=dict(arrowstyle="->", color="tab:green", lw=1.6),
            zorder=6,
        )
        if label == "start":
            # Drones stacked above one another share a label: "drone0/drone1".
            groups = []
            for n, q in zip(mem, xy):
                for g in groups:
                    if np.linalg.norm(g[1] - q) < 0.05:
                        g[0].append(n)
                        break
                else:
                    groups.append(([n], q))
            for names, (x, y) in groups:
                ax.annotate("/".join(names), (x, y), textcoords="offset points", xytext=(5, 5),
                            fontsize=7, zorder=7)
    draw_arena(ax, arena)
    ax.set_aspect("equal", adjustable="box")
    if lc_last is not None:
        cax = make_axes_locatable(ax).append_axes("right", size="2.5%", pad=0.12)
        cb = fig.colorbar(lc_last, cax=cax)
        cb.set_label(r"drone speed $\|\dot P_i^W\|$ [m/s]")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title + " - zenithal view" if title else "zenithal view", fontsize=10)
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], color="0.7", lw=0.7))
    labels.append("take-off, assembly, landing")
    ax.legend(handles, labels, fontsize=7, loc="best", framealpha=0.85)
    return save(fig, prefix, "zenithal")


# ---- speeds ----------------------------------------------------------------------------


def plot_speed(f, prefix, title, whole):
    span = f.flying()
    if whole or span is None:
        a, b = f.airborne_span()
    else:
        a, b = span
        pad = int(round(1.0 / max(1e-6, np.median(np.diff(f.t))))) if len(f.t) > 1 else 0
        a, b = max(0, a - pad), min(len(f.t) - 1, b + pad)
    step = max(1, (b - a) // 1000)  # at most ~1000 points a curve
    sl = slice(a, b + 1, step)
    t = f.t[sl]
    # A 3D flight gets a second panel with every drone's height.
    climbs = np.ptp(f.vc_p[a : b + 1, 2]) > 0.2
    if climbs:
        fig, (ax, hx) = plt.subplots(2, 1, figsize=(9.0, 6.4), sharex=True,
                                     gridspec_kw={"height_ratios": [2.2, 1]})
    else:
        fig, ax = plt.subplots(figsize=(9.0, 4.6))
    cols = colours(len(f.names))
    n = len(f.names)
    for i, name in enumerate(f.names):
        dd = f.d[name]
        # Drones that fly the same speeds draw on top of each other: the first drawn are the
        # widest, so that each stays visible.
        lw = 1.2 + (1.6 * (n - 1 - i) / (n - 1) if 1 < n <= 6 else 0.0)
        air = airborne_mask(f, name)[sl]
        v = dd["v"][sl]
        sp = np.where(air, np.linalg.norm(v, axis=1), np.nan)
        ax.plot(t, sp, color=cols[i], lw=lw, label=rf"{name} $\|\dot P^W\|$")
        member = (dd["role"][sl] == "member") & air
        rel = f.relative_velocity(dd["p"], dd["v"])[sl]
        rs = np.where(member, np.linalg.norm(rel, axis=1), np.nan)
        ax.plot(t, rs, color=cols[i], lw=max(1.0, lw - 0.3), ls=":", label=rf"{name} $\|\dot P^{{VC}}\|$")
        if climbs:
            hx.plot(t, np.where(air, dd["p"][sl, 2], np.nan), color=cols[i], lw=1.0)
    if climbs:
        hx.plot(t, f.vc_p[sl, 2], color="k", ls="--", lw=1.0, label="VC")
        hx.set_ylabel("z [m]")
        hx.set_xlabel("t [s] (mission time)")
        hx.grid(True, lw=0.4, alpha=0.5)
        hx.legend(fontsize=7, loc="upper left")
    ax.plot(t, np.linalg.norm(f.vc_v[sl], axis=1), color="gold", lw=2.6, alpha=0.9,
            label=r"VC $\|\dot P_{VC}^W\|$", zorder=0.5)
    if span is not None:
        ax.axvspan(f.t[span[0]], f.t[span[1]], color="0.94", zorder=0, label="VC on its trajectory")
    ax.set_xlim(t[0], t[-1])
    ax.set_ylim(bottom=0.0)
    if not climbs:
        ax.set_xlabel("t [s] (mission time)")
    ax.set_ylabel("speed [m/s]")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_title(title + " - speeds" if title else "speeds", fontsize=10)
    ncol = 1 if len(f.names) <= 4 else 3
    ax.legend(fontsize=6.5, ncol=ncol, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.85)
    return save(fig, prefix, "speed")


# ---- reshape ---------------------------------------------------------------------------


def reshape_from_report(report):
    if report is None:
        return None
    runs = report.get("per_run")
    r = runs[0] if runs else report
    for rs in r.get("reshapes", []):
        if rs.get("completed_t") is not None:
            return rs
    return None


def reshape_from_recording(f, degraded_after):
    for name in f.names:
        lost = np.nonzero(f.d[name]["role"] == "lost")[0]
        if not len(lost):
            continue
        kd = int(lost[0])
        deg = np.nonzero(f.d[name]["link"][:kd + 1] == "degraded")[0]
        fault_t = f.t[deg[0]] - degraded_after if len(deg) else f.t[kd]
        # Completion: every member's reference at rest in the VC frame.
        rel = {n: np.linalg.norm(f.relative_velocity(f.d[n]["ref"], f.d[n]["ref_v"]), axis=1)
               for n in f.names}
        done = None
        moving = False  # the reshape starts from rest in the VC frame: wait for it to move
        for k in range(kd + 1, len(f.t)):
            mem = f.members(k)
            if not mem:
                break
            still = all(rel[n][k] <= 2e-3 for n in mem)
            moving = moving or not still
            if moving and still:
                done = f.t[k]
                break
        return {"drone": name, "fault_t": float(fault_t), "detected_t": float(f.t[kd]),
                "completed_t": None if done is None else float(done), "estimated": True}
    return None


def plot_reshape(f, prefix, title, rs, keep_out, d_min):
    lost = rs["drone"]
    if lost not in f.d:
        print(f"plot_flight: the report's lost drone {lost} is not in the recording")
        return []
    tf, td, tc = rs.get("fault_t"), rs["detected_t"], rs["completed_t"]
    if tf is None:
        tf = td
    kf, kd, kc = f.index(tf), f.index(td), f.index(tc)
    survivors = f.members(kc)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12.0, 6.0), gridspec_kw={"width_ratios": [1.35, 1]},
                                 layout="constrained")
    cols = colours(len(f.names))
    cidx = {n: i for i, n in enumerate(f.names)}
    before = survivors + [lost]
    # Paths of the survivors (and the lost drone) from the fault to the end of the reshape.
    k0, k1 = kf, min(len(f.t) - 1, kc + int(0.5 / max(1e-6, np.median(np.diff(f.t)))))
    for n in before:
        p = f.d[n]["p"][k0 : k1 + 1]
        ax.plot(p[:, 0], p[:, 1], color="tab:red" if n == lost else cols[cidx[n]], lw=0.9, alpha=0.8)
    ax.plot(f.vc_p[k0 : k1 + 1, 0], f.vc_p[k0 : k1 + 1, 1], "k--", lw=0.8)
    # Formation at the fault (blue) and after the reshape (green).
    xy_f = np.array([f.d[n]["p"][kf, :2] for n in before])
    draw_shape(ax, xy_f, "tab:blue", alpha=0.10, label=f"formation at the fault (t = {f.t[kf]:.2f} s)")
    xy_c = np.array([f.d[n]["p"][kc, :2] for n in survivors])
    draw_shape(ax, xy_c, "tab:green", alpha=0.15, label=f"after the reshape (t = {f.t[kc]:.2f} s)")
    # Drones: dots at detection, diamonds after the reshape; the lost drone in red.
    xy_d = np.array([f.d[n]["p"][kd, :2] for n in survivors])
    ax.scatter(xy_d[:, 0], xy_d[:, 1], s=36, color="tab:blue", edgecolor="k", lw=0.5, zorder=6,
               label=f"drones when the loss is detected (t = {f.t[kd]:.2f} s)")
    ax.scatter(xy_c[:, 0], xy_c[:, 1], s=46, marker="D", color="tab:green", edgecolor="k", lw=0.5,
               zorder=6, label="drones after the reshape")
    lp = f.d[lost]["p"][kd]
    ax.scatter([lp[0]], [lp[1]], s=46, color="tab:red", edgecolor="k", lw=0.5, zorder=7,
               label=f"{lost}, lost")
    circ = plt.Circle((lp[0], lp[1]), keep_out, color="tab:red", fill=False, ls="--", lw=1.2,
                      label=f"keep-out, {keep_out:g} m")
    ax.add_patch(circ)
    ax.scatter([f.vc_p[kd, 0]], [f.vc_p[kd, 1]], s=30, color="k", zorder=7, label="VC at detection")
    ax.scatter([f.vc_p[kc, 0]], [f.vc_p[kc, 1]], s=36, marker="D", color="k", zorder=7,
               label="VC after the reshape")
    for n in survivors:
        x, y = f.d[n]["p"][kc, :2]
        ax.annotate(n, (x, y), textcoords="offset points", xytext=(6, -10), fontsize=7)
    ax.annotate(lost, (lp[0], lp[1]), textcoords="offset points", xytext=(6, 6), fontsize=7, color="tab:red")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("world frame (zenithal)", fontsize=9)
    ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, framealpha=0.85)

    # The same in the VC frame: each survivor's path from its old slot to its new one.
    for n in survivors:
        q = np.array([f.in_vc_frame(f.d[n]["p"][k], k) for k in range(kf, kc + 1)])
        bx.plot(q[:, 1], q[:, 0], color=cols[cidx[n]], lw=1.2)
        bx.scatter([q[0, 1]], [q[0, 0]], s=30, color="tab:blue", edgecolor="k", lw=0.5, zorder=5)
        bx.scatter([q[-1, 1]], [q[-1, 0]], s=40, marker="D", color="tab:green", edgecolor="k", lw=0.5, zorder=5)
        bx.annotate(n, (q[-1, 1], q[-1, 0]), textcoords="offset points", xytext=(6, -10), fontsize=7)
    qf = np.array([f.in_vc_frame(f.d[n]["p"][kf], kf) for n in before])
    qc = np.array([f.in_vc_frame(f.d[n]["p"][kc], kc) for n in survivors])
    draw_shape(bx, qf[:, [1, 0]], "tab:blue", alpha=0.08)
    draw_shape(bx, qc[:, [1, 0]], "tab:green", alpha=0.12)
    ql = f.in_vc_frame(f.d[lost]["p"][kd], kd)
    bx.scatter([ql[1]], [ql[0]], s=40, color="tab:red", edgecolor="k", lw=0.5, zorder=6)
    bx.scatter([0], [0], s=30, color="k", zorder=6)
    bx.annotate("VC", (0, 0), textcoords="offset points", xytext=(5, 5), fontsize=7)
    bx.invert_xaxis()  # y to the left, as seen from above with x (forward) up
    bx.set_aspect("equal", adjustable="datalim")
    bx.grid(True, lw=0.4, alpha=0.5)
    bx.set_xlabel("y in the VC frame [m] (left)")
    bx.set_ylabel("x in the VC frame [m] (forward)")
    bx.set_title("VC frame: from the old slots to the new", fontsize=9)

    # Closest pair of the survivors during the reshape, and distance to the lost drone.
    dmin = math.inf
    pair = None
    for k in range(kf, kc + 1):
        for i, a in enumerate(survivors):
            for b in survivors[i + 1 :]:
                dd = float(np.linalg.norm(f.d[a]["p"][k] - f.d[b]["p"][k]))
                if dd < dmin:
                    dmin, pair = dd, (a, b)
    # And the survivors' closest approach to the lost drone (which the keep-out protects).
    dlost = min(float(np.linalg.norm(f.d[a]["p"][k] - f.d[lost]["p"][k]))
                for k in range(kf, kc + 1) for a in survivors)
    rs["min_separation_during"] = {"distance": dmin, "pair": list(pair) if pair else None}
    rs["min_distance_to_lost"] = dlost
    est = " (estimated from the recording)" if rs.get("estimated") else ""
    head = (f"{lost} lost: fault at t = {tf:.2f} s{est}, detected {td - tf:.2f} s later, "
            f"reshape complete {tc - tf:.2f} s after the fault;\nduring it the closest pair of "
            f"survivors was {dmin:.2f} m apart (d_min {d_min:g} m), the closest to {lost} {dlost:.2f} m")
    fig.suptitle((title + " - reconfiguration\n" if title else "") + head, fontsize=9)
    return save(fig, prefix, "reshape")


# ---- summary ---------------------------------------------------------------------------


def summary(f, rs):
    """The closest pair of airborne drones over the whole flight (take-off and landing too)."""
    best = (math.inf, None, None)
    names = f.names
    air = {n: airborne_mask(f, n) for n in names}
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            m = air[a] & air[b]
            if not m.any():
                continue
            d = np.linalg.norm(f.d[a]["p"][m] - f.d[b]["p"][m], axis=1)
            j = int(np.argmin(d))
            if d[j] < best[0]:
                k = int(np.nonzero(m)[0][j])
                best = (float(d[j]), (a, b), k)
    out = {"recording": f.path, "drones": len(names)}
    if best[1] is not None:
        k = best[2]
        out["min_airborne_separation"] = {"distance": best[0], "pair": list(best[1]),
                                          "t": float(f.t[k]), "state": f.state[k]}
    span = f.flying()
    if span is not None:
        a, b = span
        out["flying"] = {"from": float(f.t[a]), "to": float(f.t[b])}
        # Peak speeds while the VC flies its trajectory: measured, and of the references.
        out["peak_speed"] = {}
        for n in names:
            m = airborne_mask(f, n)[a : b + 1]
            if m.any():
                v = np.linalg.norm(f.d[n]["v"][a : b + 1][m], axis=1)
                rv = np.linalg.norm(f.d[n]["ref_v"][a : b + 1][m], axis=1)
                out["peak_speed"][n] = {"measured": float(np.nanmax(v)), "reference": float(np.nanmax(rv))}
    if rs is not None:
        out["reshape"] = rs
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recording", help="a flockd recording (CSV, recording.path)")
    ap.add_argument("--out", required=True, help="prefix of the figures: PREFIX-zenithal.png ...")
    ap.add_argument("--report", help="the flight's report (--report), for the reshape's times")
    ap.add_argument("--title", default="", help="title of the figures")
    ap.add_argument("--keep-out", type=float, default=0.6, help="mission.keep_out_radius (m)")
    ap.add_argument("--d-min", type=float, default=None, help="formation.d_min (m; default: the report's, else 0.5)")
    ap.add_argument("--degraded-after", type=float, default=0.1,
                    help="health.degraded_after_s, to estimate the fault time without a report")
    ap.add_argument("--whole-flight", action="store_true", help="speed plot from take-off to landing")
    ap.add_argument("--summary", help="write a JSON summary (closest airborne pair, reshape times)")
    args = ap.parse_args(argv)

    f = Flight(args.recording)
    report = None
    if args.report:
        with open(args.report) as fh:
            report = json.load(fh)
    d_min = args.d_min if args.d_min is not None else (report or {}).get("d_min", 0.5)
    written = []
    written += plot_zenithal(f, args.out, args.title, (report or {}).get("arena"))
    written += plot_speed(f, args.out, args.title, args.whole_flight)
    rs = reshape_from_report(report) or reshape_from_recording(f, args.degraded_after)
    if rs is not None and rs.get("completed_t") is not None:
        written += plot_reshape(f, args.out, args.title, rs, args.keep_out, d_min)
    elif rs is not None:
        print(f"plot_flight: {rs['drone']} was lost but the reshape did not complete: no reshape figure")
    if args.summary:
        with open(args.summary, "w") as fh:
            json.dump(summary(f, rs), fh, indent=1, default=str)
            fh.write("\n")
    for w in written:
        print(w)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The paper's figures from the files a reproduction wrote (matplotlib, Agg backend).

One code path: ``reproduce`` writes the sweep CSVs, the history CSVs and ``summary.json``,
then draws with ``draw_all(out, read_results(out))``, exactly what ``vbi-cosim plot DIR``
does later, so both draw the same figures from the same numbers.
"""
from __future__ import annotations

import csv
import json
import os

import numpy as np

from master.impact import Pulse

from vbi_kernels.common.errors import ParameterError

__all__ = ["draw_all", "draw_axle_forces", "read_results", "read_sweep_csv", "read_history_csv", "FIGURES"]

#: Every figure draw_all can write (fig09, fig10 and fig12 need an impact at HISTORY_ALPHA).
FIGURES = ("fig05_Dd_smooth.png", "fig06_Dm_smooth.png", "fig07_Dd_rough.png", "fig08_Dm_rough.png",
           "fig09_impact_pulse.png", "fig10_force_at_impact.png", "fig11_contact_force.png",
           "fig12_velocity_distribution.png", "fig13_Dd_separation.png", "fig14_Dm_separation.png",
           "fig15_separation_no_impact.png", "fig16_separation_impact.png", "fig17_separation_onset.png")

_SWEEP_TYPES = dict(alpha=float, recontact=str, Dd=float, Dm=float, min_contact_force_ratio=float,
                    n_separations=int, n_impacts=int, separations=json.loads, steps=int)


def _plt():
    # here, not at the top: the backend is chosen before pyplot is imported, and only
    # when a figure is drawn
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


STYLE = {"ignore": ("-", "(a) separation ignored"), "no-impact": ("--", "(b) separation, impact ignored"),
         "impact": (":", "(c) separation and impact")}
COLOURS = {"ignore": "k", "no-impact": "tab:orange", "impact": "tab:blue"}


# -- reading back ---------------------------------------------------------------------------
def read_sweep_csv(path) -> list:
    """Rows of a sweep CSV (vbi_cosim.reproduce.write_sweep_csv) with their types restored."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for number, row in enumerate(rows, start=2):
        try:
            out.append({k: _SWEEP_TYPES.get(k, str)(v) for k, v in row.items()})
        except (TypeError, ValueError) as exc:
            raise ParameterError("result_dir", str(path), f"line {number}: {exc}") from None
    return out


def read_history_csv(path) -> dict:
    """A history CSV (Result.write_csv) as arrays: t (K,), and w, M (n_mon, K), pc, y1, y2, x,
    mode (N, K), like the Result's fields."""
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = {name: table[:, i] for i, name in enumerate(header)}
    out = {"t": cols["t"]}
    for name in ("w", "M", "pc", "y1", "y2", "x", "mode"):
        keys = sorted((k for k in header if k.rsplit("_", 1)[0] == name), key=lambda k: int(k.rsplit("_", 1)[1]))
        out[name] = np.array([cols[k] for k in keys])
    out["mode"] = out["mode"].astype(int)
    return out


def read_results(result_dir) -> dict:
    """What draw_all needs, read from a reproduction's folder.

    Returns ``{"summary": summary.json, "sweeps": {name: rows from name.csv},
    "references": {name: rows of its converged reference CSV | the summary's metadata},
    "onset": rows of the separation-onset CSV, "histories": {treatment: arrays from the
    history CSV | the summary's metadata}}``.
    Raises ParameterError('result_dir', ...) if a file is missing or unreadable.
    """
    path = os.path.join(result_dir, "summary.json")
    try:
        with open(path) as fh:
            summary = json.load(fh)
    except FileNotFoundError:
        raise ParameterError("result_dir", str(result_dir), "no summary.json: not the output of a reproduction") from None
    except (OSError, ValueError) as exc:
        raise ParameterError("result_dir", str(result_dir), f"cannot read summary.json: {exc}") from None
    data = {"summary": summary, "sweeps": {}, "references": {}, "onset": [], "histories": {}}
    try:
        for name in summary.get("sweeps", {}):
            data["sweeps"][name] = read_sweep_csv(os.path.join(result_dir, f"{name}.csv"))
        for name, meta in summary.get("references", {}).items():
            data["references"][name] = dict(meta, rows=read_sweep_csv(os.path.join(result_dir, meta["file"])))
        if "separation_onset" in summary:
            data["onset"] = read_sweep_csv(os.path.join(result_dir, summary["separation_onset"]["file"]))
        for treatment, meta in summary.get("histories", {}).items():
            data["histories"][treatment] = meta | read_history_csv(os.path.join(result_dir, meta["file"]))
    except OSError as exc:
        raise ParameterError("result_dir", str(result_dir), f"cannot read {exc.filename}: {exc.strerror}") from None
    return data


# -- drawing -------------------------------------------------------------------------------
def draw_all(out, data, *, record=None) -> list:
    """Draw every figure the data allow into ``out``; returns the paths written.

    ``data`` is what read_results returns.  With ``record`` (a dict), each figure's file
    name maps to the lines drawn, ``[{"label", "x", "y"}]``, read back from the axes.
    """
    plt = _plt()
    os.makedirs(out, exist_ok=True)
    files = []

    def save(fig, name):
        if record is not None:
            record[name] = [dict(label=line.get_label(), x=np.asarray(line.get_xdata(), float),
                                 y=np.asarray(line.get_ydata(), float)) for ax in fig.axes for line in ax.lines]
        path = os.path.join(out, name)
        fig.savefig(path, dpi=120, bbox_inches="tight", metadata={"Software": None})
        plt.close(fig)
        files.append(path)

    sweeps, histories, summary = data["sweeps"], data["histories"], data["summary"]
    runs = summary.get("provenance", {}).get("sweeps", {})

    def how(name, solver=None, scenario=None):      # what a figure's numbers come from
        sc = scenario or runs.get(name, {}).get("scenario", {})
        if not sc:
            return f"{solver or summary.get('solver', '')} solver"
        return (f"{solver or summary.get('solver', '')} solver, {sc.get('n_modes')} modes, {sc.get('steps')} steps, "
                f"{sc.get('integrator')}" + (f" (theta = {sc.get('theta')})" if sc.get("integrator") == "wilson" else ""))

    for key, title, figs in (("fig05-08_smooth", "without roughness", ("fig05_Dd_smooth.png", "fig06_Dm_smooth.png")),
                             ("fig07-08_rough", "with roughness", ("fig07_Dd_rough.png", "fig08_Dm_rough.png"))):
        rows = sweeps.get(key, [])
        if not rows:
            continue
        ref = data.get("references", {}).get(key)
        for qty, name in zip(("Dd", "Dm"), figs):
            fig, ax = plt.subplots(figsize=(5.5, 4.0))
            ax.plot([r["alpha"] for r in rows], [r[qty] for r in rows], "-ok", ms=3.5, lw=1.2,
                    label=f"present ({how(key)})")
            if ref:
                ax.plot([r["alpha"] for r in ref["rows"]], [r[qty] for r in ref["rows"]], "--s", color="0.45", ms=3,
                        lw=1.0, label=f"converged ({ref['solver']}, {ref['n_modes']} modes, {ref['steps']} steps)")
                force = ref.get("moving_force")
                if force:
                    ax.plot(force["alphas"], force[qty], ":", color="tab:blue", lw=1.4,
                            label="moving force (closed form, no vehicle inertia)")
            ax.set_xlabel(r"velocity ratio $\alpha = v\pi/(\omega_1 l)$")
            ax.set_ylabel(r"$D_d$" if qty == "Dd" else r"$D_m$")
            ax.set_title(f"Simply supported bridge {title}", fontsize=10)
            ax.legend(fontsize=7, loc="best")
            save(fig, name)
    rows = sweeps.get("fig13-16_rough", [])
    if rows:
        for qty, name, what in (("Dd", "fig13_Dd_separation.png", "deflection"),
                                ("Dm", "fig14_Dm_separation.png", "moment")):
            fig, ax = plt.subplots(figsize=(5.5, 4.0))
            for treatment, (ls, label) in STYLE.items():
                sel = [r for r in rows if r["recontact"] == treatment]
                ax.plot([r["alpha"] for r in sel], [r[qty] for r in sel], ls, color=COLOURS[treatment], marker=".",
                        ms=4, label=label)
            values = [r[qty] for r in rows if r[qty] is not None]
            lo, hi = min(values), max(values)
            ax.set_xlabel(r"velocity ratio $\alpha$")
            ax.set_ylabel(r"$D_d$" if qty == "Dd" else r"$D_m$")
            ax.set_title(f"Mid-span {what} amplification with separation, rough deck", fontsize=10)
            ax.legend(fontsize=7)
            fig.text(0.01, -0.04, f"{how('fig13-16_rough')}; the y axis spans {lo:.3f} to {hi:.3f} "
                                  f"({(hi - lo) / lo:.1%} of its lowest value)", fontsize=7)
            save(fig, name)
        for treatment, name in (("no-impact", "fig15_separation_no_impact.png"),
                                ("impact", "fig16_separation_impact.png")):
            fig, ax = plt.subplots(figsize=(5.5, 4.2))
            sel = [r for r in rows if r["recontact"] == treatment]
            for r in sel:            # every alpha computed, separated or not
                ax.plot([0.0, 1.0], [r["alpha"]] * 2, "-", color="0.85", lw=0.6)
                for a, b in r["separations"]:
                    ax.plot([a, b], [r["alpha"]] * 2, "-k", lw=3, solid_capstyle="butt")
            entry = [r["alpha"] for r in sel if any(a <= 0.01 for a, _ in r["separations"])]
            if entry:
                ax.annotate(f"at entry (alpha >= {min(entry):.2f}): the deck\ncurves away under the arriving wheel",
                            xy=(0.0, min(entry)), xytext=(0.08, min(entry) + 0.015), fontsize=7,
                            arrowprops=dict(arrowstyle="->", lw=0.6))
            ax.set_xlim(0, 1)
            ax.set_xlabel("position of vehicle x/l")
            ax.set_ylabel(r"velocity ratio $\alpha$")
            ax.set_title(f"Separation regions ({STYLE[treatment][1][4:]})", fontsize=10)
            fig.text(0.01, -0.04, f"{how('fig13-16_rough')}; grey: every alpha computed, black: the wheel in the air",
                     fontsize=7)
            save(fig, name)
    onset = data.get("onset", [])
    if onset:
        fig, ax = plt.subplots(figsize=(5.5, 4.0))
        for k, steps in enumerate(sorted({r["steps"] for r in onset})):
            sel = [r for r in onset if r["steps"] == steps]
            line, = ax.plot([r["alpha"] for r in sel], [r["min_contact_force_ratio"] for r in sel], "-o", ms=3.5,
                            label=f"{steps} steps")
            sep = [r for r in sel if r["n_separations"]]
            if sep:
                ax.plot([r["alpha"] for r in sep], [0.0] * len(sep), "x", color=line.get_color(), ms=8, mew=1.5,
                        label=f"{steps} steps: separates")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel(r"velocity ratio $\alpha$")
        ax.set_ylabel(r"lowest $p_c/(m_1+m_2)g$ over the crossing")
        ax.set_title("Separation onset against the time step (rough deck)", fontsize=10)
        ax.legend(fontsize=7, ncol=2)
        said = []
        for steps in sorted({r["steps"] for r in onset}):
            sep = [r for r in onset if r["steps"] == steps and r["n_separations"]]
            where = [a for r in sep for a, _ in r["separations"]]
            said.append(f"{steps}: " + (", ".join(f"{r['alpha']:g}" for r in sep) + f" (x/l {min(where):.3f}-"
                                        f"{max(where):.3f})" if sep else "none"))
        fig.text(0.01, -0.08, "monolithic solver, the paper's 8 modes and wilson (theta = 1.4), separation without "
                              "impact.\nThe alphas that separate, by steps: " + "; ".join(said), fontsize=7)
        save(fig, "fig17_separation_onset.png")
    if histories:
        _draw_histories(plt, save, histories, summary.get("fig12_velocity", []), how("histories",
                        scenario=summary.get("provenance", {}).get("histories", {}).get("impact")))
    return files


def on_regular_grid(h):
    """The first sample at each regular time step (as the paper's Fig. 11: the impact
    pulses, the event instants and the impact phase's sub-steps fall between them and are
    left out; through the FMUs an instant is a step of 1e-9 h, within the tolerance)."""
    t, step = h["t"], h["crossing_time"] / h.get("steps", 200)
    k = np.round(t / step)
    near = np.abs(t - k * step) <= 1e-6 * step
    first = np.r_[True, k[1:] != k[:-1]]
    return near & first


def _draw_histories(plt, save, histories, velocities, how=""):
    alpha = next(iter(histories.values())).get("alpha")
    at = f", alpha = {alpha:g}" if alpha is not None else ""
    fig, ax = plt.subplots(figsize=(5.8, 4.0))
    peaks = []
    for treatment, h in histories.items():
        w = on_regular_grid(h) & (h["x"][0] >= 0) & (h["mode"][0] != 4)
        ax.plot(h["x"][0, w] / h["length"], h["pc"][0, w] / h["weight"], STYLE[treatment][0],
                color=COLOURS[treatment], lw=1.1, label=STYLE[treatment][1])
        peaks += [imp["p_im"] / h["weight"] for imp in h["impacts"] if imp.get("p_im") is not None]
    ax.set_xlabel("position of vehicle x/l")
    ax.set_ylabel(r"interaction force ratio $p_c/(m_1+m_2)g$")
    ax.set_title(f"Contact force over the crossing{at}", fontsize=10)
    ax.legend(fontsize=7)
    omitted = (f"; the impact pulses (up to {max(peaks):.3g} (m1+m2)g) fall between the regular steps shown and are "
               "left out" if peaks else "")
    fig.text(0.01, -0.04, f"{how}{omitted}", fontsize=7)
    save(fig, "fig11_contact_force.png")
    h = histories.get("impact")
    if h is None or not h["impacts"]:
        return
    weight = h["weight"]   # (m1 + m2) g: the paper's force ratio
    first = h["impacts"][0]
    if first.get("p_im") is not None:   # fig. 9: the assumed pulse, as matched at the first impact
        settings = h.get("impact_settings", {})
        pulse = Pulse(0.0, 1.0, first["p_im"] / weight, first["p_c0"] / weight,
                      settings.get("beta", 0.5), settings.get("shape", "linear"))
        s = np.linspace(0.0, 1.0, 201)
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.plot(s, pulse(s), "-k")
        ax.set_xlabel(r"$(t - t_2)/\Delta t$")
        ax.set_ylabel(r"$P_{im}/(m_1+m_2)g$")
        ax.set_title(f"Impact force at x/l = {first['xi']:.3f}: $\\Delta t$ = {first['dt']:.3g} s{at}", fontsize=9)
        fig.text(0.01, -0.04, f"{how}; shape {settings.get('shape', 'linear')}, peak at beta = "
                              f"{settings.get('beta', 0.5):g} of the pulse", fontsize=7)
        save(fig, "fig09_impact_pulse.png")
    lo, hi = first["t"] - 0.15 * h["crossing_time"], first["t"] + 0.1 * h["crossing_time"]
    sel = (h["t"] >= lo) & (h["t"] <= hi)
    ratio = h["pc"][0, sel] / weight
    fig, ax = plt.subplots(figsize=(5.8, 4.0))
    ax.plot(h["t"][sel], ratio, "-k", lw=1.0, label="contact force")
    for sep in h["separations"]:
        if lo <= sep["t_start"] <= hi:
            ax.axvline(sep["t_start"], color="tab:orange", lw=0.8, ls="--", label="separation")
    for imp in h["impacts"]:
        if lo <= imp["t"] <= hi:
            ax.axvline(imp["t"], color="tab:blue", lw=0.8, ls=":", label="re-contact")
    calm = ratio[ratio < 10.0] if np.any(ratio < 10.0) else ratio
    top = max(3.0, 1.3 * float(calm.max()))
    if ratio.max() > top:       # the impact spike would flatten the rest: the axis is clipped, said
        ax.set_ylim(min(-0.5, float(ratio.min()) - 0.2), top)
        t_peak = h["t"][sel][int(np.argmax(ratio))]
        ax.annotate(f"impact spike to {ratio.max():.3g} (m1+m2)g\n(axis clipped at {top:.2g})", xy=(t_peak, top),
                    xytext=(t_peak + 0.02 * (hi - lo), 0.8 * top), fontsize=7, arrowprops=dict(arrowstyle="->", lw=0.6))
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax.legend(unique.values(), unique.keys(), fontsize=7, loc="lower left")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$p_c/(m_1+m_2)g$")
    ax.set_title(f"Interaction force around separation and re-contact (separation and impact{at})", fontsize=9)
    fig.text(0.01, -0.04, how, fontsize=7)
    save(fig, "fig10_force_at_impact.png")
    if velocities:
        mid = min(velocities, key=lambda v: abs(v["xi"] - 0.5))
        x = np.asarray(mid["x"], float) / h["length"]
        fig, ax = plt.subplots(figsize=(5.8, 4.0))
        ax.plot(x, mid["after"], "-k", label="velocity after impact")
        ax.plot(x, mid["before"], "--k", label="velocity before impact")
        ax.axvline(mid["xi"], color="tab:blue", lw=0.8, ls=":", label=f"impact point x/l = {mid['xi']:.3f}")
        ax.axhline(0.0, color="0.7", lw=0.5)
        ax.set_xlabel("position on bridge x/l")
        ax.set_ylabel("deck velocity dw/dt, upward positive (m/s)")
        ax.set_title(f"Deck velocity at an impact{at}", fontsize=9)
        ax.legend(fontsize=7)
        others = ", ".join(f"{v['xi']:.3f}" for v in velocities if v is not mid)
        fig.text(0.01, -0.06, f"{how}.\nShown: the impact nearest mid-span, of {len(velocities)}"
                              + (f" (the others at x/l = {others})" if others else ""), fontsize=7)
        save(fig, "fig12_velocity_distribution.png")


MAX_PANELS = 6     # vehicles drawn by draw_axle_forces (a panel each)


def draw_axle_forces(result, path, *, record=None) -> str:
    """One crossing's contact force on each axle over its position on the bridge, p / W (W
    its static load), one panel per vehicle (the first MAX_PANELS), separations shaded and
    re-contacts marked (the impact pulses themselves left out): the figure of
    ``vbi-cosim run ... --figure PATH``.  ``record`` as in draw_all."""
    plt = _plt()
    axles = result.axles
    every = sorted({a["vehicle"] for a in axles})
    vehicles = every[:MAX_PANELS]
    fig, panels = plt.subplots(len(vehicles), 1, figsize=(7.5, 0.6 + 1.7 * len(vehicles)), sharex=True,
                               squeeze=False)
    length = result.length
    for ax, j in zip(panels[:, 0], vehicles):
        for s, a in enumerate(axles):
            if a["vehicle"] != j:
                continue
            # on the bridge, not in an impact pulse (its peak, many axle loads, would flatten
            # the rest: re-contacts are marked instead); modes AHEAD 0, IMPACT 3, GONE 4
            on = (result.mode[s] != 0) & (result.mode[s] != 3) & (result.mode[s] != 4)
            x = np.where(on, result.x[s], np.nan) / length
            line, = ax.plot(x, result.pc[s] / a["static_load"], lw=1.0, label=f"axle {a['axle']}")
            for sep in result.separations:
                if sep["vehicle"] == j and sep["axle"] == a["axle"]:
                    ax.axvspan(sep["xi_start"], sep["xi_end"], color=line.get_color(), alpha=0.25, lw=0)
            hits = [imp["xi"] for imp in result.impacts if imp["vehicle"] == j and imp["axle"] == a["axle"]]
            if hits:
                ax.plot(hits, np.zeros(len(hits)), "v", color=line.get_color(), ms=5,
                        label=f"axle {a['axle']} re-contact")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(f"vehicle {j}\n$p / W$")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    panels[-1, 0].set_xlabel("axle position on the bridge $x / L$ (shaded: the axle in flight)")
    panels[-1, 0].set_xlim(0.0, 1.0)
    shown = f" (vehicles 0 to {vehicles[-1]} of {len(every)})" if len(every) > len(vehicles) else ""
    panels[0, 0].set_title(f"{result.scenario.get('name', '')}: contact force per axle{shown}, "
                           f"D_d = {result.Dd:.3f}", fontsize=9)
    if record is not None:
        record[os.path.basename(path)] = [dict(label=line.get_label(), x=np.asarray(line.get_xdata(), float),
                                               y=np.asarray(line.get_ydata(), float))
                                          for ax in fig.axes for line in ax.lines]
    fig.savefig(path, dpi=120, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return path

"""The paper's figures from the reproduction's numbers (matplotlib, Agg backend)."""
from __future__ import annotations

import os

import numpy as np

__all__ = ["draw_all"]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


STYLE = {"ignore": ("-", "(a) separation ignored"), "no-impact": ("--", "(b) separation, impact ignored"),
         "impact": (":", "(c) separation and impact")}


def draw_all(out, summary, histories) -> list:
    plt = _plt()
    files = []

    def save(fig, name):
        path = os.path.join(out, name)
        fig.savefig(path, dpi=120, bbox_inches="tight")
        plt.close(fig)
        files.append(path)

    sweeps = summary["sweeps"]
    for key, title, figs in (("fig05-08_smooth", "without roughness", ("fig05_Dd_smooth.png", "fig06_Dm_smooth.png")),
                             ("fig07-08_rough", "with roughness", ("fig07_Dd_rough.png", "fig08_Dm_rough.png"))):
        rows = sweeps.get(key, [])
        if not rows:
            continue
        for qty, name in zip(("Dd", "Dm"), figs):
            fig, ax = plt.subplots(figsize=(5, 3.6))
            ax.plot([r["alpha"] for r in rows], [r[qty] for r in rows], "-k", label="present")
            ax.set_xlabel(r"velocity ratio $\alpha$")
            ax.set_ylabel(r"$D_d$" if qty == "Dd" else r"$D_m$")
            ax.set_title(f"Simply supported bridge {title}")
            ax.legend()
            save(fig, name)
    rows = sweeps.get("fig13-16_rough", [])
    if rows:
        for qty, name in (("Dd", "fig13_Dd_separation.png"), ("Dm", "fig14_Dm_separation.png")):
            fig, ax = plt.subplots(figsize=(5, 3.6))
            for treatment, (ls, label) in STYLE.items():
                sel = [r for r in rows if r["recontact"] == treatment]
                ax.plot([r["alpha"] for r in sel], [r[qty] for r in sel], ls, color="k", label=label)
            ax.set_xlabel(r"velocity ratio $\alpha$")
            ax.set_ylabel(r"$D_d$" if qty == "Dd" else r"$D_m$")
            ax.legend(fontsize=8)
            save(fig, name)
        for treatment, name in (("no-impact", "fig15_separation_no_impact.png"),
                                ("impact", "fig16_separation_impact.png")):
            fig, ax = plt.subplots(figsize=(5, 3.6))
            for r in (r for r in rows if r["recontact"] == treatment):
                for a, b in r["separations"]:
                    ax.plot([a, b], [r["alpha"]] * 2, "-k", lw=3)
            ax.set_xlim(0, 1)
            ax.set_xlabel("position of vehicle x/l")
            ax.set_ylabel(r"velocity ratio $\alpha$")
            ax.set_title(f"Separation regions ({STYLE[treatment][1][4:]})", fontsize=9)
            save(fig, name)
    if histories:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for treatment, r in histories.items():
            w = (r.x[0] >= 0) & (r.mode[0] != 4)
            ax.plot(r.x[0, w] / r.length, r.pc[0, w] / r.pc[0, 0], STYLE[treatment][0], color="k",
                    label=STYLE[treatment][1])
        ax.set_xlabel("position of vehicle x/l")
        ax.set_ylabel(r"interaction force ratio $p_c/(m_1+m_2)g$")
        ax.legend(fontsize=8)
        save(fig, "fig11_contact_force.png")
        r = histories.get("impact")
        if r is not None and r.impacts:
            first = r.impacts[0]
            lo, hi = first["t"] - 0.15 * r.crossing_time, first["t"] + 0.1 * r.crossing_time
            sel = (r.t >= lo) & (r.t <= hi)
            fig, ax = plt.subplots(figsize=(5.5, 3.6))
            ax.plot(r.t[sel], r.pc[0, sel] / r.pc[0, 0], "-k")
            ax.set_xlabel("time (s)")
            ax.set_ylabel(r"$p_c/(m_1+m_2)g$")
            ax.set_title("Interaction force around separation and re-contact", fontsize=9)
            save(fig, "fig10_force_at_impact.png")
            mid = min(r.impacts, key=lambda imp: abs(imp["xi"] - 0.5))
            v = mid["velocity"]
            fig, ax = plt.subplots(figsize=(5.5, 3.6))
            ax.plot(np.asarray(v["x"]) / r.length, v["after"], "-k", label="velocity after impact")
            ax.plot(np.asarray(v["x"]) / r.length, v["before"], "--k", label="velocity before impact")
            ax.set_xlabel("position on bridge x/l")
            ax.set_ylabel("deck velocity (m/s)")
            ax.set_title(f"Impact at x/l = {mid['xi']:.3f}, alpha = 0.64", fontsize=9)
            ax.legend(fontsize=8)
            save(fig, "fig12_velocity_distribution.png")
    return files

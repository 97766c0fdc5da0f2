"""``vbi-cosim report RESULT_DIR``: a reproduction's folder as one self-contained HTML file.

The figures inline (PNG as data URIs), the sweeps' and histories' numbers, the warnings,
the provenance and the project's readings of the paper (docs/readings.md): one file that
opens in a browser with no server and refers to nothing outside itself.  The reproduction
writes it as ``report.html`` beside its other files.
"""
from __future__ import annotations

import base64
import html
import json
import os
import re
from pathlib import Path

import markdown

from master.results import atomic_write

from .figures import read_results

__all__ = ["write_report", "REPORT_NAME", "FIGURE_CAPTIONS"]

REPORT_NAME = "report.html"
READINGS = Path(__file__).resolve().parents[1] / "docs" / "readings.md"
#: the paper's figure each PNG stands for (figures.draw_all's file names)
FIGURE_CAPTIONS = {
    "fig05_Dd_smooth.png": "Fig. 5: deflection amplification D_d against speed, smooth deck",
    "fig06_Dm_smooth.png": "Fig. 6: moment amplification D_m against speed, smooth deck",
    "fig07_Dd_rough.png": "Fig. 7: D_d against speed, rough deck",
    "fig08_Dm_rough.png": "Fig. 8: D_m against speed, rough deck",
    "fig09_impact_pulse.png": "Fig. 9: the matched impact pulse",
    "fig10_force_at_impact.png": "Fig. 10: the interaction force around separation and re-contact",
    "fig11_contact_force.png": "Fig. 11: the contact force over the crossing, three re-contact treatments",
    "fig12_velocity_distribution.png": "Fig. 12: the deck's velocity along the span at an impact",
    "fig13_Dd_separation.png": "Fig. 13: D_d with separation, three treatments",
    "fig14_Dm_separation.png": "Fig. 14: D_m with separation, three treatments",
    "fig15_separation_no_impact.png": "Fig. 15: where the wheel separates, without impact",
    "fig16_separation_impact.png": "Fig. 16: where the wheel separates, with impact",
    "fig17_separation_onset.png": "Fig. 17 (this project's): the separation onset against the time step",
}
_STYLE = """
body { font-family: sans-serif; max-width: 70em; margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.4 }
h1 { font-size: 1.6em } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 2em }
table { border-collapse: collapse; margin: .5em 0 1.5em } td, th { border: 1px solid #ccc; padding: .2em .5em }
th { background: #f2f2f2 } td.num { text-align: right; font-family: monospace }
figure { display: inline-block; margin: .5em; vertical-align: top; width: 31em }
figure img { width: 100% } figcaption { font-size: .9em; color: #444 }
pre { background: #f6f6f6; padding: .5em; overflow-x: auto; font-size: .85em }
.warning { background: #fff4e0; border-left: 4px solid #e0a030; padding: .3em .6em; margin: .3em 0 }
"""


def write_report(result_dir, out=None) -> Path:
    """Write the report of the reproduction in ``result_dir`` (default
    RESULT_DIR/report.html); returns its path.  ParameterError('result_dir', ...) if the
    folder is not a reproduction's (figures.read_results)."""
    data = read_results(result_dir)
    summary = data["summary"]
    out = Path(result_dir) / REPORT_NAME if out is None else Path(out)
    parts = [f"<h1>Vehicle&ndash;bridge interaction with separation and impact: {html.escape(_title(summary))}</h1>",
             _warnings(summary), _figures(result_dir, summary), _sweeps(summary), _histories(summary),
             _provenance(summary), _readings()]
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>vbi-cosim report</title>"
            f"<style>{_STYLE}</style></head><body>\n" + "\n".join(p for p in parts if p) + "\n</body></html>\n")
    atomic_write(out, page)
    return out


def _title(summary) -> str:
    solver = summary.get("solver", "")
    return f"the paper's numerical example ({solver} solver)" if solver else "the paper's numerical example"


def _warnings(summary) -> str:
    """Every sanity warning once, with the number of runs that gave it."""
    counts = {}
    runs = [row for rows in summary.get("sweeps", {}).values() for row in rows] + list(summary.get("histories", {}).values())
    for run in runs:
        for warning in dict.fromkeys(run.get("warnings", ())):
            counts[warning] = counts.get(warning, 0) + 1
    if not counts:
        return ""
    items = "".join(f"<div class=\"warning\">{html.escape(w)} <em>({k} of {len(runs)} runs)</em></div>"
                    for w, k in counts.items())
    return f"<h2 id=\"warnings\">Warnings</h2>\n{items}"


def _figures(result_dir, summary) -> str:
    names = sorted((f for f in summary.get("files", []) if f.endswith(".png")), key=os.path.basename)   # Fig. 5 first
    figs = []
    for name in names:
        path = Path(result_dir) / name
        if not path.is_file():
            continue
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        caption = FIGURE_CAPTIONS.get(os.path.basename(name), os.path.basename(name))
        figs.append(f"<figure><img alt=\"{html.escape(caption)}\" src=\"data:image/png;base64,{data}\">"
                    f"<figcaption>{html.escape(caption)} ({html.escape(os.path.basename(name))})</figcaption></figure>")
    return "<h2 id=\"figures\">Figures</h2>\n" + "\n".join(figs) if figs else ""


def _number(value, digits=4) -> str:
    return "&ndash;" if value is None else f"{value:.{digits}f}"


def _sweeps(summary) -> str:
    out = ["<h2 id=\"sweeps\">Sweeps</h2>"]
    for name, rows in summary.get("sweeps", {}).items():
        body = "".join(
            f"<tr><td class=\"num\">{row['alpha']:.2f}</td><td>{html.escape(str(row['recontact']))}</td>"
            f"<td class=\"num\">{_number(row['Dd'])}</td><td class=\"num\">{_number(row['Dm'])}</td>"
            f"<td class=\"num\">{_number(row['min_contact_force_ratio'])}</td><td class=\"num\">{row['n_separations']}"
            f"</td><td class=\"num\">{row.get('n_impacts', '')}</td><td>"
            + ", ".join(f"{a:.4f}&ndash;{b:.4f}" for a, b in row.get("separations", [])) + "</td></tr>"
            for row in rows)
        out.append(f"<h3>{html.escape(name)}</h3><table><tr><th>&alpha;</th><th>re-contact</th><th>D_d</th>"
                   "<th>D_m</th><th>min p_c/W</th><th>separations</th><th>impacts</th><th>separated over x/l</th></tr>"
                   f"{body}</table>")
    return "\n".join(out) if len(out) > 1 else ""


def _histories(summary) -> str:
    rows = []
    for treatment, meta in summary.get("histories", {}).items():
        seps = ", ".join(f"{s['xi_start']:.4f}&ndash;{s['xi_end']:.4f}" for s in meta.get("separations", []))
        imps = ", ".join(f"x/l {i['xi']:.4f}: {i.get('impulse', 0.0):.4g} N s" for i in meta.get("impacts", []))
        rows.append(f"<tr><td>{html.escape(treatment)}</td><td class=\"num\">{meta['alpha']:.2f}</td>"
                    f"<td class=\"num\">{_number(meta['Dd'])}</td><td class=\"num\">{_number(meta['Dm'])}</td>"
                    f"<td>{seps or 'none'}</td><td>{imps or 'none'}</td></tr>")
    if not rows:
        return ""
    return ("<h2 id=\"histories\">Histories (Figs. 9&ndash;12)</h2><table><tr><th>re-contact</th><th>&alpha;</th>"
            "<th>D_d</th><th>D_m</th><th>separated over x/l</th><th>impacts</th></tr>" + "".join(rows) + "</table>")


def _provenance(summary) -> str:
    prov = summary.get("provenance")
    if not prov:
        return ""
    plain = {k: v for k, v in prov.items() if not isinstance(v, dict)}
    table = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>" for k, v in plain.items())
    nested = {k: v for k, v in prov.items() if isinstance(v, dict)}
    return (f"<h2 id=\"provenance\">Provenance</h2><table>{table}</table>"
            f"<pre>{html.escape(json.dumps(nested, indent=1))}</pre>")


def _readings() -> str:
    """docs/readings.md as HTML, its links to other files made plain text (the report refers
    to nothing outside itself; anchors within it stay)."""
    if not READINGS.is_file():
        return ("<h2 id=\"readings\">Readings of the paper</h2><p>docs/readings.md is not installed with this copy "
                "of the package (a checkout has it).</p>")
    body = markdown.markdown(READINGS.read_text(encoding="utf-8"), extensions=["tables", "fenced_code", "toc"])
    body = re.sub(r"<a href=\"(?!#)[^\"]*\">(.*?)</a>", r"\1", body, flags=re.S)
    body = re.sub(r"<h1>(.*?)</h1>", r"<h2 id=\"readings\">\1</h2>", body, count=1, flags=re.S)
    return body

"""End to end: the default command (``vbi-cosim`` = the reproduction) on the quick grid writes
every figure, the figures show exactly the CSV/JSON numbers, and ``vbi-cosim plot`` redraws
the same files from them."""
import json
import os

import numpy as np
import pytest

from vbi_cosim.cli import main
from vbi_cosim.figures import FIGURES, draw_all, read_history_csv, read_results, read_sweep_csv
from master.fmu_system import solve_cosim
from vbi_cosim.reproduce import HISTORY_ALPHA, QUICK_SWEEPS
from master.scenario import paper_scenario

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert main(["--out", str(out), "--quick", "--workers", "1"]) == 0
    with open(out / "summary.json") as fh:
        summary = json.load(fh)
    return out, summary


def test_every_figure_is_written(results):
    import matplotlib.image as mpimg

    out, summary = results
    for name in FIGURES:
        path = out / name
        assert path.is_file() and path.read_bytes()[:8] == PNG, name
        image = mpimg.imread(path)
        assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 300, name
        assert image[..., :3].std() > 0.05, f"{name} is blank"
    listed = {os.path.basename(f) for f in summary["files"]}
    assert listed == {p.name for p in out.iterdir()}          # every file listed, nothing else written
    assert set(FIGURES) <= listed and "summary.json" in listed


def test_csv_equals_summary_json(results):
    out, summary = results
    assert set(summary["sweeps"]) == set(QUICK_SWEEPS)
    for name, (rough, alphas, treatments) in QUICK_SWEEPS.items():
        rows = read_sweep_csv(out / f"{name}.csv")
        assert [(r["recontact"], r["alpha"]) for r in rows] == [(t, float(a)) for t in treatments for a in alphas]
        as_json = [{k: v for k, v in row.items() if k not in ("wall_s", "warnings")} for row in summary["sweeps"][name]]
        assert rows == [{k: (list(map(list, v)) if k == "separations" else v) for k, v in r.items()} for r in as_json]


def test_the_summary_says_where_it_came_from(results):
    """provenance: the version (and commit of a checkout), when, the solver, each sweep's
    grid, base scenario (the paper's ratios and the roughness reading) and wall time; the
    files relative to the folder; every run's sanity warnings (the paper's 8 modes give the
    mid-span moment 5 % low)."""
    out, summary = results
    prov = summary["provenance"]
    assert prov["version"] and prov["created"].endswith("+00:00") and prov["solver"] == {"name": "cosim"}
    assert set(prov["sweeps"]) == set(QUICK_SWEEPS)
    for name, (rough, alphas, treatments) in QUICK_SWEEPS.items():
        sweep = prov["sweeps"][name]
        assert sweep["alphas"] == list(alphas) and sweep["treatments"] == list(treatments) and sweep["wall_s"] > 0
        scenario = sweep["scenario"]
        assert (scenario["kappa"], scenario["kappa0"], scenario["Omega"], scenario["zeta_v"]) == (0.5, 0.25, 3.0, 0.125)
        assert (scenario["n_modes"], scenario["steps"], scenario["integrator"], scenario["theta"]) == (8, 200, "wilson", 1.4)
        assert ("roughness_reading" in scenario) == rough
    assert all(not os.path.isabs(f) and (out / f).is_file() for f in summary["files"])
    rows = [row for rows in summary["sweeps"].values() for row in rows]
    assert all(any("5.0% low" in w for w in row["warnings"]) for row in rows)


def test_numbers_are_the_solvers(results):
    """A sweep row and a history re-computed directly: bit for bit the files' numbers."""
    out, summary = results
    row = next(r for r in summary["sweeps"]["fig13-16_rough"] if r["alpha"] == 0.7 and r["recontact"] == "no-impact")
    r = solve_cosim(paper_scenario(0.7, rough=True, recontact="no-impact"))   # the default solver
    assert (row["Dd"], row["Dm"], row["min_contact_force_ratio"]) == (r.Dd, r.Dm, r.min_contact_force_ratio)
    assert row["separations"] == [[s["xi_start"], s["xi_end"]] for s in r.separations] and row["n_separations"] == 2
    h = solve_cosim(paper_scenario(HISTORY_ALPHA, rough=True, recontact="ignore"))
    back = read_history_csv(out / "fig10-11_history_ignore.csv")
    for name in ("t", "w", "M", "pc", "y1", "y2", "x", "mode"):
        np.testing.assert_array_equal(back[name], getattr(h, name), err_msg=name)
    meta = summary["histories"]["ignore"]
    assert (meta["Dd"], meta["length"], meta["crossing_time"]) == (h.Dd, h.length, h.crossing_time)


def test_paper_statements_on_the_quick_grid(results):
    """No separation at alpha = 0.55, separation at 0.64 and 0.7 (docs/readings.md, Roughness).  'ignore'
    records no separation at all (the contact force may go negative), so for it the sign of
    min p_c/W says whether the wheel would have left the deck."""
    _, summary = results
    rows = {(r["recontact"], r["alpha"]): r for r in summary["sweeps"]["fig13-16_rough"]}
    assert set(rows) == {(t, a) for t in ("ignore", "no-impact", "impact") for a in (0.55, 0.64, 0.7)}
    for treatment in ("no-impact", "impact"):
        assert rows[treatment, 0.55]["n_separations"] == 0 and rows[treatment, 0.55]["min_contact_force_ratio"] > 0
        assert rows[treatment, 0.64]["n_separations"] > 0 and rows[treatment, 0.7]["n_separations"] > 0
    assert rows["ignore", 0.55]["min_contact_force_ratio"] > 0
    assert rows["ignore", 0.64]["min_contact_force_ratio"] < 0 and rows["ignore", 0.7]["min_contact_force_ratio"] < 0
    below = summary["sweeps"]["fig07-08_rough"]          # alpha 0.2, 0.4: the wheel stays on the deck
    assert [r["alpha"] for r in below] == [0.2, 0.4] and all(r["min_contact_force_ratio"] > 0 for r in below)
    assert rows["impact", 0.64]["n_impacts"] == len(summary["fig12_velocity"]) == 3


def test_figures_show_the_files_numbers(results, tmp_path):
    out, summary = results
    drawn = {}
    draw_all(tmp_path, read_results(out), record=drawn)
    assert set(drawn) == set(FIGURES)
    sweeps = summary["sweeps"]
    for key, names in (("fig05-08_smooth", ("fig05_Dd_smooth.png", "fig06_Dm_smooth.png")),
                       ("fig07-08_rough", ("fig07_Dd_rough.png", "fig08_Dm_rough.png"))):
        reference = read_sweep_csv(out / summary["references"][key]["file"])
        force = summary["references"][key]["moving_force"]
        for qty, name in zip(("Dd", "Dm"), names):
            present, converged, moving = drawn[name]       # the paper's settings, a converged run, the force
            np.testing.assert_array_equal(present["x"], [r["alpha"] for r in sweeps[key]])
            np.testing.assert_array_equal(present["y"], [r[qty] for r in sweeps[key]])
            assert "8 modes, 200 steps" in present["label"] and "16 modes, 400 steps" in converged["label"]
            np.testing.assert_array_equal(converged["y"], [r[qty] for r in reference])
            np.testing.assert_array_equal(moving["x"], force["alphas"])
            np.testing.assert_array_equal(moving["y"], force[qty])
    rows = sweeps["fig13-16_rough"]
    for qty, name in (("Dd", "fig13_Dd_separation.png"), ("Dm", "fig14_Dm_separation.png")):
        lines = drawn[name]
        assert len(lines) == 3
        for line, treatment in zip(lines, ("ignore", "no-impact", "impact")):
            np.testing.assert_array_equal(line["y"], [r[qty] for r in rows if r["recontact"] == treatment])
    for treatment, name in (("no-impact", "fig15_separation_no_impact.png"), ("impact", "fig16_separation_impact.png")):
        segments = [(tuple(line["x"]), line["y"][0]) for line in drawn[name]]
        # every alpha computed as a grey row across the span, then its separations
        assert segments == [seg for r in rows if r["recontact"] == treatment
                            for seg in [((0.0, 1.0), r["alpha"])] + [(tuple(s), r["alpha"]) for s in r["separations"]]]
        assert any(s != (0.0, 1.0) for s, _ in segments), name
    onset = read_sweep_csv(out / summary["separation_onset"]["file"])
    lines = drawn["fig17_separation_onset.png"]
    for steps in summary["separation_onset"]["steps"]:
        curve = next(line for line in lines if line["label"] == f"{steps} steps")
        sel = [r for r in onset if r["steps"] == steps]
        np.testing.assert_array_equal(curve["y"], [r["min_contact_force_ratio"] for r in sel])
        marked = [line for line in lines if line["label"] == f"{steps} steps: separates"]
        assert [list(m["x"]) for m in marked] == ([[r["alpha"] for r in sel if r["n_separations"]]]
                                                  if any(r["n_separations"] for r in sel) else [])
    v = paper_scenario(0.64, rough=True).vehicles[0]
    W = (v.M1 + v.M2) * 9.81     # the paper's force ratio is p_c / ((m1 + m2) g)
    for line, treatment in zip(drawn["fig11_contact_force.png"], ("ignore", "no-impact", "impact")):
        h = read_history_csv(out / summary["histories"][treatment]["file"])
        t, step = h["t"], summary["histories"][treatment]["crossing_time"] / 200
        k = np.round(t / step)
        grid = (np.abs(t - k * step) <= 1e-6 * step) & np.r_[True, k[1:] != k[:-1]]
        on = grid & (h["x"][0] >= 0) & (h["mode"][0] != 4)
        assert on.sum() >= 195   # a grid point inside an impact phase or at the exit instant is not sampled
        np.testing.assert_array_equal(line["x"], h["x"][0, on] / 25.0)
        np.testing.assert_allclose(line["y"], h["pc"][0, on] / W, rtol=1e-15)
    first = summary["histories"]["impact"]["impacts"][0]
    line = drawn["fig10_force_at_impact.png"][0]
    assert line["label"] == "contact force" and line["x"][0] <= first["t"] <= line["x"][-1]
    marks = {m["label"]: m["x"][0] for m in drawn["fig10_force_at_impact.png"][1:]}
    assert marks["re-contact"] == first["t"]                 # the first impact in the window, marked
    (pulse,) = drawn["fig09_impact_pulse.png"]
    weight = W
    # (measured: equal, and 1.2e-14 apart)
    assert pulse["y"].max() == pytest.approx(first["p_im"] / weight, rel=1e-13) and pulse["y"][0] == 0.0
    assert pulse["y"][-1] == pytest.approx(first["p_c0"] / weight, rel=1e-13)
    after, before, point = drawn["fig12_velocity_distribution.png"][:3]
    mid = min(summary["fig12_velocity"], key=lambda v: abs(v["xi"] - 0.5))
    np.testing.assert_array_equal(after["y"], mid["after"])
    np.testing.assert_array_equal(before["y"], mid["before"])
    assert point["x"][0] == mid["xi"]


def test_the_separation_onset_is_found_below_the_papers_steps(results):
    """The finding of Fig. 17: on the rough deck alpha = 0.48 and 0.49 keep contact at the
    paper's 200 steps and separate near x/l = 0.91 from 400 steps on (measured to 1600: the
    same), which the paper's statement 'no separation up to 0.5' rests on."""
    out, summary = results
    rows = {(r["steps"], r["alpha"]): r for r in read_sweep_csv(out / summary["separation_onset"]["file"])}
    assert all(rows[200, a]["n_separations"] == 0 for a in (0.48, 0.49))
    for a in (0.48, 0.49):
        (start, end), = rows[400, a]["separations"]
        assert 0.90 < start < end < 0.94 and rows[400, a]["min_contact_force_ratio"] == 0.0


def test_plot_redraws_the_same_files(results, tmp_path, capsys):
    out, _ = results
    capsys.readouterr()
    assert main(["plot", str(out), "--dest", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(os.path.basename(p) for p in printed) == sorted(FIGURES)
    for name in FIGURES:
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes(), name


def test_plot_bad_folder_is_one_line(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"vbi-cosim: error: result_dir = {str(tmp_path)!r}: no summary.json")
    (tmp_path / "summary.json").write_text(json.dumps({"sweeps": {"fig05-08_smooth": []}}))
    assert main(["plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fig05-08_smooth.csv" in err[0]


def test_the_monolithic_reproduction_keeps_the_cosim_results(tmp_path, monkeypatch, capsys):
    """`vbi-cosim --solver monolithic` writes into results-monolithic/, not over results/."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "summary.json").write_text('{"solver": "cosim"}')
    assert main(["--solver", "monolithic", "--quick", "--workers", "1"]) == 0
    out, err = capsys.readouterr()
    assert [p.name for p in (tmp_path / "results").iterdir()] == ["summary.json"]
    assert (tmp_path / "results" / "summary.json").read_text() == '{"solver": "cosim"}'
    folder = tmp_path / "results-monolithic"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["solver"] == "monolithic"
    assert {os.path.basename(f) for f in summary["files"]} == {p.name for p in folder.iterdir()}
    assert set(FIGURES) <= {p.name for p in folder.iterdir()}
    assert err.splitlines()[0] == ("Reproducing Cheng et al. (1999), section 3, with the monolithic solver, "
                                   "into results-monolithic/ ...")
    assert out.endswith(f"\nwrote {len(summary['files'])} files into results-monolithic/\n")


@pytest.mark.parametrize("args, folder, solver", [
    ([], "results", "cosim"),
    (["--solver", "cosim"], "results", "cosim"),
    (["--solver", "monolithic"], "results-monolithic", "monolithic"),
    (["--solver", "monolithic", "--out", "results"], "results", "monolithic"),   # asked for: replaced
])
def test_the_reproductions_folder_per_solver(monkeypatch, capsys, args, folder, solver):
    import vbi_cosim.reproduce

    calls = []
    monkeypatch.setattr(vbi_cosim.reproduce, "reproduce",
                        lambda out, **kw: calls.append((out, kw)) or {"sweeps": {}, "files": []})
    assert main(args) == 0
    assert calls == [(folder, dict(workers=2, quick=False, solver=solver))]
    assert capsys.readouterr().out == f"\nwrote 0 files into {folder}/\n"


def _report(out):
    """(the report's text, its parsed elements: [(tag, attrs)], its visible text)."""
    from html.parser import HTMLParser

    class Collect(HTMLParser):
        def __init__(self):
            super().__init__()
            self.elements, self.text = [], []

        def handle_starttag(self, tag, attrs):
            self.elements.append((tag, dict(attrs)))

        def handle_data(self, data):
            self.text.append(data)

    text = (out / "report.html").read_text(encoding="utf-8")
    parser = Collect()
    parser.feed(text)
    return text, parser.elements, " ".join(parser.text)


def test_the_report_holds_every_figure_and_number_and_refers_to_nothing_outside(results):
    """report.html (the reproduction writes it; `vbi-cosim report` rewrites it): every figure
    inline, byte for byte the PNG file; every sweep row's D_d and D_m; the histories'
    events; the warnings; the provenance; the readings of the paper; no reference to another
    file, server or script."""
    import base64

    out, summary = results
    text, elements, visible = _report(out)
    images = [attrs["src"] for tag, attrs in elements if tag == "img"]
    pngs = sorted((f for f in summary["files"] if f.endswith(".png")), key=os.path.basename)   # in figure order
    assert len(images) == len(pngs)
    for name, src in zip(pngs, images):
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]) == (out / name).read_bytes(), name
    for rows in summary["sweeps"].values():
        for row in rows:
            assert f"{row['Dd']:.4f}" in visible and f"{row['Dm']:.4f}" in visible
    for meta in summary["histories"].values():
        for sep in meta["separations"]:
            assert f"{sep['xi_start']:.4f}" in visible
    assert "5.0% low" in visible and summary["provenance"]["version"] in visible and "Provenance" in visible
    assert "Readings of the paper adopted by vbi-cosim" in visible and "Equilibrium co-ordinates" in visible
    for tag, attrs in elements:
        for key in ("src", "href"):
            if key in attrs:
                assert attrs[key].startswith(("data:", "#")), (tag, attrs[key][:80])
        assert not (tag == "link" or (tag == "script" and "src" in attrs)), tag
    again = out / "again.html"
    assert main(["report", str(out), "--html", str(again)]) == 0
    assert again.read_text(encoding="utf-8").count("<img") == len(pngs)
    again.unlink()


def test_the_report_renders_in_a_browser(results, tmp_path):
    """Headless Chromium (Debian's package) draws the report: a screenshot that is not blank."""
    import shutil
    import subprocess

    import matplotlib.image as mpimg

    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no Chromium here (Debian: apt-get install chromium): the report is checked by parsing only")
    out, _ = results
    shot = tmp_path / "report.png"
    subprocess.run([browser, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    "--window-size=1200,2400", f"--screenshot={shot}", (out / "report.html").as_uri()],
                   capture_output=True, timeout=120, check=False)
    assert shot.is_file(), "Chromium wrote no screenshot"
    image = mpimg.imread(shot)
    assert image.shape[0] >= 2000 and image.shape[1] >= 1000 and image[..., :3].std() > 0.05

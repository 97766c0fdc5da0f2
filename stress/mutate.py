#!/usr/bin/env python3
"""Mutation run: apply the curated one-line mutations of stress/mutations.py, one at a time,
to a scratch copy of the working tree and check that the relevant tests fail.

    .venv/bin/python stress/mutate.py [--only ID ...] [--jobs N] [--timeout S] [--keep] [--list]

Steps:

1. copy the working tree (``git ls-files --cached --others --exclude-standard``: tracked and
   new files with their uncommitted edits) into one scratch folder
   per job; each copy builds its own FMUs (fmus/build.py puts them under the checkout it is
   imported from) and is run with its own packages first on
   PYTHONPATH, ahead of the editable install;
2. check every selected entry: the file exists, ``original`` occurs exactly once, the
   mutated file still compiles -- else stop (the list is out of date);
3. check the scratch copy is what the tests run: imports resolve into it, and a canary
   (a broken vehicle kernel) makes the vehicle FMU's tests fail;
4. baseline: the union of the selected tests on the unmutated copy must pass, else stop
   (``--deselect-baseline-failures`` leaves the failing tests out instead and says so);
5. each mutation: apply, run its tests (``pytest -x``) with a timeout, restore.  Killed =
   the tests failed, errored or timed out; SURVIVED = they passed.

Progress goes to stderr; the table and the score "killed K of N" to stdout.  Exit status
0 if every mutation was killed, 1 if any survived, 2 if the run could not be scored.
Not part of CI (see stress/README.md).
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MUTATIONS_FILE = ROOT / "stress" / "mutations.py"
PACKAGE_DIRS = ("",)     # PYTHONPATH entries inside a copy
PACKAGES = {"master": "master", "vbi_kernels": "vbi_kernels", "fmus": "fmus", "vbi_cosim": "vbi_cosim"}
# the canary: appended to the vehicle kernel, it must make the vehicle FMU's tests fail
CANARY_FILE = "vbi_kernels/vehicle/model.py"
CANARY_CODE = ("\n\ndef contact_force(M1, M2, y1dd, y2dd, g=GRAVITY):   # stress/mutate.py canary\n"
               "    return 2.0 * ((M1 + M2) * g + M1 * y1dd + M2 * y2dd)\n")
CANARY_TESTS = ("tests/test_fmu_vehicle.py",)
# when git is not available: what a copy leaves out
IGNORE = shutil.ignore_patterns(".git", ".venv", "venv", "build", "__pycache__", "*.pyc", ".pytest_cache",
                                ".hypothesis", "*.egg-info", "results", "sweep", "*.tmp*")
_print_lock = threading.Lock()
_children: set = set()


def say(*args):
    with _print_lock:
        print(*args, file=sys.stderr, flush=True)


# -- the list ----------------------------------------------------------------------------------
def load_mutations(path=MUTATIONS_FILE):
    spec = importlib.util.spec_from_file_location("vbi_stress_mutations", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # dataclasses need the module registered
    spec.loader.exec_module(module)
    return list(module.MUTATIONS)


def check_entry(m, root: Path):
    """'' if the entry applies to the tree at ``root``, else what is wrong with it."""
    path = root / m.file
    if not path.is_file():
        return f"file {m.file} not found"
    if "\n" in m.original or "\n" in m.replacement:
        return "original and replacement must be one line"
    if m.original == m.replacement:
        return "replacement equals the original"
    if not m.tests:
        return "no tests given"
    text = path.read_text(encoding="utf-8")
    count = text.count(m.original)
    if count != 1:
        return f"original text {'NOT FOUND' if count == 0 else f'NOT UNIQUE ({count} times)'} in {m.file}"
    if path.suffix == ".py":
        try:
            compile(text.replace(m.original, m.replacement), str(path), "exec")
        except SyntaxError as exc:
            return f"the mutated file does not compile: {exc}"
    return ""


# -- scratch copies ------------------------------------------------------------------------------
def tree_files(src: Path):
    """Relative paths of the working tree's files (tracked + untracked, not ignored), or None."""
    env = dict(os.environ, GIT_OPTIONAL_LOCKS="0")   # read-only: never touch the index
    try:
        out = subprocess.run(["git", "-C", str(src), "ls-files", "-z", "--cached", "--others",
                              "--exclude-standard"], capture_output=True, check=True, env=env).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    return sorted({os.fsdecode(p) for p in out.split(b"\0") if p})


def snapshot(src: Path, dst: Path) -> int:
    """Copy the working tree at ``src`` (uncommitted edits included) to ``dst``."""
    files = tree_files(src)
    if files is None:
        say("mutate: git not available: copying the folder (without .git, .venv, build, caches)")
        shutil.copytree(src, dst, symlinks=True, ignore=IGNORE)
        return sum(1 for _ in dst.rglob("*"))
    dst.mkdir(parents=True, exist_ok=True)
    n = 0
    for rel in files:
        s, d = src / rel, dst / rel
        if not os.path.lexists(s):        # deleted in the working tree, not yet in the index
            continue
        d.parent.mkdir(parents=True, exist_ok=True)
        if s.is_file():
            shutil.copy2(s, d)
        n += 1
    return n


def run_env(copy: Path) -> dict:
    env = dict(os.environ)
    paths = [str(copy / p) if p else str(copy) for p in PACKAGE_DIRS]
    if env.get("PYTHONPATH"):
        paths.append(env["PYTHONPATH"])
    env.update(PYTHONPATH=os.pathsep.join(paths), PYTHONDONTWRITEBYTECODE="1", MPLBACKEND="Agg",
               OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env.pop("PYTHONPYCACHEPREFIX", None)
    return env


def clear_caches(copy: Path):
    for d in list(copy.rglob("__pycache__")):
        shutil.rmtree(d, ignore_errors=True)


def check_imports(python, copy: Path):
    """'' if the copy's packages are the ones imported there, else the problem."""
    code = ("import json, os, master, vbi_kernels, fmus, vbi_cosim\n"
            "print(json.dumps({m.__name__: os.path.realpath(os.path.dirname(m.__file__)) "
            "for m in (master, vbi_kernels, fmus, vbi_cosim)}))")
    done = subprocess.run([python, "-c", code], cwd=copy, env=run_env(copy), capture_output=True, text=True)
    if done.returncode:
        return f"importing the packages failed:\n{done.stderr[-2000:]}"
    found = json.loads(done.stdout.strip().splitlines()[-1])
    real = copy.resolve()
    for name, rel in PACKAGES.items():
        if Path(found[name]) != real / rel:
            return f"{name} is imported from {found[name]}, not from the copy {real / rel}"
    return ""


# -- running pytest ----------------------------------------------------------------------------------
def existing(tests, copy: Path, note=None):
    """The selection without entries whose file does not exist in the copy."""
    kept = [t for t in tests if (copy / t.split("::")[0]).exists()]
    if note is not None and len(kept) < len(tests):
        note(f"not in the tree, left out: {', '.join(t for t in tests if t not in kept)}")
    return kept


def run_pytest(python, copy: Path, tests, timeout, log: Path, junit: Path, *, stop_first=True, deselect=()):
    """(status, seconds, failures, output tail): status 'passed', 'failed', 'timeout' or 'empty'."""
    cmd = [python, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--tb=short", "-rfE",
           f"--junitxml={junit}", *(["-x"] if stop_first else []),
           *(f"--deselect={d}" for d in deselect), *tests]
    start = time.monotonic()
    with open(log, "w") as out:
        out.write(" ".join(cmd) + "\n\n")
        out.flush()
        proc = subprocess.Popen(cmd, cwd=copy, env=run_env(copy), stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
        _children.add(proc)
        try:
            rc = proc.wait(timeout=timeout)
            status = {0: "passed", 5: "empty"}.get(rc, "failed")
        except subprocess.TimeoutExpired:
            kill_group(proc)
            status = "timeout"
        finally:
            _children.discard(proc)
    seconds = time.monotonic() - start
    text = log.read_text(errors="replace")
    failures = re.findall(r"^(?:FAILED|ERROR) (\S+)(?: - (.*))?$", text, re.M)
    if not failures and status == "failed":
        failures = junit_failures(junit)
    if status == "failed" and not failures:
        failures = [("(pytest exit status %d)" % rc, text.strip().splitlines()[-1] if text.strip() else "")]
    return status, seconds, failures, text[-3000:]


def kill_group(proc):
    """End a pytest run this script started (its own process group, by its id)."""
    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 10)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def junit_cases(junit: Path):
    """[(node id, seconds, failed)] from a junit XML file ([] if missing or unreadable)."""
    try:
        tree = ET.parse(junit)
    except (OSError, ET.ParseError):
        return []
    cases = []
    for case in tree.iter("testcase"):
        cls, name = case.get("classname", ""), case.get("name", "")
        if not cls:                              # a collection error: name is the module
            node = name.replace(".", "/") + ".py"
        else:
            parts = cls.split(".")
            i = next((k for k, p in enumerate(parts) if p.startswith("test")), len(parts) - 1)
            node = "::".join(["/".join(parts[:i + 1]) + ".py", *parts[i + 1:], name])
        failed = any(child.tag in ("failure", "error") for child in case)
        cases.append((node, float(case.get("time", 0.0) or 0.0), failed))
    return cases


def junit_failures(junit: Path):
    return [(node, "") for node, _, failed in junit_cases(junit) if failed]


def in_selection(node: str, entry: str) -> bool:
    if "::" not in entry:
        return node.split("::")[0] == entry
    return node == entry or node.startswith(entry + "[") or node.startswith(entry + "::")


def union(selections):
    """One pytest argument list covering all selections (a whole file absorbs its node ids)."""
    files = {t for sel in selections for t in sel if "::" not in t}
    nodes = {t for sel in selections for t in sel if "::" in t and t.split("::")[0] not in files}
    return sorted(files) + sorted(nodes)


# -- a worker: one scratch copy, mutations one at a time ------------------------------------------------
class Worker:
    def __init__(self, index, copy: Path, logs: Path, python):
        self.index, self.copy, self.logs, self.python = index, copy, logs, python

    def mutate(self, file, transform):
        """Context: the file rewritten by transform(text), restored afterwards."""
        worker = self

        class _Ctx:
            def __enter__(self):
                self.path = worker.copy / file
                self.data = self.path.read_bytes()
                self.path.write_text(transform(self.data.decode("utf-8")), encoding="utf-8")
                return self

            def __exit__(self, *exc):
                self.path.write_bytes(self.data)
                clear_caches(worker.copy)
                return False
        return _Ctx()

    def run(self, name, tests, timeout, **kw):
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name)
        return run_pytest(self.python, self.copy, tests, timeout, self.logs / f"{safe}.log",
                          self.logs / f"{safe}.xml", **kw)


def fmt_seconds(s):
    return f"{s:.0f}" if s >= 10 else f"{s:.1f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()),
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="Run it in the background: the whole list is budgeted at 30-60 min on 2 cores "
                                            "(see stress/README.md).")
    parser.add_argument("--only", nargs="+", metavar="ID", help="run only these mutations")
    parser.add_argument("--list", action="store_true",
                        help="list the mutations and whether each applies to the working tree, then exit")
    parser.add_argument("--jobs", type=int, default=1, help="mutations run in parallel, one scratch copy each (default 1)")
    parser.add_argument("--timeout", type=float, default=None,
                        help="seconds per mutation (default: 4 x its tests' baseline time + 60, at least 180)")
    parser.add_argument("--keep", action="store_true", help="keep the scratch folder (copies and logs)")
    parser.add_argument("--scratch", default=None, help="folder for the scratch copies (default: a new temp folder)")
    parser.add_argument("--deselect-baseline-failures", action="store_true",
                        help="leave tests that fail unmutated out of the selections (reported) instead of stopping")
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    parser.add_argument("--python", default=sys.executable, help="interpreter with the test dependencies")
    args = parser.parse_args(argv)
    started = time.monotonic()

    try:
        mutations = load_mutations()
    except Exception as exc:   # noqa: BLE001 - report the broken list in one line
        say(f"mutate: cannot load {MUTATIONS_FILE}: {exc!r}")
        return 2
    ids = [m.id for m in mutations]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        say(f"mutate: duplicate ids in {MUTATIONS_FILE.name}: {', '.join(dup)}")
        return 2
    if args.only:
        unknown = [i for i in args.only if i not in ids]
        if unknown:
            say(f"mutate: unknown id(s) {', '.join(unknown)}; --list shows them")
            return 2
        mutations = [m for m in mutations if m.id in args.only]

    if args.list:
        bad = 0
        for m in mutations:
            problem = check_entry(m, ROOT)
            bad += bool(problem)
            print(f"{m.id:38s} {m.kind:10s} {m.file}  [{problem or 'ok'}]\n    {m.why}\n    tests: {' '.join(m.tests)}")
        print(f"{len(mutations)} mutations, {bad} out of date")
        return 2 if bad else 0
    if args.jobs < 1:
        say("mutate: --jobs must be >= 1")
        return 2

    scratch = Path(args.scratch) if args.scratch else Path(tempfile.mkdtemp(prefix="vbi-mutate-"))
    scratch.mkdir(parents=True, exist_ok=True)
    logs = scratch / "logs"
    logs.mkdir(exist_ok=True)
    workers = []
    try:
        return _run(args, mutations, scratch, logs, workers, started)
    except KeyboardInterrupt:
        say("mutate: interrupted")
        for proc in list(_children):
            kill_group(proc)
        return 2
    finally:
        if args.keep:
            say(f"mutate: scratch copies and logs kept in {scratch}")
        else:
            shutil.rmtree(scratch, ignore_errors=True)


def _run(args, mutations, scratch, logs, workers, started) -> int:
    # 1. the copies
    first = scratch / "w0"
    n = snapshot(ROOT, first)
    say(f"mutate: copied {n} files of the working tree to {first}")
    for i in range(1, args.jobs):
        shutil.copytree(first, scratch / f"w{i}", symlinks=True)
    workers.extend(Worker(i, scratch / f"w{i}", logs, args.python) for i in range(args.jobs))
    snap_texts = {m.file: (first / m.file).read_bytes() for m in mutations if (first / m.file).is_file()}

    # 2. the list against the copy
    problems = [(m.id, p) for m in mutations if (p := check_entry(m, first))]
    if problems:
        for mid, p in problems:
            say(f"mutate: {mid}: {p}")
        say(f"mutate: {len(problems)} entr{'y is' if len(problems) == 1 else 'ies are'} out of date: "
            f"update {MUTATIONS_FILE.relative_to(ROOT)} (the original text must be copied from the current code)")
        return 2
    selections = {m.id: existing(list(m.tests), first, note=lambda s, m=m: say(f"mutate: {m.id}: {s}"))
                  for m in mutations}
    empty = [mid for mid, sel in selections.items() if not sel]
    if empty:
        say(f"mutate: no test of the selection exists for {', '.join(empty)}")
        return 2

    # 3. the copies are what runs
    for w in workers:
        problem = check_imports(args.python, w.copy)
        if problem:
            say(f"mutate: copy {w.copy}: {problem}")
            return 2
    say("mutate: imports resolve into the copies (" + ", ".join(PACKAGES) + ")")
    w0 = workers[0]
    with w0.mutate(CANARY_FILE, lambda text: text + CANARY_CODE):
        status, seconds, failures, tail = w0.run("canary", list(CANARY_TESTS), 600)
    if status != "failed":
        say(f"mutate: the canary (a doubled contact force in the vehicle kernel) was not detected by "
            f"{' '.join(CANARY_TESTS)} ({status}): the tests do not run the copy's code\n{tail}")
        return 2
    say(f"mutate: canary detected in {fmt_seconds(seconds)} s ({failures[0][0]})")

    # 4. baseline: every selected test passes unmutated
    every = union(selections.values())
    parts = [every[i::args.jobs] for i in range(args.jobs)]
    say(f"mutate: baseline: {len(every)} test files/nodes on the unmutated copy ...")
    results = [None] * len(parts)

    def base(i):
        if parts[i]:
            results[i] = workers[i].run(f"baseline{i}", parts[i], None, stop_first=False)

    threads = [threading.Thread(target=base, args=(i,)) for i in range(len(parts))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    cases, failing = [], []
    for i, r in enumerate(results):
        if r is None:
            continue
        status, seconds, failures, tail = r
        cases += junit_cases(logs / f"baseline{i}.xml")
        if status == "failed":
            failing += [f for f, _ in failures]
        elif status != "passed":
            say(f"mutate: baseline part {i}: {status}\n{tail}")
            return 2
    deselect = ()
    if failing:
        for f in failing:
            users = [m.id for m in mutations if any(in_selection(f, e) for e in selections[m.id])]
            say(f"mutate: baseline FAILED: {f}  (selected for {', '.join(users) or '?'})")
        if not args.deselect_baseline_failures:
            say("mutate: the unmutated tests must pass before a mutation can be scored: fix them, or run with "
                "--deselect-baseline-failures to leave them out")
            return 2
        deselect = tuple(f for f in failing if "::" in f)
        say(f"mutate: {len(deselect)} failing test(s) left out of the selections (--deselect-baseline-failures)")
    base_time = {m.id: sum(s for node, s, _ in cases if any(in_selection(node, e) for e in selections[m.id]))
                 for m in mutations}
    say(f"mutate: baseline passed ({len(cases)} tests, {sum(s for _, s, _ in cases):.0f} s of test time)")

    # 5. the mutations
    todo = queue.Queue()
    for m in sorted(mutations, key=lambda m: -base_time[m.id]):   # longest first: better packing
        todo.put(m)
    outcome, done_count = {}, [0]

    def work(w):
        while True:
            try:
                m = todo.get_nowait()
            except queue.Empty:
                return
            timeout = args.timeout or max(180.0, 4.0 * base_time[m.id] + 60.0)
            with w.mutate(m.file, lambda text, m=m: text.replace(m.original, m.replacement, 1)):
                status, seconds, failures, tail = w.run(m.id, selections[m.id], timeout, deselect=deselect)
            if status == "failed":
                detail = failures[0][0] + (f" - {failures[0][1]}" if failures[0][1] else "")
            elif status == "timeout":
                detail = f"timeout after {timeout:.0f} s"
            elif status == "empty":
                detail = "no test ran (selection empty after deselection)"
            else:
                detail = ""
            killed = status in ("failed", "timeout")
            outcome[m.id] = dict(id=m.id, file=m.file, kind=m.kind, why=m.why, tests=selections[m.id],
                                 result="killed" if killed else ("SURVIVED" if status == "passed" else "not run"),
                                 status=status, seconds=round(seconds, 1), detail=detail)
            with _print_lock:
                done_count[0] += 1
                k = done_count[0]
            say(f"mutate: [{k}/{len(mutations)}] {m.id}: {outcome[m.id]['result']} in {fmt_seconds(seconds)} s"
                + (f"  ({detail[:120]})" if detail else ""))

    threads = [threading.Thread(target=work, args=(w,)) for w in workers]
    for t in threads:
        t.start()
    for t in threads:
        t.join()

    # the report
    rows = [outcome[m.id] for m in mutations]
    width = max(len(r["id"]) for r in rows)
    print(f"{'id':{width}s}  {'result':8s}  {'s':>5s}  failed test / note")
    for r in rows:
        print(f"{r['id']:{width}s}  {r['result']:8s}  {fmt_seconds(r['seconds']):>5s}  {r['detail'][:150]}")
    killed = sum(r["result"] == "killed" for r in rows)
    survived = [r["id"] for r in rows if r["result"] == "SURVIVED"]
    not_run = [r["id"] for r in rows if r["result"] == "not run"]
    wall = time.monotonic() - started
    print(f"killed {killed} of {len(rows)}" + (f"; survived: {', '.join(survived)}" if survived else "")
          + (f"; not run: {', '.join(not_run)}" if not_run else ""))
    print(f"wall time {wall / 60:.1f} min with --jobs {args.jobs}")
    # the live tree may have moved on during the run: say which entries need an update
    moved = [(m.id, p) for m in mutations if (p := check_entry(m, ROOT))]
    changed = sorted(f for f, data in snap_texts.items()
                     if not (ROOT / f).is_file() or (ROOT / f).read_bytes() != data)
    for mid, p in moved:
        print(f"note: {mid}: in the working tree now: {p} (update the entry)")
    if changed:
        print(f"note: changed in the working tree during the run (results are for the copy): {', '.join(changed)}")
    if deselect:
        print(f"note: left out as failing unmutated: {', '.join(deselect)}")
    if args.json:
        Path(args.json).write_text(json.dumps(dict(results=rows, killed=killed, total=len(rows), wall_s=round(wall),
                                                   jobs=args.jobs, moved=dict(moved), changed=changed,
                                                   deselected=list(deselect)), indent=2))
    return 1 if survived or not_run else 0


if __name__ == "__main__":
    sys.exit(main())

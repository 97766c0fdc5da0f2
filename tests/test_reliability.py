"""Exit codes over repeated runs: the co-simulation CLI must end with 0 every time.

pythonfmu 0.7.0 can abort a process at exit after an fmi2Fatal (a use-after-free in its C
wrapper); the slaves never raise into the wrapper, so no run may end otherwise than 0.
"""
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

RUNS = 50


def _run(_):
    proc = subprocess.run([sys.executable, "-m", "vbi_cosim", "run", "--preset", "paper-rough", "--alpha", "0.64",
                           "--steps", "30", "--json"], capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stderr[-500:]


def test_cosim_cli_exits_zero_fifty_times():
    with ThreadPoolExecutor(2) as pool:
        outcomes = list(pool.map(_run, range(RUNS)))
    bad = [(i, rc, err) for i, (rc, err) in enumerate(outcomes) if rc != 0]
    assert not bad, f"{len(bad)} of {RUNS} runs failed: {bad[:3]}"

"""The fuzzing properties of tests/test_fuzz.py with many more examples (random, not derandomized).

    /work/venv/bin/python stress/fuzz.py --examples 2000 [--only cli] [--seed 1]

Prints, per property, how many examples ran, the time and the failure (hypothesis's shrunk
example) if any; exit code 1 if a property failed.
"""
import argparse
import os
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=2000, help="examples per property (default 2000)")
    parser.add_argument("--only", default="", help="run only the properties whose name contains this")
    parser.add_argument("--seed", type=int, default=None, help="hypothesis seed (default: random)")
    args = parser.parse_args(argv)
    # read by tests/test_fuzz.py when it builds its settings: set before importing it
    os.environ["VBI_FUZZ_EXAMPLES"] = str(args.examples)
    os.environ["VBI_FUZZ_RANDOM"] = "1"
    sys.path[:0] = [str(ROOT), str(ROOT / "tests")]
    import hypothesis
    import test_fuzz

    failed = 0
    for prop in test_fuzz.PROPERTIES:
        if args.only not in prop.__name__:
            continue
        before = dict(test_fuzz.COUNTS)
        start = time.perf_counter()
        run = hypothesis.seed(args.seed)(prop) if args.seed is not None else prop
        try:
            run()
            status = "ok"
        except Exception:   # hypothesis re-raises the shrunk failing example
            failed += 1
            status = "FAILED\n" + traceback.format_exc(limit=-3)
        ran = {k: v - before.get(k, 0) for k, v in test_fuzz.COUNTS.items() if v != before.get(k, 0)}
        print(f"{prop.__name__}: {sum(ran.values())} examples (incl. shrinking) in "
              f"{time.perf_counter() - start:.1f} s: {status}", flush=True)
    print(f"{failed} propert{'y' if failed == 1 else 'ies'} failed")
    sys.stdout.flush()
    os._exit(1 if failed else 0)   # as tests/conftest.py: no interpreter finalisers after hosting FMUs


if __name__ == "__main__":
    main()

"""The test process ends with pytest's exit status every time.

After all results are reported, rare aborts at interpreter exit were seen here
("corrupted double-linked list" in OpenBLAS's exit handler after FMUs had been hosted in
the process, 3 in 130 runs of tests/test_fmu_hosts.py).  So the process is ended
deliberately once pytest has written everything, with pytest's own exit status.
"""
import os
import sys


def pytest_sessionfinish(session, exitstatus):
    session.config._vbi_exitstatus = int(exitstatus)


def pytest_unconfigure(config):
    status = getattr(config, "_vbi_exitstatus", None)
    if status is None or os.environ.get("VBI_NORMAL_EXIT"):
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)

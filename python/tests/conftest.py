"""Shared test helpers."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest


def _peak_rss_growth(setup: str, run: str, timeout: float = 300.0) -> tuple[float, object]:
    """Run ``setup`` then ``run`` (Python source) in a fresh interpreter and
    return (the peak RSS during ``run`` above the RSS it started from, in MiB;
    the value ``run`` assigned to ``result``).

    The peak-RSS mark never goes down by itself, so measured inside the test
    process it would hide any growth below what earlier tests (or the setup)
    reached. In a fresh process, after the setup, freed memory is returned to
    the system (malloc_trim) and the mark is reset (Linux: ``clear_refs`` 5),
    so VmHWM afterwards is the peak of ``run`` alone, as benchmarks/run.py
    measures it.
    """
    script = "\n".join([
        textwrap.dedent(setup),
        "import ctypes as _ctypes, gc as _gc, json as _json",
        "def _status(key):",
        "    for line in open('/proc/self/status'):",
        "        if line.startswith(key + ':'):",
        "            return int(line.split()[1])  # KiB",
        "_gc.collect()",
        "_ctypes.CDLL('libc.so.6').malloc_trim(0)",
        "open('/proc/self/clear_refs', 'w').write('5')",
        "_before = _status('VmRSS')",
        # The reset must have taken (some containers ignore clear_refs): else the
        # mark would still hold the setup's peak.
        "if _status('VmHWM') - _before >= 8 * 1024:",
        "    raise SystemExit(77)",
        textwrap.dedent(run),
        "_grown = (_status('VmHWM') - _before) / 1024",
        "print(_json.dumps({'grown_mib': _grown, 'result': result}))",
    ])
    if not sys.platform.startswith("linux"):
        pytest.skip("the peak-RSS measurement needs Linux's /proc/self/clear_refs")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout)
    if out.returncode == 77:
        pytest.skip("this kernel did not reset the peak-RSS mark (/proc/self/clear_refs)")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout.strip().splitlines()[-1])
    return data["grown_mib"], data["result"]


@pytest.fixture
def peak_rss_growth():
    return _peak_rss_growth

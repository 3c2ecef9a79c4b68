"""Cortex-M4F firmware under QEMU (docs/embedded.md): golden packets, size report, instruction counts.

Skipped when arm-none-eabi-g++ / qemu-system-arm / cmake are not installed.
These drive the same scripts as the CTest tests mcu_qemu_golden and
mcu_qemu_detects_mismatch.
"""
from __future__ import annotations

import json
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
TOOLS = {name: shutil.which(name) for name in ("arm-none-eabi-g++", "arm-none-eabi-gcc", "qemu-system-arm", "cmake")}


def _require(*names: str) -> None:
    missing = [n for n in names if TOOLS[n] is None]
    if missing:
        pytest.skip(f"not installed: {', '.join(missing)}")


def _run_firmware(build_dir: pathlib.Path, perturb: bool, expect: int) -> subprocess.CompletedProcess:
    return subprocess.run(
        [TOOLS["cmake"], f"-DQCDOS_ROOT={ROOT}", f"-DBUILD_DIR={build_dir}",
         f"-DARM_GXX={TOOLS['arm-none-eabi-g++']}", f"-DARM_GCC={TOOLS['arm-none-eabi-gcc']}",
         f"-DQEMU={TOOLS['qemu-system-arm']}", f"-DPERTURB={'ON' if perturb else 'OFF'}", f"-DEXPECT={expect}",
         "-DQEMU_TIMEOUT=60", "-P", str(ROOT / "cpp" / "tests" / "mcu" / "run_mcu_test.cmake")],
        capture_output=True, text=True, timeout=900)


@pytest.mark.slow
def test_firmware_packets_match_host_golden(tmp_path):
    _require("arm-none-eabi-g++", "arm-none-eabi-gcc", "qemu-system-arm", "cmake")
    proc = _run_firmware(tmp_path / "fw", perturb=False, expect=0)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    # the scenario loses 4 packets outside the DoS: the stream includes the recovery's refresh packets
    found = re.search(r"PASS: 400 packets \((\d+) bytes, (\d+) refresh packets\) and 100 state digests identical "
                      r"to the host", out)
    assert found, out
    assert int(found.group(2)) > 0  # the recovery ran: refresh packets are part of the compared stream
    # quantizer overflows (float32 loses this example's disagreement after about 75 instants) are part
    # of the comparison: the firmware must count exactly the host's
    counted = re.search(r"overflows=(\d+) \(host (\d+)\)", out)
    assert counted and counted.group(1) == counted.group(2), out


@pytest.mark.slow
def test_perturbed_firmware_reports_first_packet_mismatch(tmp_path):
    _require("arm-none-eabi-g++", "arm-none-eabi-gcc", "qemu-system-arm", "cmake")
    proc = _run_firmware(tmp_path / "fw", perturb=True, expect=1)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out  # the script checked QEMU's status was exactly 1
    # the first differing packet is named (instant, agent, byte); a perturbed gain changes the states,
    # so the first difference appears once an index or a refresh body differs
    assert re.search(r"MISMATCH packet k=\d+ agent=\d+ byte=\d+", out), out
    assert "FAIL: packet stream differs from the host golden vectors" in out
    assert "PASS" not in out


def test_size_report_table():
    _require("arm-none-eabi-g++")
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "size_report.py"), "--opt", "Os"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    # sizeof(Agent) as measured must be what docs/embedded.md states, and fit the C API's storage
    agent_row = next(line for line in proc.stdout.splitlines() if line.startswith("| `Agent<float,2,2,1,4>`"))
    assert agent_row in (ROOT / "docs" / "embedded.md").read_text()
    assert int(agent_row.split("|")[2]) + 4 <= 416  # QCDOS_AGENT_STORAGE_BYTES, with the C API's 4-byte marker
    assert "| packet for n = 2, R = 5 (bytes) | 18 | |" in proc.stdout  # packet format version 2, full profile
    assert "malloc linked into the minimal ELF: no." in proc.stdout
    step = [line for line in proc.stdout.splitlines() if line.startswith("| agent step")]
    text = int(step[0].split("|")[3])
    assert 0 < text < 8192  # the agent step fits comfortably in a small part's flash


@pytest.mark.slow
def test_instruction_count_methods_agree(tmp_path):
    """benchmarks/mcu_instructions.py: the SysTick reading under -icount and the exact count agree.

    No expected counts: only that they are positive, that the loop of known length is counted as
    such, and that the two methods agree (the script's own check, exit status 1 otherwise).
    """
    _require("arm-none-eabi-g++", "arm-none-eabi-gcc", "qemu-system-arm")
    if shutil.which("arm-none-eabi-nm") is None:
        pytest.skip("not installed: arm-none-eabi-nm")
    out = tmp_path / "counts.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "mcu_instructions.py"), "--opt", "Os",
                           "--runs", "1", "--json", str(out)], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (res,) = json.loads(out.read_text())
    assert res["overflows"] == 0 and res["refresh_sent"] > 0 and res["refresh_received"] > 0
    # the calibration loop is 2 x 100000 instructions plus its call's few
    assert 200000 <= res["calibration_exact"] <= 200010
    assert res["empty_bracket_exact"] and len(res["empty_bracket_exact"]) == 1  # the stamps cost a constant
    # each bracket's SysTick reading is within one tick (and the stamps' few instructions) of the exact count
    assert res["max_bracket_deviation"] < res["instructions_per_tick"] + 8
    classes = {row["class"] for row in res["rows"]}
    assert {"delivered", "jammed", "refresh"} <= classes
    for row in res["rows"]:
        exact = row["exact"]
        assert all(exact[call] > 0 for call in ("measure", "prepare", "write_packet", "finish")), row
        assert (exact["receive_packet"] > exact["measure"]) == (row["delivered"] > 0), row
        assert exact["instant"] == sum(exact[c] for c in ("measure", "prepare", "write_packet", "receive_packet",
                                                          "finish"))

#!/usr/bin/env python3
"""Instructions per agent step of qcdos::Agent<float, 2, 2, 1, 4> on a Cortex-M4F.

Builds benchmarks/mcu_instructions.cpp with the firmware example's start-up
code, linker script and semihosting console (examples/firmware/), runs it on
QEMU's mps2-an386 and counts the instructions of agent 0's calls of every
instant (measure, prepare, write_packet, receive_packet × the delivered
packets, finish) in two independent ways:

* ``icount``: QEMU with ``-icount shift=0`` advances its virtual clock by 1 ns
  per instruction; the firmware reads SysTick (processor clock) around each
  call. Its rate in instructions per tick (40 on this board: 25 MHz) is
  measured on a loop of known length, not assumed. Each bracket is read to
  ±1 tick; the mean over many instants is close to exact.
* ``exec``: QEMU translating one instruction per block (``-singlestep``, or
  ``-accel tcg,one-insn-per-tb=on`` from QEMU 8.1) with ``-d exec,nochain``
  logs every executed instruction; the instructions between the entries of
  the stamp function are counted exactly, in one run of the scenario (every
  run executes the same instructions). The log (≈ 450 MB) is streamed, not
  stored.

From every bracket the empty bracket (two stamps back to back: its exact
count, or under -icount its mean reading) is subtracted, so a call's count is
the call itself: argument set-up, ``bl``, the body and the return. Prints a Markdown table per optimisation
level (mean over the instants of each class, [min–max]) and the agreement of
the two methods.

Usage::

    benchmarks/mcu_instructions.py [--opt O2 --opt Os] [--runs 4] [--icount-only] [--json out.json]

Exit status: 0 ok, 1 build or run failure (or the methods disagree), 77 a tool
is missing (arm-none-eabi-g++/gcc/nm, qemu-system-arm).
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
FW = ROOT / "examples" / "firmware"
SOURCE = ROOT / "benchmarks" / "mcu_instructions.cpp"
CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
# As scripts/size_report.py measures the code size: asserts off.
COMMON = CPU + ["-ffunction-sections", "-fdata-sections", "-ffp-contract=off", "-DEIGEN_NO_MALLOC", "-DNDEBUG",
                "-Wall", "-Wextra"]
CXXONLY = ["-std=c++17", "-fno-exceptions", "-fno-rtti", "-fno-threadsafe-statics", "-fno-use-cxa-atexit"]


def qemu_base(runs: int) -> list[str]:
    # The firmware reads the number of runs from its semihosting command line.
    return ["-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
            "-semihosting-config", f"enable=on,target=native,arg=mcu_instructions,arg={runs}"]

STAMPS = 8  # per instant (mcu_instructions.cpp)
CALLS = {"measure": 1, "prepare": 2, "write_packet": 3, "receive_packet": 5, "finish": 6}  # bracket index
CLASSES = [
    ("delivered", "all 4 packets delivered, no refresh"),
    ("jammed", "jammed (DoS): no packet"),
    ("refresh", "a refresh sent and/or received"),
    ("loss", "a packet to agent 0 lost, or its slot not yet live"),
]


class Failure(Exception):
    pass


def tool(name: str) -> str | None:
    return shutil.which(name)


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        raise Failure(f"$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}")
    return proc


def eigen_include() -> str:
    for cand in ("/usr/include/eigen3", "/usr/local/include/eigen3", "/opt/homebrew/include/eigen3"):
        if pathlib.Path(cand, "Eigen", "Core").exists():
            return cand
    raise Failure("Eigen 3 headers not found (looked in /usr/include/eigen3, /usr/local/include/eigen3)")


def build(gxx: str, gcc: str, opt: str, out: pathlib.Path) -> pathlib.Path:
    flags = COMMON + [f"-{opt}", "-I", str(FW), "-I", str(ROOT / "cpp" / "include"), "-I", eigen_include()]
    objs = []
    for src, cc, extra in ((SOURCE, gxx, CXXONLY),
                           (FW / "startup.c", gcc, []), (FW / "semihost.c", gcc, [])):
        obj = out / f"{src.stem}_{opt}.o"
        run([cc, *flags, *extra, "-c", str(src), "-o", str(obj)])
        objs.append(str(obj))
    elf = out / f"mcu_instructions_{opt}.elf"
    run([gxx, *CPU, "--specs=nano.specs", "-nostartfiles", "-Wl,--gc-sections", f"-T{FW / 'mps2_an386.ld'}",
         *objs, "-o", str(elf)])
    return elf


def symbol(nm: str, elf: pathlib.Path, name: str) -> int:
    for line in run([nm, str(elf)]).stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) & ~1  # the Thumb bit is not part of the PC
    raise Failure(f"{name} not found in {elf}")


def parse_console(text: str) -> dict:
    """The firmware's lines: CAL, one I per instant, END."""
    res: dict = {"instants": []}
    for line in text.splitlines():
        f = line.split()
        if not f:
            continue
        if f[0] == "FAIL":
            raise Failure(f"firmware: {line}")
        if f[0] == "CAL":
            res["cal_ticks"], res["cal_instructions"] = int(f[1]), int(f[2])
        elif f[0] == "I":
            v = [int(x) for x in f[1:]]
            res["instants"].append({"run": v[0], "k": v[1], "jammed": v[2], "own_refresh": v[3],
                                    "refreshes_in": v[4], "delivered": v[5], "outcome": v[6], "ticks": v[7:14]})
        elif f[0] == "END":
            res["overflows"], res["refresh_sent"], res["refresh_received"] = (int(x) for x in f[1:4])
    if "cal_ticks" not in res or "overflows" not in res or not res["instants"]:
        raise Failure(f"firmware output incomplete:\n{text}")
    return res


def run_icount(qemu: str, elf: pathlib.Path, runs: int) -> dict:
    # The console (semihosting) arrives on stderr.
    proc = subprocess.run([qemu, *qemu_base(runs), "-icount", "shift=0", "-kernel", str(elf)],
                          capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise Failure(f"QEMU -icount: exit status {proc.returncode}\n{proc.stderr}")
    return parse_console(proc.stderr)


def qemu_version(qemu: str) -> tuple[int, int]:
    out = run([qemu, "--version"]).stdout
    m = re.search(r"version (\d+)\.(\d+)", out)
    return (int(m.group(1)), int(m.group(2))) if m else (0, 0)


def one_insn_per_tb(qemu: str) -> list[str]:
    # -singlestep became -accel tcg,one-insn-per-tb=on in QEMU 8.1 (and was removed later).
    return ["-accel", "tcg,one-insn-per-tb=on"] if qemu_version(qemu) >= (8, 1) else ["-singlestep"]


def run_exec(qemu: str, elf: pathlib.Path, stamp: int, runs: int, tmp: pathlib.Path) -> tuple[list[int], str]:
    """Positions (in executed instructions) of every entry of the stamp function."""
    console = tmp / "exec_console.txt"
    cmd = [qemu, *qemu_base(runs), *one_insn_per_tb(qemu), "-d", "exec,nochain", "-D", "/dev/stdout",
           "-kernel", str(elf)]
    entries: list[int] = []
    executed = 0  # complete log lines so far: one per instruction
    pattern = None
    rest = b""
    with open(console, "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err)
        assert proc.stdout is not None
        # "Trace 0: 0x… [cs_base/pc/flags/cflags] symbol", one line per executed
        # block, here one instruction. Read in large chunks: the log has
        # millions of lines, and only the few thousand stamp entries matter.
        while True:
            chunk = proc.stdout.read(1 << 22)
            if not chunk:
                break
            data = rest + chunk
            cut = data.rfind(b"\n") + 1
            data, rest = data[:cut], data[cut:]
            if pattern is None and data:
                m = re.match(rb"Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/", data)
                if m is None:
                    proc.kill()
                    raise Failure(f"exec log not understood: {data[:200]!r}")
                pattern = b"/" + format(stamp, f"0{len(m.group(1))}x").encode() + b"/"
            lines = data.count(b"\n")
            if data.count(b"Trace ") != lines:
                proc.kill()
                raise Failure("exec log: lines other than 'Trace' lines (the count would be wrong)")
            pos = data.find(pattern)
            while pos >= 0:
                entries.append(executed + data.count(b"\n", 0, pos))
                pos = data.find(pattern, pos + 1)
            executed += lines
        rc = proc.wait()
    text = console.read_text()
    if rc != 0:
        raise Failure(f"QEMU -d exec: exit status {rc}\n{text}")
    return entries, text


def exec_counts(entries: list[int], n_instants: int) -> tuple[int, list[list[int]]]:
    """Calibration loop and per-instant bracket lengths from the stamp entries."""
    if len(entries) != 3 + STAMPS * n_instants:
        raise Failure(f"exec log: {len(entries)} stamp entries, expected {3 + STAMPS * n_instants}")
    cal = (entries[2] - entries[1]) - (entries[1] - entries[0])
    per = []
    for m in range(n_instants):
        e = entries[3 + STAMPS * m: 3 + STAMPS * (m + 1)]
        per.append([e[b + 1] - e[b] for b in range(STAMPS - 1)])
    return cal, per


def classify(r: dict) -> str:
    if r["jammed"]:
        return "jammed"
    if r["own_refresh"] or r["refreshes_in"]:
        return "refresh"
    if r["delivered"] == 4 and r["outcome"] == 0:
        return "delivered"
    return "loss"


def call_counts(raw: list[float]) -> dict:
    """Per call: the bracket less the empty bracket; per instant: their sum."""
    out = {name: raw[b] - raw[0] for name, b in CALLS.items()}
    out["instant"] = sum(out[name] for name in CALLS)
    return out


def measure(opt: str, args, tools: dict, tmp: pathlib.Path) -> dict:
    elf = build(tools["gxx"], tools["gcc"], opt, tmp)
    res: dict = {"opt": opt}
    icount = run_icount(tools["qemu"], elf, args.runs)
    instants = icount["instants"]
    per_tick = icount["cal_instructions"] / icount["cal_ticks"]
    res.update(overflows=icount["overflows"], refresh_sent=icount["refresh_sent"],
               refresh_received=icount["refresh_received"], instructions_per_tick=per_tick,
               instants=len(instants))
    # The empty bracket's length is a constant (the exact count shows it); its
    # mean over every instant is a better estimate than each instant's own
    # reading, which is ±1 tick like the others.
    empty = sum(r["ticks"][0] for r in instants) / len(instants)
    rows = []
    for r in instants:
        rows.append({"class": classify(r), "k": r["k"], "run": r["run"], "delivered": r["delivered"],
                     "icount": call_counts([t * per_tick for t in [empty, *r["ticks"][1:]]])})
    if not args.icount_only:
        stamp = symbol(tools["nm"], elf, "qcdos_icount_stamp")
        # Every run executes the same instructions: one run gives the exact counts.
        entries, console = run_exec(tools["qemu"], elf, stamp, 1, tmp)
        # The tick fields differ (no -icount there): only the instant records must match.
        other = parse_console(console)["instants"]

        def key(r: dict) -> tuple:
            return r["k"], r["jammed"], r["own_refresh"], r["refreshes_in"], r["delivered"], r["outcome"]

        first = [r for r in instants if r["run"] == 0]
        if [key(r) for r in other] != [key(r) for r in first]:
            raise Failure("the two QEMU runs did not run the same instants")
        cal, per = exec_counts(entries, len(other))
        res["calibration_exact"] = cal
        res["empty_bracket_exact"] = sorted({b[0] for b in per})
        for row, r in zip(rows, instants):
            brackets = per[r["k"] - 1]
            row["exact"] = call_counts(brackets)
            row["exact_brackets"] = brackets
        # Per bracket the SysTick reading is within one tick of the exact count.
        res["max_bracket_deviation"] = max(
            abs(t * per_tick - c) for r, row in zip(instants, rows) for t, c in zip(r["ticks"], row["exact_brackets"]))
    res["rows"] = rows
    return res


def summarise(res: dict, method: str) -> dict:
    out = {}
    for cls, _ in CLASSES:
        rows = [r[method] for r in res["rows"] if r["class"] == cls and method in r]
        if not rows:
            continue
        out[cls] = {"instants": len(rows),
                    **{key: {"mean": sum(r[key] for r in rows) / len(rows), "min": min(r[key] for r in rows),
                             "max": max(r[key] for r in rows)} for key in (*CALLS, "instant")}}
        if cls == "delivered" or cls == "refresh":
            deliv = [r["delivered"] for r in res["rows"] if r["class"] == cls]
            out[cls]["packets"] = sum(deliv) / len(deliv)
    return out


def fmt(stat: dict, exact: bool) -> str:
    mean = f"{stat['mean']:.0f}" if exact or stat["mean"] >= 100 else f"{stat['mean']:.1f}"
    if stat["min"] == stat["max"]:
        return mean
    return f"{mean} [{stat['min']:.0f}–{stat['max']:.0f}]"


def table(results: list[dict], method: str, version: str, qemu: str) -> str:
    exact = method == "exact"
    how = ("exact count (one instruction per translation block, `-d exec,nochain`)" if exact else
           "`-icount shift=0`, SysTick × instructions per tick (±1 tick per bracket)")
    lines = [f"Instructions per call of agent 0 (`Agent<float, 2, 2, 1, 4>`, 4 neighbours), {how}; "
             f"mean over the instants of each class [min–max]; {version}, {qemu}:", "",
             "| opt | instants | n | measure | prepare | write_packet | receive_packet × n | finish | per instant |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for res in results:
        summ = summarise(res, method)
        for cls, label in CLASSES:
            if cls not in summ:
                continue
            s = summ[cls]
            n = {"jammed": "0", "delivered": "4"}.get(cls, "3–4")
            cells = [fmt(s[key], exact) for key in (*CALLS, "instant")]
            lines.append(f"| -{res['opt']} | {label} ({s['instants']}) | {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def agreement(results: list[dict]) -> tuple[str, bool]:
    lines = ["| opt | instants | per instant, exact | per instant, -icount | difference (allowed) | worst bracket |",
             "|---|---|---:|---:|---:|---:|"]
    ok = True
    for res in results:
        ex, ic = summarise(res, "exact"), summarise(res, "icount")
        for cls, label in CLASSES:
            if cls not in ex:
                continue
            a, b = ex[cls]["instant"]["mean"], ic[cls]["instant"]["mean"]
            # An instant's SysTick error is the phase of the tick at its first
            # stamps less that at its last (the brackets in between telescope):
            # two uniform phases, σ = rate / √6 each, so σ = rate / √3 per instant.
            # Allowed: 4 σ of the mean (or 2 instructions).
            limit = max(2.0, 4 * res["instructions_per_tick"] / math.sqrt(3 * ic[cls]["instants"]))
            if abs(a - b) > limit:
                ok = False
            lines.append(f"| -{res['opt']} | {label} | {a:.1f} | {b:.1f} | {b - a:+.1f} (±{limit:.0f}) | "
                         f"{res['max_bracket_deviation']:.0f} |")
        per_tick = res["instructions_per_tick"]
        if res["max_bracket_deviation"] >= per_tick + 8:  # one tick, plus the stamp's own few instructions
            ok = False
    return "\n".join(lines) + "\n", ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--opt", action="append", help="optimisation level(s) without '-', default O2 and Os")
    ap.add_argument("--runs", type=int, default=4, help="repetitions of the 100-instant scenario (default 4)")
    ap.add_argument("--icount-only", action="store_true",
                    help="SysTick under -icount only (seconds), without the exact count (about a minute per level)")
    ap.add_argument("--json", type=pathlib.Path, help="write every instant's counts here")
    args = ap.parse_args()
    tools = {"gxx": tool("arm-none-eabi-g++"), "gcc": tool("arm-none-eabi-gcc"), "nm": tool("arm-none-eabi-nm"),
             "qemu": tool("qemu-system-arm")}
    missing = [name for name, path in (("arm-none-eabi-g++", tools["gxx"]), ("arm-none-eabi-gcc", tools["gcc"]),
                                       ("arm-none-eabi-nm", tools["nm"]), ("qemu-system-arm", tools["qemu"]))
               if path is None]
    if missing:
        print(f"mcu_instructions: skipped, not installed: {', '.join(missing)}", file=sys.stderr)
        return 77
    version = run([tools["gxx"], "--version"]).stdout.splitlines()[0]
    qemu = run([tools["qemu"], "--version"]).stdout.splitlines()[0]
    opts = args.opt or ["O2", "Os"]
    try:
        with tempfile.TemporaryDirectory(prefix="qcdos-icount-") as d:
            results = [measure(o, args, tools, pathlib.Path(d)) for o in opts]
    except Failure as e:
        print(f"mcu_instructions: {e}", file=sys.stderr)
        return 1
    for res in results:
        print(f"-{res['opt']}: {res['instants']} instants ({args.runs} runs of 100), quantizer overflows "
              f"{res['overflows']}, agent 0 sent {res['refresh_sent']} and received {res['refresh_received']} "
              f"refresh packets; SysTick: {res['instructions_per_tick']:g} instructions per tick"
              + (f" (calibration loop: {res['calibration_exact']} instructions exact)"
                 if "calibration_exact" in res else ""))
    print()
    ok = True
    if not args.icount_only:
        print(table(results, "exact", version, qemu))
        text, ok = agreement(results)
        print("Cross-check: mean instructions per instant by both methods; worst bracket = the largest "
              "|SysTick × rate − exact| over every bracket (one tick is "
              f"{results[0]['instructions_per_tick']:g}):\n")
        print(text)
        if not ok:
            print("mcu_instructions: the two methods disagree", file=sys.stderr)
    if args.icount_only:
        print(table(results, "icount", version, qemu))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

#!/usr/bin/env python3
"""Code and data size of one qcdos agent on a Cortex-M4F.

Builds minimal translation units for qcdos::Agent<float, 2, 2, 1, 4>
(n = 2 states, w = 2 inputs, v = 1 output, 4 neighbours; the paper's general
example) with arm-none-eabi-g++, runs arm-none-eabi-size / nm and prints a
Markdown table:

* ``step``: one instant — measure, prepare, write_packet, receive_packet
  (up to 4 times), finish — on an agent passed by reference (pure code);
* ``configure``: AgentModel::configure + Agent::configure + start;
* ``linked``: a minimal ELF (no start-up code, newlib-nano, --gc-sections)
  whose entry point configures, starts and steps one static agent: the whole
  footprint including library helpers, with the agent and model in .bss;
* ``sizeof`` / ``alignof`` of the agent and of the shared model.

Usage::

    scripts/size_report.py [--opt O2 --opt Os] [--update-doc docs/embedded.md]

With --update-doc the table replaces the text between the markers
``<!-- size-report:begin -->`` and ``<!-- size-report:end -->``.
Exit status: 0 ok, 1 build failure, 77 toolchain missing.
"""
from __future__ import annotations

import argparse
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
CXXFLAGS = CPU + [
    "-std=c++17", "-fno-exceptions", "-fno-rtti", "-fno-threadsafe-statics", "-fno-use-cxa-atexit",
    "-ffunction-sections", "-fdata-sections", "-ffp-contract=off", "-DEIGEN_NO_MALLOC", "-DNDEBUG",
]

SOURCE = r"""
#include <cstddef>
#include <cstdint>
#include "qcdos/agent.hpp"
#include "qcdos/agent_model.hpp"
#include "qcdos/packet.hpp"

using Model = qcdos::AgentModel<float, 2, 2, 1>;
using Agent = qcdos::Agent<float, 2, 2, 1, 4>;

extern "C" {

#if defined(PART_STEP) || defined(PART_LINKED)
// One instant: y -> packet out, neighbours' packets in -> u.
__attribute__((noinline, used)) int qcdos_size_step(Agent& a, const float* y, const std::uint8_t* rx,
                                                    std::size_t rx_len, std::size_t rx_count,
                                                    std::uint8_t* tx, std::size_t tx_cap, float* u) {
  Agent::Output yy;
  yy(0) = y[0];
  if (a.measure(yy) != qcdos::Status::ok) return -1;
  const qcdos::Status p = a.prepare();
  if (qcdos::is_error(p)) return -2;
  std::size_t written = 0;
  if (a.write_packet(tx, tx_cap, written) != qcdos::Status::ok) return -3;
  for (std::size_t i = 0; i < rx_count; ++i) (void)a.receive_packet(rx + i * rx_len, rx_len);
  Agent::Input uu;
  const qcdos::Status f = a.finish(uu);
  u[0] = uu(0);
  u[1] = uu(1);
  return static_cast<int>(f);
}
#endif

#if defined(PART_CONFIGURE) || defined(PART_LINKED)
__attribute__((noinline, used)) int qcdos_size_configure(Model& m, Agent& a, const float* p,
                                                         const std::uint16_t* ids, const float* w,
                                                         std::size_t count) {
  Model::StateMatrix A;
  A << p[0], p[1], p[2], p[3];
  Model::InputMatrix B;
  B << p[4], p[5], p[6], p[7];
  Model::OutputMatrix C;
  C << p[8], p[9];
  Model::ObserverGain F;
  F << p[10], p[11];
  Model::FeedbackGain K;
  K << p[12], p[13], p[14], p[15];
  qcdos::Status s = m.configure(A, B, C, F, K, qcdos::ObserverKind::luenberger, p[16], p[17], p[18], p[19], 5);
  if (s != qcdos::Status::ok) return -1;
  s = a.configure(&m, 0, ids, w, count);
  if (s != qcdos::Status::ok) return -2;
  Agent::Output y0;
  y0(0) = p[20];
  return static_cast<int>(a.start(y0));
}
#endif

#if defined(PART_LINKED)
Model qcdos_size_model;
Agent qcdos_size_agent;
volatile float qcdos_size_io[24];
std::uint8_t qcdos_size_rx[4 * 11];
std::uint8_t qcdos_size_tx[16];
const std::uint16_t qcdos_size_ids[3] = {1, 2, 3};
const float qcdos_size_w[3] = {1.0f, 1.0f, 1.0f};

// Entry point of the measurement ELF (never run).
__attribute__((noreturn, used)) void qcdos_size_entry() {
  float p[24];
  for (int i = 0; i < 24; ++i) p[i] = qcdos_size_io[i];
  (void)qcdos_size_configure(qcdos_size_model, qcdos_size_agent, p, qcdos_size_ids, qcdos_size_w, 3);
  for (;;) {
    float u[2];
    (void)qcdos_size_step(qcdos_size_agent, p, qcdos_size_rx, 11, 3, qcdos_size_tx, sizeof qcdos_size_tx, u);
    qcdos_size_io[0] = u[0];
  }
}
#endif

#if defined(PART_SIZEOF)
// nm -S reports these arrays' sizes.
unsigned char qcdos_sizeof_agent[sizeof(Agent)];
unsigned char qcdos_alignof_agent[alignof(Agent)];
unsigned char qcdos_sizeof_model[sizeof(Model)];
unsigned char qcdos_alignof_model[alignof(Model)];
unsigned char qcdos_packet_bytes[qcdos::packet_size(2, 5)];
#endif
}
"""


def run(cmd: list[str], cwd: pathlib.Path) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.stderr.write(f"$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}")
        raise SystemExit(1)
    return proc.stdout


def berkeley(size_tool: str, path: pathlib.Path, cwd: pathlib.Path) -> tuple[int, int, int]:
    out = run([size_tool, "-B", str(path)], cwd).strip().splitlines()
    text, data, bss = (int(v) for v in out[-1].split()[:3])
    return text, data, bss


def eigen_include() -> str:
    for cand in ("/usr/include/eigen3", "/usr/local/include/eigen3", "/opt/homebrew/include/eigen3"):
        if pathlib.Path(cand, "Eigen", "Core").exists():
            return cand
    raise SystemExit("Eigen 3 headers not found (looked in /usr/include/eigen3, /usr/local/include/eigen3)")


def measure(cxx: str, size_tool: str, nm: str, opt: str, tmp: pathlib.Path) -> dict:
    src = tmp / "agent_size.cpp"
    src.write_text(SOURCE)
    inc = ["-I", str(ROOT / "cpp" / "include"), "-I", eigen_include()]
    flags = CXXFLAGS + [f"-{opt}"] + inc
    res: dict = {"opt": opt}
    for part in ("STEP", "CONFIGURE"):
        obj = tmp / f"{part.lower()}_{opt}.o"
        run([cxx, *flags, f"-DPART_{part}", "-c", str(src), "-o", str(obj)], tmp)
        res[part.lower()] = berkeley(size_tool, obj, tmp)
    elf = tmp / f"linked_{opt}.elf"
    run([cxx, *flags, "-DPART_LINKED", str(src), "-o", str(elf), "--specs=nano.specs", "-nostartfiles",
         "-Wl,--gc-sections", "-Wl,-e,qcdos_size_entry", f"-Wl,-Map={tmp / f'linked_{opt}.map'}"], tmp)
    res["linked"] = berkeley(size_tool, elf, tmp)
    syms = run([nm, "-S", "-C", str(elf)], tmp)
    res["linked_has_malloc"] = bool(re.search(r"\s[TtWw]\s+(malloc|_malloc_r)$", syms, re.M))
    obj = tmp / "sizeof.o"
    run([cxx, *flags, "-DPART_SIZEOF", "-c", str(src), "-o", str(obj)], tmp)
    for line in run([nm, "-S", str(obj)], tmp).splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3].startswith(("qcdos_sizeof_", "qcdos_alignof_", "qcdos_packet_")):
            res[parts[3]] = int(parts[1], 16)
    return res


def table(results: list[dict], version: str) -> str:
    lines = [
        f"Measured with `scripts/size_report.py` ({version}; flags: "
        "`-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -fno-exceptions -fno-rtti "
        "-ffunction-sections -fdata-sections -ffp-contract=off -DEIGEN_NO_MALLOC -DNDEBUG`), "
        "`qcdos::Agent<float, 2, 2, 1, 4>`:",
        "",
        "| part | opt | .text | .data | .bss |",
        "|---|---|---:|---:|---:|",
    ]
    labels = {
        "step": "agent step (measure, prepare, write_packet, receive_packet, finish), object",
        "configure": "configure + start (model and agent), object",
        "linked": "minimal linked ELF: configure + step + libc/libgcc helpers, one static agent + model",
    }
    for key in ("step", "configure", "linked"):
        for r in results:
            t, d, b = r[key]
            lines.append(f"| {labels[key]} | -{r['opt']} | {t} | {d} | {b} |")
    r = results[0]
    lines += [
        "",
        "| object | sizeof | alignof |",
        "|---|---:|---:|",
        f"| `Agent<float,2,2,1,4>` | {r['qcdos_sizeof_agent']} | {r['qcdos_alignof_agent']} |",
        f"| `AgentModel<float,2,2,1>` (shared, may live in flash) | {r['qcdos_sizeof_model']} "
        f"| {r['qcdos_alignof_model']} |",
        f"| packet for n = 2, R = 5 (bytes) | {r['qcdos_packet_bytes']} | |",
        "",
        "malloc linked into the minimal ELF: "
        + ("**yes**" if any(x["linked_has_malloc"] for x in results) else "no") + ".",
    ]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cxx", default="arm-none-eabi-g++")
    ap.add_argument("--opt", action="append", help="optimisation level(s) without '-', default O2 and Os")
    ap.add_argument("--update-doc", type=pathlib.Path, help="Markdown file whose size-report block is replaced")
    args = ap.parse_args()
    cxx = shutil.which(args.cxx)
    if cxx is None:
        print(f"size_report: {args.cxx} not found", file=sys.stderr)
        return 77
    prefix = cxx[: -len("g++")] if cxx.endswith("g++") else "arm-none-eabi-"
    size_tool, nm = prefix + "size", prefix + "nm"
    opts = args.opt or ["O2", "Os"]
    version = subprocess.run([cxx, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    with tempfile.TemporaryDirectory(prefix="qcdos-size-") as d:
        results = [measure(cxx, size_tool, nm, o, pathlib.Path(d)) for o in opts]
    text = table(results, version)
    print(text, end="")
    if args.update_doc:
        doc = args.update_doc.read_text()
        begin, end = "<!-- size-report:begin -->", "<!-- size-report:end -->"
        if begin not in doc or end not in doc:
            print(f"size_report: markers not found in {args.update_doc}", file=sys.stderr)
            return 1
        head, rest = doc.split(begin, 1)
        _, tail = rest.split(end, 1)
        args.update_doc.write_text(head + begin + "\n" + text + end + tail)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

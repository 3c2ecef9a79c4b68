"""Hostile input at the host boundary: TOML files, the CLI, sizes and loose types.

Each test is one row of the table in docs/reliability.md ("Hostile input at
the host boundary"): the input, and the clear error it must give (a
ConfigError/PacketError naming the field, or ``qcdos: error: ...`` and exit 1
from the CLI) before anything large is allocated or run.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import qcdos
from qcdos import cli
from qcdos.config import load_config
from qcdos.errors import ConfigError
from qcdos.examples import paper_general, paper_scalar

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SCALAR_TOML = (EXAMPLES / "paper_scalar.toml").read_text()
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def _with(text: str, table: str | None, key: str, value: str) -> str:
    """``text`` with ``key = value`` replaced (or added) in ``[table]`` (None: top level)."""
    lines = text.splitlines()
    current = None
    for i, line in enumerate(lines):
        stripped = line.strip()
        if stripped.startswith("["):
            current = stripped.strip("[]")
        elif current == table and stripped.split("=")[0].strip() == key:
            lines[i] = f"{key} = {value}"
            return "\n".join(lines) + "\n"
    # Not present: add it at the start of the table (top level: first line).
    at = 0 if table is None else lines.index(f"[{table}]") + 1
    lines.insert(at, f"{key} = {value}")
    return "\n".join(lines) + "\n"


def _without(text: str, table: str, key: str) -> str:
    out, current = [], None
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("["):
            current = stripped.strip("[]")
        if not (current == table and stripped.split("=")[0].strip() == key):
            out.append(line)
    return "\n".join(out) + "\n"


def repr_id(value) -> str:
    """Short test ids (10**400 would otherwise name the test with 401 digits)."""
    text = repr(value)
    return text if len(text) <= 24 else text[:12] + "..." + text[-6:]


def _cli(capsys, *argv) -> tuple[int, str]:
    """Run the CLI in-process; returns (exit code, stderr). Never a traceback."""
    code = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def _files_under(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if the CLI starts a simulation (errors must come before it)."""
    import qcdos.report

    def refuse(*a, **k):
        raise AssertionError("the simulation started before the error was found")

    monkeypatch.setattr(qcdos.report, "run_example", refuse)


# --------------------------------------------------------------------------- output paths


# TOML values: literal strings ('...') keep backslashes, basic strings ("...") take escapes.
@pytest.mark.parametrize("name", ["'../escaped'", "'/tmp/qcdos-absolute-name'", "'sub/dir'", "'..'", "'.'",
                                  r"'a\b'", r'"nul\u0000byte"', r'"new\nline"', "' padded'", "'" + "x" * 201 + "'"])
def test_run_refuses_a_name_that_is_not_a_plain_file_name(tmp_path, capsys, no_simulation, name):
    cfg = tmp_path / "cfg" / "x.toml"
    cfg.parent.mkdir()
    cfg.write_text(_with(SCALAR_TOML, None, "name", name))
    out = tmp_path / "cfg" / "out"
    before = _files_under(tmp_path)
    code, err = _cli(capsys, "run", cfg, "--out", out, "--no-figure")
    assert code == 1 and "qcdos: error:" in err and "name:" in err
    assert _files_under(tmp_path) == before  # nothing written, not even --out
    assert not Path("/tmp/qcdos-absolute-name").exists()


def test_run_without_out_refuses_a_name_with_a_separator(tmp_path, capsys, monkeypatch, no_simulation):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "x.toml").write_text(_with(SCALAR_TOML, None, "name", '"a/b"'))
    code, err = _cli(capsys, "run", "x.toml", "--no-figure")
    assert code == 1 and "name:" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.toml"]


def test_run_writes_only_inside_out(tmp_path, capsys):
    short = _with(_with(SCALAR_TOML, "simulation", "horizon", "2.0"), "dos", "jammed_time", "0.5")
    (tmp_path / "x.toml").write_text(_with(short, "dos", "n_intervals", "2"))
    out = tmp_path / "deep" / "out"
    code, _ = _cli(capsys, "run", tmp_path / "x.toml", "--out", out, "--no-figure")
    assert code == 0
    written = _files_under(tmp_path) - {tmp_path / "x.toml"}
    assert written == {tmp_path / "deep", out, out / "paper_scalar.npz", out / "report.md", out / "report.json",
                       out / "report.html"}


# --------------------------------------------------------------------------- unusable files and directories


def test_config_not_utf8(tmp_path, capsys):
    cfg = tmp_path / "x.toml"
    cfg.write_bytes(SCALAR_TOML.encode() + b'\ndescription = "\xff\xfe"\n')
    code, err = _cli(capsys, "design", cfg)
    assert code == 1 and "toml: not UTF-8" in err


def test_config_is_a_directory(tmp_path, capsys):
    code, err = _cli(capsys, "design", tmp_path)
    assert code == 1 and "file: is a directory" in err


def test_config_below_a_regular_file(tmp_path, capsys):
    (tmp_path / "f").write_text("")
    code, err = _cli(capsys, "run", tmp_path / "f" / "x.toml", "--no-figure")
    assert code == 1 and "file: cannot be read" in err


@pytest.mark.skipif(IS_ROOT, reason="root reads files whatever their mode")
def test_config_unreadable(tmp_path, capsys):
    cfg = tmp_path / "x.toml"
    cfg.write_text(SCALAR_TOML)
    cfg.chmod(0)
    code, err = _cli(capsys, "design", cfg)
    assert code == 1 and "file: cannot be read" in err


def test_config_path_with_nul_byte(capsys):
    code, err = _cli(capsys, "design", "a\0b.toml")
    assert code == 1 and "file: not a usable path" in err


def test_config_deeply_nested(tmp_path, capsys):
    cfg = tmp_path / "x.toml"
    cfg.write_text(SCALAR_TOML.replace("A = 1.1", "A = " + "[" * 100_000 + "]" * 100_000))
    code, err = _cli(capsys, "design", cfg)
    assert code == 1 and "qcdos: error:" in err and "x.toml" in err


def test_out_is_a_file_fails_before_simulating(tmp_path, capsys, no_simulation):
    (tmp_path / "out").write_text("a file")
    code, err = _cli(capsys, "run", EXAMPLES / "paper_scalar.toml", "--out", tmp_path / "out", "--no-figure")
    assert code == 1 and "exists and is not a directory" in err


def test_out_below_a_file_fails_before_simulating(tmp_path, capsys, no_simulation):
    (tmp_path / "f").write_text("a file")
    code, err = _cli(capsys, "run", EXAMPLES / "paper_scalar.toml", "--out", tmp_path / "f" / "out", "--no-figure")
    assert code == 1 and "not a writable directory" in err


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc (read-only even for root)")
def test_out_on_a_read_only_file_system_fails_before_simulating(capsys, no_simulation):
    code, err = _cli(capsys, "run", EXAMPLES / "paper_scalar.toml", "--out", "/proc/qcdos-out", "--no-figure")
    assert code == 1 and "not a writable directory" in err


@pytest.mark.skipif(IS_ROOT, reason="root writes whatever the mode")
def test_out_not_writable_fails_before_simulating(tmp_path, capsys, no_simulation):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        code, err = _cli(capsys, "run", EXAMPLES / "paper_scalar.toml", "--out", out, "--no-figure")
    finally:
        out.chmod(0o755)
    assert code == 1 and "not a writable directory" in err


def test_reproduce_out_is_a_file(tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    import qcdos.report

    monkeypatch.setattr(qcdos.report, "run_example", lambda *a: pytest.fail("simulated before checking --out"))
    (tmp_path / "out").write_text("a file")
    code, err = _cli(capsys, "reproduce", "scalar", "--out", tmp_path / "out")
    assert code == 1 and "exists and is not a directory" in err


# --------------------------------------------------------------------------- sizes


def test_horizon_1e300_is_refused(tmp_path, capsys):
    cfg = tmp_path / "x.toml"
    cfg.write_text(_with(SCALAR_TOML, "simulation", "horizon", "1e300"))
    code, err = _cli(capsys, "design", cfg)
    assert code == 1 and "simulation.horizon" in err and "2^32 - 1" in err


@pytest.mark.parametrize("key, value", [("steps", "1_000_000_000_000"), ("horizon", "1e11")])
def test_design_huge_horizon_is_refused_before_allocating(tmp_path, capsys, key, value):
    text = _without(SCALAR_TOML, "simulation", "horizon")
    cfg = tmp_path / "x.toml"
    cfg.write_text(_with(text, "simulation", key, value))
    code, err = _cli(capsys, "design", cfg)
    assert code == 1 and f"simulation.{key}" in err and "32-bit" in err


def test_steps_2_32_minus_2_mask_above_memory_limit(tmp_path, capsys):
    text = _without(SCALAR_TOML, "simulation", "horizon")
    cfg = tmp_path / "x.toml"
    cfg.write_text(_with(text, "simulation", "steps", str(2**32 - 2)))
    code, err = _cli(capsys, "run", cfg, "--out", tmp_path / "out", "--no-figure")
    assert code == 1 and "simulation.steps" in err and "GiB, above the memory limit of 4 GiB" in err


def test_simulate_steps_2_32_minus_2_refused_with_the_estimate():
    ex = paper_scalar()
    with pytest.raises(ConfigError, match=r"^steps: the trace of 4 agents over 4294967294 instants needs about "
                                          r"[0-9.]+ GiB, above the memory limit of 4 GiB"):
        qcdos.simulate(ex.scenario, None, 2**32 - 2)


def _ring(N: int) -> sp.csr_matrix:
    i = np.arange(N)
    off = sp.csr_matrix((-np.ones(2 * N), (np.r_[i, (i + 1) % N], np.r_[(i + 1) % N, i])), shape=(N, N))
    return (off + sp.identity(N) * 2).tocsr()


def test_simulate_a_million_agents_refused_before_allocating():
    sc = paper_scalar().scenario
    N = 10**6
    big = sc.replace(laplacian=_ring(N), x0=np.linspace(-1, 1, N))
    with pytest.raises(ConfigError, match=r"^steps: the trace of 1000000 agents over 1000 instants needs about "
                                          r"42 GiB, above the memory limit"):
        qcdos.simulate(big, None, 1000)
    # Both backends refuse it, as does the reference model's entry point through simulate.
    with pytest.raises(ConfigError, match="memory limit"):
        qcdos.simulate(big, None, 1000, backend="reference")
    # Recording only the states makes it fit a larger explicit limit, and the
    # estimate shrinks accordingly (x + scratch + overflow: 17 bytes per agent-instant).
    from qcdos import limits

    assert limits.trace_bytes(N, 1, 1, 1000, 8, ()) == 1001 * (N * 17 + 35)


def test_periodic_with_a_tiny_period_refused():
    with pytest.raises(ConfigError, match=r"^period: 1000000000000 periods .* needs about 72.8 TiB"):
        qcdos.periodic(1e-9, 0.5, 1e3)
    with pytest.raises(ConfigError, match=r"^period: 5e-324 s gives more periods than can be counted"):
        qcdos.periodic(5e-324, 0.5, 1e3)  # was an OverflowError


def test_random_schedule_with_1e8_bursts_refused_at_once():
    with pytest.raises(ConfigError, match=r"^n_intervals: 100000000 random bursts needs about 11.2 GiB"):
        qcdos.random_schedule(1e9, 10**8, 1e6, 0)


def test_toml_n_intervals_1e8_refused(tmp_path, capsys):
    text = _with(_with(SCALAR_TOML, "dos", "n_intervals", "100_000_000"), "simulation", "horizon", "1e7")
    cfg = tmp_path / "x.toml"
    cfg.write_text(text)
    code, err = _cli(capsys, "design", cfg)
    assert code == 1 and "dos.n_intervals" in err and "memory limit" in err


def test_jammed_mask_refused_above_the_limit():
    with pytest.raises(ConfigError, match=r"^steps: the DoS mask of 1000000000000 instants needs about 21.8 TiB"):
        qcdos.DosSchedule.none().jammed(10**12, 0.1)
    schedule = qcdos.DosSchedule([(1.0, 0.5)])
    with pytest.raises(ConfigError, match=r"^steps: the DoS mask of 10000000000000 instants"):
        schedule.statistics(1e12, 0.1)  # the design calculator's path
    with pytest.raises(ConfigError, match=r"^horizon: 1e\+300 s holds more instants"):
        schedule.statistics(1e300, 1e-300)  # was an OverflowError


def test_memory_limit_overrides(monkeypatch):
    from qcdos import limits

    ex = paper_scalar()
    need = limits.trace_bytes(4, 1, 1, 250, 8, ("xhat", "xtilde", "u", "z"))
    assert need == 251 * (4 * (16 + 1 + 16 + 8 + 4) + 35)
    # an explicit argument below the need refuses, above it runs
    with pytest.raises(ConfigError, match=r"steps: .* above the memory limit of 1 KiB"):
        qcdos.simulate(ex.scenario, ex.dos, 250, max_memory=1024)
    assert qcdos.simulate(ex.scenario, ex.dos, 250, max_memory=need).steps == 250
    # the environment variable sets the default for every entry point
    monkeypatch.setenv("QCDOS_MAX_MEMORY", "2K")
    with pytest.raises(ConfigError, match="above the memory limit of 2 KiB"):
        qcdos.simulate(ex.scenario, ex.dos, 250)
    with pytest.raises(ConfigError, match="^period: .*limit of 2 KiB"):
        qcdos.periodic(0.1, 0.5, 10.0)
    assert len(qcdos.periodic(0.1, 0.5, 10.0, max_memory=1e6)) == 100
    monkeypatch.setenv("QCDOS_MAX_MEMORY", "unlimited")
    assert limits.max_memory() == float("inf")
    monkeypatch.setenv("QCDOS_MAX_MEMORY", "lots")
    with pytest.raises(ConfigError, match="^QCDOS_MAX_MEMORY: expected a number of bytes"):
        qcdos.periodic(0.1, 0.5, 10.0)
    with pytest.raises(ConfigError, match="^max_memory:"):
        qcdos.periodic(0.1, 0.5, 10.0, max_memory=True)


# --------------------------------------------------------------------------- loose types


@pytest.mark.parametrize("chi", [None, "0.5", b"0.5", 1 + 2j, np.array([1 + 2j]), np.complex128(1),
                                 True, np.bool_(True), np.array([True]), 10**400, -(10**400), [None], object()],
                         ids=repr_id)
def test_quantizer_index_refuses_non_real_input(chi):
    q = qcdos.Quantizer(5, 0.5)
    with pytest.raises(ConfigError, match="^chi:"):
        q.index(chi)
    with pytest.raises(ConfigError, match="^chi:"):
        q.saturates(chi)


def test_quantizer_index_takes_real_numbers_of_every_kind():
    q = qcdos.Quantizer(5, 0.5)
    assert q.index(0.5) == q.index(np.float64(0.5)) == q.index(np.float32(0.5)) == q.index(np.array(0.5)) == 1
    assert q.index(1) == q.index(np.int64(1)) == q.index(np.uint8(1)) == 1
    assert q.index(10**30) == 5 and q.saturates(10**30)  # a large but finite real saturates as in firmware
    assert q.index([0.5, -0.5]).tolist() == [1, -1]


@pytest.mark.parametrize("make", [qcdos.Quantizer, qcdos.QuantizerF32])
def test_quantizer_parameters_strict(make):
    assert make(np.int64(5), np.float64(0.5)).R == 5  # NumPy scalars, as Scenario takes them
    for R in (True, 5.0, "5", None, 10**400):
        with pytest.raises(ConfigError, match="^R:"):
            make(R, 0.5)
    for sigma in (True, "0.5", None, 0.5j, 10**400):
        with pytest.raises(ConfigError, match="^sigma:"):
            make(5, sigma)


def test_zoom_parameter_strict():
    for bad in (True, "1", None, 1j):
        with pytest.raises(ConfigError, match="^theta0:"):
            qcdos.ZoomParameter(bad, 0.5, 1.2)
        with pytest.raises(ConfigError, match="^gamma1:"):
            qcdos.ZoomParameter(1.0, bad, 1.2)
    assert qcdos.ZoomParameter(np.float64(1.0), np.float32(0.5), 2).theta == 1.0


def test_scenario_refuses_complex_bool_and_text_entries():
    sc = paper_scalar().scenario
    for field, value in (("A", np.array([[1.1 + 1j]])), ("A", [[True]]), ("A", "1.1"), ("K", [[None]]),
                         ("x0", np.array([1, 2, 3, 4j])), ("x0", [True] * 4),
                         ("laplacian", sp.csr_matrix(np.asarray(sc.laplacian, dtype=complex)))):
        with pytest.raises(ConfigError, match=f"^{field}: expected a real"):
            sc.replace(**{field: value})
    for field in ("sigma", "theta0", "gamma1", "gamma2", "delta_t"):
        with pytest.raises(ConfigError, match=f"^{field}:"):
            sc.replace(**{field: True})
        with pytest.raises(ConfigError, match=f"^{field}:"):
            sc.replace(**{field: 0.5 + 0j})


def test_integer_parameters_accept_numpy_integers_everywhere():
    sc = paper_scalar().scenario
    assert sc.replace(R=np.int64(5)).R == 5
    assert qcdos.Quantizer(np.int64(5), 0.5).R == 5
    model = qcdos.AgentModel(sc.A, sc.B, sc.C, sc.K, None, gamma1=sc.gamma1, gamma2=sc.gamma2,
                             theta0=sc.theta0, sigma=sc.sigma, R=np.int32(5))
    assert model.R == 5
    assert qcdos.Agent(model, np.uint16(0), np.array([1, 2]), np.array([1.0, 1.0])).id == 0
    assert qcdos.packet_size(np.int64(1), np.int64(5)) == qcdos.packet_size(1, 5)


def _model(**over):
    sc = paper_scalar().scenario
    kw = dict(gamma1=sc.gamma1, gamma2=sc.gamma2, theta0=sc.theta0, sigma=sc.sigma, R=sc.R)
    kw.update(over)
    return qcdos.AgentModel(sc.A, sc.B, sc.C, sc.K, None, **kw)


@pytest.mark.parametrize("field", ["gamma1", "gamma2", "theta0", "sigma", "R"])
@pytest.mark.parametrize("bad", [True, "1", None, 1j, 10**400], ids=repr_id)
def test_agent_model_parameters_strict(field, bad):
    with pytest.raises(ConfigError, match=f"^{field}:"):
        _model(**{field: bad})


def test_agent_model_matrices_refuse_complex():
    sc = paper_scalar().scenario
    with pytest.raises(ConfigError, match="^A:"):
        qcdos.AgentModel(np.array([[1.1 + 1j]]), sc.B, sc.C, sc.K, None, gamma1=0.5, gamma2=1.2,
                         theta0=1.0, sigma=0.5, R=5)
    with pytest.raises(ConfigError, match="^A:"):
        qcdos.LinearPlant(1j, 1.0, 1.0, [0.0])


def test_agent_arguments_strict():
    model = _model()
    for bad in (None, "model", 3):
        with pytest.raises(ConfigError, match="^model:"):
            qcdos.Agent(bad, 0, [1], [1.0])
    for bad in (True, 1.0, "0", None, 10**400):
        with pytest.raises(ConfigError, match="^id:"):
            qcdos.Agent(model, bad, [1], [1.0])
    for bad in ([True], [1.0], ["1"], [None], [10**400]):
        with pytest.raises(ConfigError, match="^neighbours:"):
            qcdos.Agent(model, 0, bad, [1.0])
    for bad in ([True], ["1"], [None], [1j]):
        with pytest.raises(ConfigError, match="^weights:"):
            qcdos.Agent(model, 0, [1], bad)


def test_packet_functions_strict():
    for bad in (True, 1.0, "1", None, 10**400):
        with pytest.raises(ConfigError, match="^n:"):
            qcdos.packet_size(bad, 5)
        with pytest.raises(ConfigError, match="^R:"):
            qcdos.packet_size(1, bad)
        with pytest.raises(ConfigError, match="^sender:"):
            qcdos.encode_packet(bad, 1, [0], 5)
        with pytest.raises(ConfigError, match="^step:"):
            qcdos.encode_packet(1, bad, [0], 5)
        with pytest.raises(ConfigError, match="^epoch:"):
            qcdos.encode_packet(1, 1, [0], 5, epoch=bad)
        with pytest.raises(ConfigError, match="^config_id:"):
            qcdos.decode_packet(b"", 1, 5, config_id=bad)
        with pytest.raises(ConfigError, match="^n:"):
            qcdos.decode_packet(b"", bad, 5)
    for bad in (None, "abc", [1, 2]):
        with pytest.raises(ConfigError, match="^data:"):
            qcdos.decode_packet(bad, 1, 5)
    data = qcdos.encode_packet(np.int64(3), np.uint32(7), np.array([1], dtype=np.int8), np.int64(5))
    assert qcdos.decode_packet(bytearray(data), 1, 5).sender == 3


def test_empty_state_size_gives_one_error():
    sc = paper_scalar().scenario
    with pytest.raises(ConfigError, match="^A: expected a state size n >= 1"):
        sc.replace(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((0, 0)), K=np.zeros((1, 0)),
                   x0=np.zeros((4, 0)))
    with pytest.raises(ConfigError, match="^B: expected an input size w >= 1"):
        sc.replace(B=np.zeros((1, 0)), K=np.zeros((0, 1)))
    general = paper_general().scenario
    with pytest.raises(ConfigError, match="^C: expected an output size v >= 1"):
        general.replace(C=np.zeros((0, 2)), F=np.zeros((2, 0)))


# --------------------------------------------------------------------------- packaging


def test_version_flag(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"qcdos {qcdos.__version__}"


def test_import_pulls_in_no_test_or_plot_dependency():
    # networkx is a test dependency; matplotlib, tqdm and scipy (0.5 s of sparse,
    # 1.3 s of signal) are imported by the functions that use them, so that
    # `import qcdos` stays fast (what is imported is checked here, not the time).
    heavy = ("networkx", "matplotlib", "tqdm", "scipy", "qcdos.design", "qcdos.config")
    code = (f"import sys, qcdos; bad = [m for m in {heavy!r} if m in sys.modules];"
            "print(','.join(bad))")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == ""


def test_simulate_many_refused_above_the_limit():
    ex = paper_scalar()
    with pytest.raises(ConfigError, match=r"^steps: 100 run\(s\) of 10000 instants keeping their traces needs about "
                                          r"[0-9.]+ MiB, above the memory limit of 1 MiB"):
        qcdos.simulate_many(ex.scenario, [ex.dos] * 100, 10000, summary=False, max_memory=2**20)
    # summaries keep no traces: only the one mask counts, and it fits
    out = qcdos.simulate_many(ex.scenario, [ex.dos] * 3, 250, max_memory=2**20, threads=1)
    assert len(out["ratio"]) == 3


def test_equation_parts_strict():
    from qcdos import _core

    for bad in (True, 2.0, "2", None):
        with pytest.raises(ConfigError, match="^n:"):
            _core.StateDecoder(bad)
    dec, enc = _core.StateDecoder(1), _core.StateEncoder(1)
    with pytest.raises(ConfigError, match="^z:"):
        dec.update([[1.0]], 0.5, [1.7])  # was truncated to 1
    with pytest.raises(ConfigError, match="^z:"):
        dec.update([[1.0]], 0.5, [True])
    with pytest.raises(ConfigError, match="^step:"):
        dec.update([[1.0]], True, [1])
    with pytest.raises(ConfigError, match="^theta_prev:"):
        enc.encode([[1.0]], [0.5], "1", qcdos.Quantizer(3, 0.5))
    with pytest.raises(ConfigError, match="^A:"):
        dec.predict([[1j]])
    dec.update([[1.0]], 0.5, np.array([2], dtype=np.int16))
    assert dec.value.tolist() == [1.0]


def test_out_with_nul_byte(capsys, no_simulation):
    code, err = _cli(capsys, "run", EXAMPLES / "paper_scalar.toml", "--out", "out\0dir", "--no-figure")
    assert code == 1 and err.startswith("qcdos: error: --out: ") and "not a writable directory" in err

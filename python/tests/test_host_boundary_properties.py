"""Property test of the host boundary: mutated TOML scenarios fed to the loader and the CLI.

Starting from the shipped examples, hypothesis replaces, deletes or adds keys
(with numbers of every size, non-finite floats, hostile names, nested lists,
tables) and corrupts the raw bytes. The only outcomes allowed are:

* :func:`qcdos.config.load_config` returns an Example or raises ConfigError;
* ``qcdos design`` / ``qcdos run --out D`` exit 0, or exit 1 with one
  ``qcdos: error:`` line and no traceback, and write nothing outside ``D``.

The memory limit is lowered (``QCDOS_MAX_MEMORY=64M``) so that a mutation
which inflates the horizon or the burst count is refused quickly instead of
simulating for a long time; that path is part of what is tested.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from qcdos import cli  # noqa: E402
from qcdos.config import load_config  # noqa: E402
from qcdos.errors import ConfigError  # noqa: E402

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
BASES = {p.name: tomllib.loads(p.read_text()) for p in sorted(EXAMPLES.glob("*.toml"))}
# Seeded and bounded: the same examples on every run, no example database.
PROFILE = dict(derandomize=True, database=None, deadline=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# --------------------------------------------------------------------------- a small TOML writer


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes (\u escapes, \n, \") are valid TOML basic-string escapes
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _to_toml(doc: dict) -> str:
    top = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    tables = [f"[{json.dumps(k)}]\n" + "\n".join(f"{json.dumps(kk)} = {_toml_value(vv)}" for kk, vv in v.items())
              for k, v in doc.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


# --------------------------------------------------------------------------- strategies

_names = st.sampled_from(["../escaped", "/tmp/qcdos-prop-abs", "a/b", "..", ".", "a\\b", "nul\x00", "tab\tname",
                          "", " ", "ok_name", "é", "x" * 300, "name.with.dots", "-dash"])
_scalars = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, -1, 2**31, 2**32 - 2, 2**32, 2**63, 10**12]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e300, 1e-300, 1e11, 1e-9, 5e-324, -0.0]),
    st.booleans(),
    _names,
)
_values = st.recursive(_scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                         st.dictionaries(st.sampled_from(["a", "kind", "x"]), inner,
                                                                         max_size=2)),
                       max_leaves=8)


@st.composite
def _mutated_document(draw) -> dict:
    base = json.loads(json.dumps(BASES[draw(st.sampled_from(sorted(BASES)))]))  # deep copy
    for _ in range(draw(st.integers(0, 3))):  # 0: the example itself (the success path)
        table = draw(st.sampled_from([None] + sorted(k for k, v in base.items() if isinstance(v, dict))))
        where = base if table is None else base[table]
        keys = sorted(where)
        action = draw(st.sampled_from(["replace", "delete", "add", "scale", "scale"] if keys else ["add"]))
        if action == "scale":
            # A plausible value: a number scaled (often still valid, sometimes far out of range).
            key = draw(st.sampled_from(keys))
            if isinstance(where[key], (int, float)) and not isinstance(where[key], bool):
                factor = draw(st.sampled_from([0, -1, 0.5, 2, 10, 1e3, 1e6]))
                where[key] = type(where[key])(where[key] * factor)
        elif action == "delete":
            del where[draw(st.sampled_from(keys))]
        elif action == "replace":
            key = draw(st.sampled_from(keys))
            where[key] = draw(_names if key == "name" else _values)
        else:
            key = draw(st.sampled_from(["name", "steps", "horizon", "n_intervals", "period", "agents", "typo"]))
            where[key] = draw(_values)
    return base


@st.composite
def _config_bytes(draw) -> bytes:
    if draw(st.integers(0, 3)) > 0:
        return _to_toml(draw(_mutated_document())).encode("utf-8", "surrogatepass")
    # Raw corruption of a shipped file: bytes inserted (invalid UTF-8, NULs, brackets) or the file cut.
    data = (EXAMPLES / draw(st.sampled_from(sorted(BASES)))).read_bytes()
    at = draw(st.integers(0, len(data)))
    if draw(st.booleans()):
        return data[:at]
    return data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]


def _files(root: Path) -> set[Path]:
    return set(root.rglob("*"))


@pytest.fixture(autouse=True)
def _small_memory_limit(monkeypatch):
    monkeypatch.setenv("QCDOS_MAX_MEMORY", "64M")


def _run_cli(argv) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(argv)
    return code, err.getvalue()


@settings(max_examples=100, **PROFILE)
@given(_config_bytes())
def test_loader_either_loads_or_raises_config_error(data):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "x.toml"
        path.write_bytes(data)
        try:
            ex = load_config(path)
        except ConfigError as exc:
            assert str(exc).startswith(str(path))  # names the file
        else:
            assert ex.steps >= 1 and ex.name and "/" not in ex.name


@settings(max_examples=30, **PROFILE)
@given(_config_bytes(), st.sampled_from(["design", "run"]))
def test_cli_exits_cleanly_and_writes_only_inside_out(data, command):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        cfg = root / "cfg" / "x.toml"
        cfg.parent.mkdir()
        cfg.write_bytes(data)
        out = root / "out"
        before = _files(root)
        argv = ["design", str(cfg)] if command == "design" else ["run", str(cfg), "--out", str(out), "--no-figure"]
        cwd = os.getcwd()
        os.chdir(root / "cfg")  # a relative output path would land here, and be seen
        try:
            code, err = _run_cli(argv)
        finally:
            os.chdir(cwd)
        assert "Traceback" not in err
        assert code in (0, 1)
        if code == 1:
            assert err.startswith("qcdos: error: ") and err.count("\n") == 1
        outside = {p for p in _files(root) - before if out not in (p, *p.parents)}
        assert outside == set()
        assert not Path("/tmp/qcdos-prop-abs").exists() and not Path("/tmp/qcdos-prop-abs.npz").exists()

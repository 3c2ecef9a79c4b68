"""The type hints of qcdos._core (_core.pyi) list exactly the compiled module's public names."""

import ast
import pathlib

from qcdos import _core

PYI = pathlib.Path(__file__).resolve().parents[2] / "python" / "qcdos" / "_core.pyi"


def test_pyi_matches_the_compiled_module():
    tree = ast.parse(PYI.read_text())
    declared = None
    for node in tree.body:
        if isinstance(node, ast.AnnAssign) and getattr(node.target, "id", "") == "__all__":
            declared = set(ast.literal_eval(node.value))
    assert declared is not None, "_core.pyi has no __all__"
    public = {name for name in dir(_core) if not name.startswith("_")}
    assert declared == public, f"regenerate with scripts/gen_pyi.sh: {sorted(declared ^ public)}"
    classes = {node.name for node in tree.body if isinstance(node, ast.ClassDef)}
    assert {"Agent_2_2_1", "AgentDynamic", "Quantizer", "StateEncoder", "Packet"} <= classes

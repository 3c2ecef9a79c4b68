"""The README's Python snippet runs and its commented results are true."""

import pathlib
import re

import numpy as np

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def test_readme_python_snippet_results():
    text = README.read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    q, data = namespace["q"], namespace["data"]
    qcdos = namespace["qcdos"]
    assert np.array_equal(q.index(np.array([0.3, 0.5, -1.6, 9.0])), [0, 1, -2, 5])
    assert len(data) == 18
    assert np.array_equal(qcdos.decode_packet(data, n=2, R=5).indices, [1, -5])
    # the comments in the snippet state exactly these values
    assert "array([ 0,  1, -2,  5], dtype=int32)" in block and "18 bytes" in block

"""Scenario validation: every field is checked and the error names it."""

import math

import numpy as np
import pytest
import scipy.sparse as sp

import qcdos

STAR = np.array([[3, -1, -1, -1], [-1, 1, 0, 0], [-1, 0, 1, 0], [-1, 0, 0, 1]], dtype=float)


def base(**changes):
    fields = dict(A=[[1.1162, 0.1109], [0.2218, 1.1162]], B=[[0.1052, 0.0053], [0, 0.1052]], C=[[1, 2]],
                  K=4.2 * np.eye(2), laplacian=STAR, x0=np.zeros((4, 2)), gamma1=0.85, gamma2=1.4, theta0=2.0,
                  sigma=0.5, R=5, F=[[0.2757], [0.2134]], delta_t=0.1)
    fields.update(changes)
    return qcdos.Scenario(**fields)


def test_valid_scenario_sizes_and_adjacency():
    s = base()
    assert (s.n, s.w, s.v, s.N) == (2, 2, 1, 4)
    assert not s.measured_state
    indptr, indices, weights = s.adjacency_lists()
    assert indptr.tolist() == [0, 3, 4, 5, 6]
    assert indices.tolist() == [1, 2, 3, 0, 0, 0]
    assert weights.tolist() == [1.0] * 6
    sparse = base(laplacian=sp.csr_matrix(STAR))
    assert sp.issparse(sparse.laplacian)
    scalar = qcdos.Scenario(1.1, 1, 1, 0.44, STAR, [1, 2, 3, 4], 0.67, 1.0962, 1.0, 0.5, 19)
    assert scalar.measured_state and scalar.x0.shape == (4, 1)
    assert base().replace(R=7).R == 7


@pytest.mark.parametrize("field, value, match", [
    ("A", np.ones((2, 3)), "square"),
    ("A", [[math.nan, 0], [0, 1]], "NaN"),
    ("B", np.ones((3, 2)), r"expected shape \(2, any\)"),
    ("C", np.ones((1, 3)), r"expected shape \(any, 2\)"),
    ("K", np.ones((1, 2)), r"expected shape \(2, 2\)"),
    ("F", np.ones((1, 2)), r"expected shape \(2, 1\)"),
    ("x0", np.zeros((3, 2)), r"expected shape \(4, 2\)"),
    ("x0", np.full((4, 2), math.inf), "NaN or Inf"),
    ("gamma1", 1.0, "0 < gamma1 < 1"),
    ("gamma1", 0.0, "> 0"),
    ("gamma2", -1.0, "> 0"),
    ("gamma2", math.inf, "finite"),
    ("theta0", 0.0, "> 0"),
    ("sigma", "big", "real number"),
    ("R", 0, "integer"),
    ("R", 2.5, "integer"),
    ("R", True, "integer"),
    ("delta_t", -0.1, "> 0"),
    ("laplacian", STAR + np.triu(np.ones((4, 4)), 1) * 0.5, "symmetric"),
    ("laplacian", np.array([[1.0, 1.0], [1.0, 1.0]]), "off-diagonal"),
    ("laplacian", np.diag([1.0, 1.0]), "row sums"),
    ("laplacian", np.zeros((4, 4)), "connected"),
    ("laplacian", np.zeros((1, 1)), "at least 2"),
])
def test_each_bad_field_is_named(field, value, match):
    with pytest.raises(qcdos.ConfigError, match=match) as err:
        base(**{field: value})
    assert err.value.field == field
    assert isinstance(err.value, ValueError)


def test_disconnected_sparse_graph_and_measured_state_needs_identity():
    two_pairs = sp.block_diag([sp.csr_matrix([[1.0, -1.0], [-1.0, 1.0]])] * 2, format="csr")
    with pytest.raises(qcdos.ConfigError, match="2 components"):
        base(laplacian=two_pairs)
    with pytest.raises(qcdos.ConfigError) as err:
        base(F=None)
    assert err.value.field == "C"


def test_scenario_arrays_are_read_only_copies():
    # A Scenario is immutable: its validated arrays are its own copies and
    # refuse edits in place (the compiled simulator keeps what it derived from
    # them between calls, so an edit would not reach a later run).
    K = np.array([[0.5]])
    x0 = np.array([[1.0], [-1.0]])
    sc = qcdos.Scenario(A=[[1.0]], B=[[1.0]], C=[[1.0]], K=K, F=None, laplacian=[[1.0, -1.0], [-1.0, 1.0]], x0=x0,
                        gamma1=0.9, gamma2=1.2, theta0=1.0, sigma=0.5, R=5)
    for name in ("A", "B", "C", "K", "x0", "laplacian"):
        arr = getattr(sc, name)
        assert not arr.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            arr[0, 0] = 2.0
    K[0, 0] = 0.25  # the caller's arrays stay the caller's
    x0[0, 0] = 3.0
    assert sc.K[0, 0] == 0.5 and sc.x0[0, 0] == 1.0
    assert sc.replace(theta0=2.0).K[0, 0] == 0.5

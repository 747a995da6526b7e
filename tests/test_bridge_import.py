"""Import of external K, M: Harwell-Boeing (ANSYS HBMAT layout), Matrix Market, DOF map."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io
import scipy.sparse as sp

from vbi_jax import VbiInputError
from vbi_jax.bridge import (
    BridgeSpec,
    PierSpec,
    assemble_bridge,
    export_bridge,
    import_bridge,
    modal_reduction,
    read_dof_map,
    read_harwell_boeing,
    read_matrix,
    write_harwell_boeing,
)


def _sym(n=37, seed=0):
    rng = np.random.default_rng(seed)
    A = sp.random(n, n, density=0.15, random_state=rng, data_rvs=lambda k: rng.normal(size=k) * 1e5)
    A = A + A.T + sp.diags(rng.uniform(1e6, 1e9, n))
    return sp.csc_matrix(A)


@pytest.mark.parametrize(
    "fmt",
    [
        dict(ptr_format="(8I10)", ind_format="(8I10)", val_format="(4E20.12)"),
        dict(ptr_format="(16I5)", ind_format="(16I5)", val_format="(1P,4E20.12)"),
        dict(ptr_format="(10I8)", ind_format="(10I8)", val_format="(3D25.16)"),
        dict(ptr_format="(8I10)", ind_format="(8I10)", val_format="(1P4E25.16)", exponent="D"),
    ],
)
def test_hb_rsa_round_trip(tmp_path, fmt):
    A = _sym()
    path = tmp_path / "k.hb"
    write_harwell_boeing(path, A, **fmt)
    text = path.read_text().splitlines()
    assert text[2].startswith("RSA")
    if "D" in fmt["val_format"] or fmt.get("exponent") == "D":
        assert "D+" in text[-1] or "D-" in text[-1]
    B = read_harwell_boeing(path)
    digits = int(fmt["val_format"].split(".")[-1].rstrip(")"))
    assert abs(B - A).max() <= 10.0 ** (1 - digits) * abs(A).max()
    assert B.shape == A.shape and (abs(B - B.T)).max() == 0.0


def test_hb_against_scipy_writer_and_reader(tmp_path):
    # an independent implementation: scipy's own Harwell-Boeing (RUA) reader and writer
    A = _sym(25, seed=3)
    p1 = tmp_path / "scipy.rua"
    scipy.io.hb_write(str(p1), A)
    assert abs(read_harwell_boeing(p1) - A).max() <= 1e-14 * abs(A).max()
    p2 = tmp_path / "ours.rua"
    write_harwell_boeing(p2, A, mxtype="RUA", val_format="(3E25.16)")
    assert abs(scipy.io.hb_read(str(p2)) - A).max() <= 1e-14 * abs(A).max()


def test_matrix_market_round_trip(tmp_path):
    A = _sym(30, seed=1)
    path = tmp_path / "m.mtx"
    scipy.io.mmwrite(str(path), A, symmetry="symmetric", precision=17)
    B = read_matrix(path)
    assert abs(B - A).max() == 0.0


@pytest.fixture(scope="module")
def small_model():
    spec = BridgeSpec(
        spans=(24.0, 30.0, 24.0),
        piers=(PierSpec(height=10.0), PierSpec(height=14.0)),
        radius=150.0,
        max_deck_element=3.0,
    )
    return assemble_bridge(spec)


@pytest.mark.parametrize("ext", [".hb", ".mtx"])
def test_imported_copy_gives_same_modes(tmp_path, small_model, ext):
    m = small_model
    K, M, D = tmp_path / f"K{ext}", tmp_path / f"M{ext}", tmp_path / "map.csv"
    export_bridge(m, K, M, D, val_format="(1P,3D25.16)") if ext == ".hb" else export_bridge(m, K, M, D)
    dm = read_dof_map(D)
    # written in global axes except the two abutment nodes with skew bearings
    assert np.sum(~np.all(np.isclose(dm.node_frames, np.eye(3)), axis=(1, 2))) == 2
    imp = import_bridge(K, M, D)
    assert imp.n_dofs == m.n_dofs
    a, b = modal_reduction(m, 10), modal_reduction(imp, 10)
    np.testing.assert_allclose(np.asarray(b.omega), np.asarray(a.omega), rtol=1e-8)
    np.testing.assert_allclose(
        np.asarray(b.deck_modes), np.asarray(a.deck_modes), atol=1e-8 * float(np.abs(a.deck_modes).max())
    )
    np.testing.assert_allclose(np.asarray(b.participation), np.asarray(a.participation), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(imp.total_mass(), m.total_mass(), rtol=1e-10)
    np.testing.assert_allclose(imp.deck_psi, m.deck_psi, atol=1e-12)
    # the line mass works the same on the imported model
    w1 = imp.with_line_mass(1200.0, -2.5, 2.0).eigen(6)[0]
    w0 = m.with_line_mass(1200.0, -2.5, 2.0).eigen(6)[0]
    np.testing.assert_allclose(w1, w0, rtol=1e-8)


def test_reference_bridge_import_same_frequencies(tmp_path):
    m = assemble_bridge(BridgeSpec())
    files = [tmp_path / n for n in ("K.hb", "M.hb", "map.csv")]
    export_bridge(m, *files, val_format="(4E25.16)")
    imp = import_bridge(*files)
    np.testing.assert_allclose(imp.eigen(10)[0], m.eigen(10)[0], rtol=1e-8)


def test_bad_files_raise_naming_the_file(tmp_path, small_model):
    m = small_model
    K, M, D = tmp_path / "K.hb", tmp_path / "M.hb", tmp_path / "map.csv"
    export_bridge(m, K, M, D)
    # non-symmetric K (RUA)
    A = m.K.copy()
    A[0, 1] += 1e6
    bad = tmp_path / "Kbad.rua"
    write_harwell_boeing(bad, A, mxtype="RUA")
    with pytest.raises(VbiInputError, match="not symmetric") as e:
        import_bridge(bad, M, D)
    assert "Kbad.rua" in str(e.value)
    # wrong size
    small = tmp_path / "small.hb"
    write_harwell_boeing(small, sp.eye(10) * 1e3)
    with pytest.raises(VbiInputError, match="10 x 10") as e:
        import_bridge(K, small, D)
    assert "small.hb" in str(e.value)
    # malformed header
    broken = tmp_path / "broken.hb"
    lines = K.read_text().splitlines()
    lines[2] = "RSA   many rows"
    broken.write_text("\n".join(lines))
    with pytest.raises(VbiInputError, match="MXTYPE") as e:
        read_harwell_boeing(broken)
    assert "broken.hb" in str(e.value)
    lines = K.read_text().splitlines()
    lines[2] = "CSA" + lines[2][3:]
    broken.write_text("\n".join(lines))
    with pytest.raises(VbiInputError, match="not supported"):
        read_harwell_boeing(broken)
    # truncated values
    broken.write_text("\n".join(K.read_text().splitlines()[:-3]))
    with pytest.raises(VbiInputError, match="values"):
        read_harwell_boeing(broken)
    # DOF map: unknown label, duplicate row
    text = D.read_text().replace(",UX,1\n", ",UQ,1\n", 1)
    (tmp_path / "bad_map.csv").write_text(text)
    with pytest.raises(VbiInputError, match="UQ") as e:
        read_dof_map(tmp_path / "bad_map.csv")
    assert "bad_map.csv" in str(e.value) and "line 2" in e.value.field
    lines = D.read_text().splitlines()
    assert lines[2].startswith("dof,")
    lines[2] = lines[2].rsplit(",", 1)[0] + ",1"
    (tmp_path / "dup.csv").write_text("\n".join(lines))
    with pytest.raises(VbiInputError, match="twice"):
        read_dof_map(tmp_path / "dup.csv")


def test_dof_map_plain_rows_and_base(tmp_path):
    # the three-field form `node label row` and 0-based rows
    p = tmp_path / "map.txt"
    p.write_text("base,0\n7 UZ 0\n7 ROTX 1\n8 UZ 2\n8 ROTX 3\nnode 7 0 0 0\nnode 8 10 0 0\ndeck 7 0.0\ndeck 8 10.0\n")
    dm = read_dof_map(p)
    assert list(dm.node_ids) == [7, 8] and list(dm.row_dof) == [2, 3, 2, 3] and list(dm.row_node) == [0, 0, 1, 1]


def test_ansys_mapping_file_with_separate_node_file(tmp_path):
    # HBMAT's .mapping layout (equation, node, DOF label, with a header line) + a node/deck file
    (tmp_path / "job.mapping").write_text(
        " Matrix Eqn   Node   DOF\n      1      10     UY\n      2      10   ROTZ\n"
        "      3      11     UY\n      4      11   ROTZ\n"
    )
    (tmp_path / "nodes.csv").write_text("node,10,0.0,0.0,0.0\nnode,11,5.0,0.0,0.0\ndeck,10,0.0\ndeck,11,5.0\n")
    dm = read_dof_map([tmp_path / "job.mapping", tmp_path / "nodes.csv"])
    assert list(dm.row_dof) == [1, 5, 1, 5] and list(dm.node_ids[dm.row_node]) == [10, 10, 11, 11]


def test_rsa_with_both_triangles_stored(tmp_path):
    # older ANSYS releases wrote RSA files with the full matrix: accepted when symmetric
    A = _sym(12, seed=4)
    p = tmp_path / "full.rsa"
    write_harwell_boeing(p, A, mxtype="RUA", val_format="(3E25.16)")
    lines = p.read_text().splitlines()
    lines[2] = "RSA" + lines[2][3:]
    p.write_text("\n".join(lines) + "\n")
    assert abs(read_harwell_boeing(p) - A).max() <= 1e-14 * abs(A).max()

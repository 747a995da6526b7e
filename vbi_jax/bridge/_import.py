"""Import of externally assembled K and M (e.g. from ANSYS) with a DOF map, and the matching writers.

Matrix files
------------
- Matrix Market (`.mtx`, `.mm`): read with `scipy.io.mmread`.
- Harwell-Boeing as written by ANSYS's HBMAT (`.hb`, `.rsa`, `.hbmat`, any other name): the fixed-format
  header cards (title/key; TOTCRD PTRCRD INDCRD VALCRD RHSCRD; MXTYPE NROW NCOL NNZERO NELTVL; the Fortran
  formats) then the column pointers, row indices and values. Type RSA (real symmetric assembled, one
  triangle stored, normally the lower) and RUA (real unsymmetric assembled, must be symmetric here). Fortran
  formats such as (8I10), (16I5), (4E20.12), (1P,4E20.12), (1P4D20.12), (5F16.8); D exponents accepted.

DOF map (CSV, `#` starts a comment, comma or whitespace separated)
------------------------------------------------------------------
One record per line, the first field names the record:

    dof,<node_id>,<UX|UY|UZ|ROTX|ROTY|ROTZ>,<row>    matrix row (1-based) of that node's DOF
    node,<node_id>,<x>,<y>,<z>                        node coordinates (m), global axes of the bridge
    deck,<node_id>,<s>                                a deck-axis node and its arc length (m)
    frame,<node_id>,<9 numbers>                       optional: rows = the node's DOF axes in global
                                                      (row-major 3x3); default: the global axes
    base,0                                            optional: rows counted from 0 instead of 1

A line `<node_id> <label> <row>` (three fields) is read as a `dof` record, and so is a line
`<row> <node_id> <label>` of the `.mapping` file that ANSYS's HBMAT writes (its header line
"Matrix Eqn Node DOF" is skipped); `read_dof_map` takes several files, so the mapping file can be given
with a second file holding the node and deck records. Global axes: X along the bridge
(chord), Y horizontal, Z up. Every matrix row must appear exactly once; the rows are the free DOFs (the
exporting program has applied the supports).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import scipy.io
import scipy.sparse as sp

from .._errors import VbiInputError
from ._fe import BridgeModel

DOF_LABELS = ("UX", "UY", "UZ", "ROTX", "ROTY", "ROTZ")

_FMT_ITEM = re.compile(r"^(?:(-?\d+)P)?(\d*)([IEDFG])(\d+)(?:\.(\d+))?(?:E\d+)?$", re.IGNORECASE)


def _parse_format(fmt: str, source: str, field: str) -> tuple[int, int, str, int, bool]:
    """(count per line, width, kind, decimals, 1P) of a Fortran format like (1P,4E20.12)."""
    body = fmt.strip()
    if not (body.startswith("(") and body.endswith(")")):
        raise VbiInputError(f"expected a Fortran format in parentheses, got {fmt!r}", source=source, field=field)
    items = [x for x in body[1:-1].replace(" ", "").upper().split(",") if x]
    scale = False
    for item in items:
        if re.fullmatch(r"-?\d+P", item):
            scale = True
            continue
        m = _FMT_ITEM.match(item)
        if m is None:
            break
        if m.group(1) is not None:
            scale = True
        count = int(m.group(2)) if m.group(2) else 1
        return count, int(m.group(4)), m.group(3), int(m.group(5) or 0), scale
    raise VbiInputError(f"cannot read the Fortran format {fmt!r}", source=source, field=field)


def _fortran_float(text: str) -> float:
    t = text.strip().upper().replace("D", "E")
    if "E" not in t:
        # Fortran drops the E for 3-digit exponents: 0.123-100
        m = re.fullmatch(r"([+-]?[\d.]+)([+-]\d+)", t)
        if m:
            t = f"{m.group(1)}E{m.group(2)}"
    return float(t)


def _read_fixed(lines: list[str], n_lines: int, fmt: tuple, n_values: int, source: str, what: str):
    count, width, kind, _, _ = fmt
    if len(lines) < n_lines:
        raise VbiInputError(f"file ends inside the {what} ({len(lines)} of {n_lines} lines)", source=source, field=what)
    conv = int if kind == "I" else _fortran_float
    out = []
    for line in lines[:n_lines]:
        fixed = [line[k * width : (k + 1) * width] for k in range(count)]
        fixed = [f for f in fixed if f.strip()]
        tokens = line.split()
        # reals: blank-separated tokens first (writers that miscount widths); touching fields fail to parse
        # and fall back to the fixed columns. Integers: fixed columns first (touching ints would still parse).
        tries = (tokens, fixed) if kind != "I" else (fixed, tokens)
        for k, fields in enumerate(tries):
            try:
                vals = [conv(f) for f in fields]
                if len(vals) > count:
                    raise ValueError
                break
            except ValueError:
                if k == 1:
                    raise VbiInputError(
                        f"cannot read {line!r} with the format ({count}{kind}{width})", source=source, field=what
                    ) from None
        out += vals
    if len(out) != n_values:
        raise VbiInputError(f"expected {n_values} values, read {len(out)}", source=source, field=what)
    return out


def read_harwell_boeing(path) -> sp.csc_matrix:
    """Read a Harwell-Boeing file of type RSA (stored triangle expanded to the full symmetric matrix) or RUA.

    Returns a `scipy.sparse.csc_matrix` (float64)."""
    path = Path(path)
    source = str(path)
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise VbiInputError("file not found", source=source) from None
    except UnicodeDecodeError:
        raise VbiInputError("not a text (Harwell-Boeing) file", source=source) from None
    if len(lines) < 4:
        raise VbiInputError("too short for the Harwell-Boeing header (4 cards)", source=source, field="header")
    try:
        counts = [int(x) for x in lines[1].split()]
    except ValueError:
        raise VbiInputError(
            f"card 2 should hold the card counts, got {lines[1]!r}", source=source, field="header"
        ) from None
    if len(counts) < 4:
        raise VbiInputError(
            f"card 2 should hold TOTCRD PTRCRD INDCRD VALCRD [RHSCRD], got {lines[1]!r}", source=source, field="header"
        )
    _, ptrcrd, indcrd, valcrd = counts[:4]
    rhscrd = counts[4] if len(counts) > 4 else 0
    card3 = lines[2]
    mxtype = card3[:3].upper()
    try:
        sizes = [int(x) for x in card3[3:].split()]
    except ValueError:
        raise VbiInputError(
            f"card 3 should be MXTYPE NROW NCOL NNZERO, got {card3!r}", source=source, field="header"
        ) from None
    if len(sizes) < 3:
        raise VbiInputError(f"card 3 should be MXTYPE NROW NCOL NNZERO, got {card3!r}", source=source, field="header")
    nrow, ncol, nnz = sizes[:3]
    if mxtype not in ("RSA", "RUA"):
        raise VbiInputError(
            f"matrix type {mxtype!r} not supported (expected RSA or RUA: real, assembled)",
            source=source,
            field="MXTYPE",
        )
    if nrow != ncol or nrow <= 0:
        raise VbiInputError(f"expected a square matrix, got {nrow} x {ncol}", source=source, field="NROW")
    fmts = re.findall(r"\([^)]*\)", lines[3])
    if len(fmts) < 3:
        raise VbiInputError(
            f"card 4 should hold the pointer, index and value formats, got {lines[3]!r}", source=source, field="header"
        )
    pf = _parse_format(fmts[0], source, "PTRFMT")
    inf = _parse_format(fmts[1], source, "INDFMT")
    vf = _parse_format(fmts[2], source, "VALFMT")
    if pf[2] != "I" or inf[2] != "I":
        raise VbiInputError("pointer and index formats must be integer (I)", source=source, field="header")
    body = lines[4 + (1 if rhscrd > 0 else 0) :]
    ptr = _read_fixed(body, ptrcrd, pf, ncol + 1, source, "pointers")
    ind = _read_fixed(body[ptrcrd:], indcrd, inf, nnz, source, "row indices")
    val = _read_fixed(body[ptrcrd + indcrd :], valcrd, vf, nnz, source, "values")
    ptr = np.array(ptr) - 1
    ind = np.array(ind) - 1
    if ptr[0] != 0 or ptr[-1] != nnz or np.any(np.diff(ptr) < 0):
        raise VbiInputError(
            "column pointers must start at 1, rise, and end at NNZERO + 1", source=source, field="pointers"
        )
    if ind.size and (ind.min() < 0 or ind.max() >= nrow):
        raise VbiInputError(f"row index outside 1..{nrow}", source=source, field="row indices")
    A = sp.csc_matrix((np.array(val, float), ind, ptr), shape=(nrow, ncol))
    if mxtype == "RSA":
        coo = A.tocoo()
        lower = np.all(coo.row >= coo.col)
        upper = np.all(coo.row <= coo.col)
        if lower or upper:
            A = (A + A.T - sp.diags(A.diagonal())).tocsc()
        elif abs(A - A.T).max() > 1e-10 * abs(A).max():
            # both triangles stored (older ANSYS releases did so): accept only if they agree
            raise VbiInputError(
                "a symmetric (RSA) file stores both triangles and they differ", source=source, field="row indices"
            )
    return A


def _fortran_e(x: float, width: int, digits: int, scale: bool, exponent: str) -> str:
    if scale:  # 1P: one digit before the point
        text = f"{x:.{digits}E}"
    else:  # 0.ddd form
        if x == 0.0:
            text = f"0.{'0' * digits}E+00"
        else:
            m, e = f"{abs(x):.{digits - 1}E}".split("E")
            text = ("-" if x < 0 else "") + "0." + m.replace(".", "") + f"E{int(e) + 1:+03d}"
    text = text.replace("E", exponent)
    if len(text) > width:
        raise ValueError(f"{x!r} does not fit in a field of {width}")
    return text.rjust(width)


def write_harwell_boeing(
    path,
    A,
    *,
    title: str = "vbi-jax matrix",
    key: str = "VBIJAX",
    mxtype: str = "RSA",
    ptr_format: str = "(8I10)",
    ind_format: str = "(8I10)",
    val_format: str = "(4E20.12)",
    exponent: str = "E",
) -> None:
    """Write a square matrix `A` (dense or sparse) in the Harwell-Boeing layout of ANSYS's HBMAT.

    `mxtype` "RSA" stores the lower triangle (A must be symmetric), "RUA" all entries. `val_format` is a
    Fortran E or D format, with or without 1P, e.g. "(4E20.12)", "(1P,4E20.12)", "(3D25.16)"; `exponent`
    "D" writes D exponents."""
    A = sp.csc_matrix(A, dtype=float)
    mxtype = mxtype.upper()
    if mxtype not in ("RSA", "RUA"):
        raise VbiInputError(f"expected RSA or RUA, got {mxtype!r}", field="mxtype")
    if mxtype == "RSA":
        A = sp.tril(A).tocsc()
    A.sort_indices()
    n = A.shape[0]
    pf = _parse_format(ptr_format, "write_harwell_boeing", "ptr_format")
    inf = _parse_format(ind_format, "write_harwell_boeing", "ind_format")
    vf = _parse_format(val_format, "write_harwell_boeing", "val_format")

    def ints(values, fmt):
        count, width = fmt[0], fmt[1]
        return ["".join(f"{v:{width}d}" for v in values[i : i + count]) for i in range(0, len(values), count)]

    def reals(values, fmt):
        count, width, kind, digits, scale = fmt
        exp = "D" if (kind == "D" or exponent.upper() == "D") else "E"
        return [
            "".join(_fortran_e(v, width, digits, scale, exp) for v in values[i : i + count])
            for i in range(0, len(values), count)
        ]

    p_lines = ints(list(A.indptr + 1), pf)
    i_lines = ints(list(A.indices + 1), inf)
    v_lines = reals(list(A.data), vf)
    tot = len(p_lines) + len(i_lines) + len(v_lines)
    head = [
        f"{title:<72.72}{key:<8.8}",
        f"{tot:14d}{len(p_lines):14d}{len(i_lines):14d}{len(v_lines):14d}{0:14d}",
        f"{mxtype:<3}{'':11}{n:14d}{n:14d}{A.nnz:14d}{0:14d}",
        f"{ptr_format:<16}{ind_format:<16}{val_format:<20}{'':<20}",
    ]
    Path(path).write_text("\n".join(head + p_lines + i_lines + v_lines) + "\n")


def read_matrix(path) -> sp.csc_matrix:
    """Read a matrix file: Matrix Market by extension `.mtx`/`.mm`, else Harwell-Boeing."""
    path = Path(path)
    if path.suffix.lower() in (".mtx", ".mm"):
        if not path.is_file():
            raise VbiInputError("file not found", source=str(path))
        try:
            A = scipy.io.mmread(str(path))
        except Exception as exc:  # scipy raises several types on malformed files
            raise VbiInputError(f"not a readable Matrix Market file ({exc})", source=str(path)) from None
        A = sp.csc_matrix(A, dtype=float)
        if A.shape[0] != A.shape[1]:
            raise VbiInputError(f"expected a square matrix, got {A.shape[0]} x {A.shape[1]}", source=str(path))
        return A
    return read_harwell_boeing(path)


@dataclasses.dataclass(frozen=True, eq=False)
class DofMap:
    """What each matrix row means, and where the deck is.

    - `node_ids`: (nn,) external node numbers; `node_xyz`: (nn, 3) coordinates (m);
      `node_frames`: (nn, 3, 3) rows = the node's DOF axes in global (identity unless given).
    - `row_node`, `row_dof`: (n,) node index and local DOF 0..5 (UX..ROTZ) of matrix row 0..n-1.
    - `deck_nodes`: node indices along the deck in increasing s; `deck_s`: arc lengths (m).
    """

    node_ids: np.ndarray
    node_xyz: np.ndarray
    node_frames: np.ndarray
    row_node: np.ndarray
    row_dof: np.ndarray
    deck_nodes: np.ndarray
    deck_s: np.ndarray

    @property
    def n_rows(self) -> int:
        return int(self.row_node.size)


def read_dof_map(path) -> DofMap:
    """Read the DOF map CSV described in this module's docstring. `path` may also be a list of files whose
    records are merged (e.g. an ANSYS `.mapping` file plus a file with the node and deck records)."""
    paths = [Path(p) for p in path] if isinstance(path, (list, tuple)) else [Path(path)]
    source = ", ".join(str(p) for p in paths)
    lines = []
    for p in paths:
        try:
            lines += [(f"{p.name} line {i}", raw) for i, raw in enumerate(p.read_text().splitlines(), 1)]
        except FileNotFoundError:
            raise VbiInputError("file not found", source=str(p)) from None
    base = 1
    dofs, coords, deck, frames = [], {}, {}, {}
    for where, raw in lines:
        line = raw.split("#", 1)[0].strip()
        if not line or line.lower().startswith("matrix eqn"):  # the header of ANSYS's .mapping file
            continue
        f = [x for x in re.split(r"[,\s]+", line) if x]
        rec = f[0].lower()
        lineno = where
        try:
            if rec == "base":
                base = int(f[1])
                if base not in (0, 1):
                    raise VbiInputError(f"base must be 0 or 1, got {base}", source=source, field=where)
            elif (
                rec == "dof"
                or (len(f) == 3 and f[1].upper() in DOF_LABELS)
                or (len(f) == 3 and f[0].isdigit() and not f[2].lstrip("+-").replace(".", "").isdigit())
            ):
                if rec == "dof":
                    g = f[1:]
                elif f[1].upper() in DOF_LABELS:
                    g = f  # node label row
                else:
                    g = [f[1], f[2], f[0]]  # ANSYS .mapping: equation node label
                if len(g) != 3:
                    raise ValueError
                label = g[1].upper()
                if label not in DOF_LABELS:
                    raise VbiInputError(
                        f"unknown DOF label {g[1]!r} (expected one of {DOF_LABELS})", source=source, field=where
                    )
                dofs.append((int(g[0]), DOF_LABELS.index(label), int(g[2]), lineno))
            elif rec == "node":
                if len(f) != 5:
                    raise ValueError
                coords[int(f[1])] = [float(x) for x in f[2:5]]
            elif rec == "deck":
                if len(f) != 3:
                    raise ValueError
                deck[int(f[1])] = float(f[2])
            elif rec == "frame":
                if len(f) != 11:
                    raise ValueError
                frames[int(f[1])] = np.array([float(x) for x in f[2:]]).reshape(3, 3)
            else:
                raise VbiInputError(
                    f"unknown record {f[0]!r} (expected dof, node, deck, frame or base)", source=source, field=where
                )
        except (ValueError, IndexError) as exc:
            if isinstance(exc, VbiInputError):
                raise
            raise VbiInputError(f"cannot read {raw.strip()!r}", source=source, field=where) from None
    if not dofs:
        raise VbiInputError("no dof records", source=source, field="dof")
    if len(deck) < 2:
        raise VbiInputError("need at least two deck records (node and arc length)", source=source, field="deck")
    ids = sorted(set(coords))
    index = {nid: i for i, nid in enumerate(ids)}
    seen_rows, seen_pairs = {}, set()
    for nid, j, row, lineno in dofs:
        if nid not in index:
            raise VbiInputError(f"node {nid} has DOFs but no node record (coordinates)", source=source, field=lineno)
        if (nid, j) in seen_pairs:
            raise VbiInputError(f"node {nid} {DOF_LABELS[j]} listed twice", source=source, field=lineno)
        seen_pairs.add((nid, j))
        if row - base in seen_rows:
            raise VbiInputError(f"row {row} listed twice", source=source, field=lineno)
        seen_rows[row - base] = (index[nid], j)
    n = len(dofs)
    if sorted(seen_rows) != list(range(n)):
        raise VbiInputError(f"rows must be {base}..{n - 1 + base}, each once", source=source, field="dof")
    for nid in deck:
        if nid not in index:
            raise VbiInputError(f"deck node {nid} has no node record", source=source, field="deck")
    nf = np.repeat(np.eye(3)[None], len(ids), 0)
    for nid, F in frames.items():
        if nid not in index:
            raise VbiInputError(f"frame for unknown node {nid}", source=source, field="frame")
        if not np.allclose(F @ F.T, np.eye(3), atol=1e-8) or np.linalg.det(F) < 0:
            raise VbiInputError(f"frame of node {nid} is not a rotation", source=source, field="frame")
        nf[index[nid]] = F
    order = sorted(deck, key=lambda k: deck[k])
    ds = np.array([deck[k] for k in order])
    if np.any(np.diff(ds) <= 0):
        raise VbiInputError("deck arc lengths must be distinct", source=source, field="deck")
    rn = np.array([seen_rows[r][0] for r in range(n)])
    rd = np.array([seen_rows[r][1] for r in range(n)])
    return DofMap(
        node_ids=np.array(ids),
        node_xyz=np.array([coords[k] for k in ids], float),
        node_frames=nf,
        row_node=rn,
        row_dof=rd,
        deck_nodes=np.array([index[k] for k in order]),
        deck_s=ds,
    )


def write_dof_map(path, dof_map: DofMap) -> None:
    """Write `dof_map` in the CSV layout read by `read_dof_map` (rows 1-based)."""
    out = ["# vbi-jax DOF map: dof,node,label,row(1-based) | node,id,x,y,z (m) | deck,id,s (m) | frame,id,3x3"]
    for r, (a, j) in enumerate(zip(dof_map.row_node, dof_map.row_dof)):
        out.append(f"dof,{dof_map.node_ids[a]},{DOF_LABELS[j]},{r + 1}")
    for nid, x in zip(dof_map.node_ids, dof_map.node_xyz):
        out.append(f"node,{nid},{float(x[0])!r},{float(x[1])!r},{float(x[2])!r}")
    for a, s in zip(dof_map.deck_nodes, dof_map.deck_s):
        out.append(f"deck,{dof_map.node_ids[a]},{float(s)!r}")
    for nid, F in zip(dof_map.node_ids, dof_map.node_frames):
        if not np.allclose(F, np.eye(3), atol=0, rtol=0):
            out.append(f"frame,{nid}," + ",".join(repr(float(v)) for v in F.ravel()))
    Path(path).write_text("\n".join(out) + "\n")


def import_bridge(
    K_file,
    M_file,
    dof_map_file,
    *,
    damping_ratio: float = 0.05,
    damping_modes: tuple[int, int] = (1, 2),
    symmetry_rtol: float = 1e-8,
) -> BridgeModel:
    """A `BridgeModel` from externally assembled stiffness and mass matrices on the free DOFs and a DOF map.

    Arguments:
        K_file: the stiffness matrix (N/m) file: Matrix Market by extension `.mtx`/`.mm`, else Harwell-Boeing.
        M_file: the mass matrix (kg) file, in the same formats.
        dof_map_file: the DOF map CSV (see the module docstring), or a list of files whose records are merged.
        damping_ratio: the Rayleigh damping ratio, fitted to `damping_modes`.
        damping_modes: the two modes (1-based) the Rayleigh damping is fitted to.
        symmetry_rtol: the largest max |A - A^T| accepted, relative to max |A|.

    Returns:
        The `BridgeModel` (its K and M symmetrised). Raises `VbiInputError` naming the file if a matrix's size
        differs from the DOF map's row count, if it is zero or not finite, or if it is not symmetric to
        `symmetry_rtol`."""
    K = read_matrix(K_file)
    M = read_matrix(M_file)
    dm = read_dof_map(dof_map_file)
    for A, f in ((K, K_file), (M, M_file)):
        if A.shape[0] != dm.n_rows:
            raise VbiInputError(
                f"matrix is {A.shape[0]} x {A.shape[1]} but the DOF map {dof_map_file} lists {dm.n_rows} rows",
                source=str(f),
            )
        asym = abs(A - A.T).max()
        scale = abs(A).max()
        if not np.isfinite(scale) or scale == 0:
            raise VbiInputError("matrix is zero or not finite", source=str(f))
        if asym > symmetry_rtol * scale:
            raise VbiInputError(
                f"matrix is not symmetric (max |A - A^T| = {asym:.3e}, max |A| = {scale:.3e})", source=str(f)
            )
    Kd, Md = K.toarray(), M.toarray()
    Kd, Md = 0.5 * (Kd + Kd.T), 0.5 * (Md + Md.T)
    dofs = np.stack([dm.row_node, dm.row_dof], -1)
    return BridgeModel.from_full(
        Kd,
        Md,
        dofs,
        np.zeros(dm.n_rows, bool),
        dm.node_xyz,
        dm.node_frames,
        dm.deck_nodes,
        dm.deck_s,
        (),
        damping_ratio,
        damping_modes,
        node_ids=dm.node_ids,
    )


def export_bridge(model: BridgeModel, K_file, M_file, dof_map_file, *, global_axes: bool = True, **hb_options) -> None:
    """Write `model`'s free-DOF K and M (Harwell-Boeing unless the name ends in .mtx/.mm) and its DOF map.

    Arguments:
        model: the `BridgeModel`.
        K_file, M_file: the paths the stiffness (N/m) and mass (kg) matrices are written to.
        dof_map_file: the path of the DOF map CSV (the layout `import_bridge` reads).
        global_axes: if True (default), nodes whose 6 DOFs are all free are written in the global axes (like
            an FE program without rotated nodes); nodes with partial restraints (the bearings) keep their
            nodal frame in a `frame` record. If False, every node keeps its nodal frame.
        **hb_options: passed to `write_harwell_boeing` (`title`, `key`, `mxtype`, the Fortran formats).

    Returns:
        None; the three files are written."""
    K, M = model.K, model.M
    frames = model.node_frames.copy()
    if global_axes:
        n = model.n_dofs
        Q = np.eye(n)
        for a in range(model.node_xyz.shape[0]):
            rows = [model.dof_index(a, j) for j in range(6)]
            if min(rows) < 0:
                continue
            F = model.node_frames[a]
            for blk in (0, 3):
                r = np.array(rows[blk : blk + 3])
                Q[np.ix_(r, r)] = F  # u_nodal = F u_global
            frames[a] = np.eye(3)
        K, M = Q.T @ K @ Q, Q.T @ M @ Q
        K, M = 0.5 * (K + K.T), 0.5 * (M + M.T)
    used = np.unique(model.dofs[:, 0])
    deck = model.deck_nodes
    keep = np.union1d(used, deck)
    remap = -np.ones(model.node_xyz.shape[0], int)
    remap[keep] = np.arange(keep.size)
    dm = DofMap(
        node_ids=model.node_ids[keep] + (1 if model.spec is not None else 0),
        node_xyz=model.node_xyz[keep],
        node_frames=frames[keep],
        row_node=remap[model.dofs[:, 0]],
        row_dof=model.dofs[:, 1],
        deck_nodes=remap[deck],
        deck_s=model.deck_s,
    )
    for A, f in ((K, K_file), (M, M_file)):
        if Path(f).suffix.lower() in (".mtx", ".mm"):
            scipy.io.mmwrite(str(f), sp.coo_matrix(np.where(np.abs(A) > 0, A, 0.0)), symmetry="symmetric", precision=17)
        else:
            write_harwell_boeing(f, sp.csc_matrix(A), **hb_options)
    write_dof_map(dof_map_file, dm)

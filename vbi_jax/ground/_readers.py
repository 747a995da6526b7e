"""Accelerogram readers: PEER NGA AT2, K-NET ASCII and plain CSV / column text.

The format is detected from the file's content, never from its extension. Every reader returns a
`ComponentRecord` with the acceleration in m/s^2 and validates the file before returning: a malformed,
truncated or non-numeric file raises `VbiInputError` naming the file, the line or field and what was expected.
This is set-up code (NumPy); nothing here runs inside jit.
"""

from __future__ import annotations

from .._constants import GRAVITY

import dataclasses
import math
import re
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .._errors import VbiInputError

"""Standard gravity, m/s^2 (the factor PEER uses for records in units of g)."""

# accepted spellings of acceleration units -> factor to m/s^2
_UNIT_FACTORS: dict[str, float] = {
    "g": GRAVITY,
    "m/s2": 1.0,
    "m/s^2": 1.0,
    "m/s/s": 1.0,
    "m/s**2": 1.0,
    "m/sec2": 1.0,
    "m/sec/sec": 1.0,
    "mps2": 1.0,
    "gal": 0.01,
    "cm/s2": 0.01,
    "cm/s^2": 0.01,
    "cm/s/s": 0.01,
    "cm/s**2": 0.01,
    "cm/sec2": 0.01,
    "cm/sec/sec": 0.01,
    "mm/s2": 0.001,
    "mm/s^2": 0.001,
}

FORMATS = ("PEER-AT2", "K-NET", "CSV")


def unit_factor(units: str, *, source: str | None = None, field: str = "units") -> float:
    """Factor converting acceleration in `units` to m/s^2.

    Accepted (case-insensitive): `"g"` (9.80665 m/s^2), `"m/s2"` (also `m/s^2`, `m/s/s`), `"gal"` and
    `"cm/s2"` (0.01 m/s^2), `"mm/s2"`. Anything else raises `VbiInputError`.
    """
    key = str(units).strip().lower().replace(" ", "")
    if key not in _UNIT_FACTORS:
        raise VbiInputError(
            f"unknown acceleration units {units!r}; expected one of 'g', 'm/s2', 'gal', 'cm/s2', 'mm/s2'",
            source=source,
            field=field,
        )
    return _UNIT_FACTORS[key]


@dataclasses.dataclass(frozen=True, eq=False)  # arrays inside: compare by identity
class ComponentRecord:
    """One component of a recorded (or tabulated) ground acceleration, as read from a file.

    **Fields:**

    - `acc`: the acceleration samples, m/s^2 (NumPy float64, shape `(npts,)`).
    - `dt`: the sampling interval, s.
    - `format`: `"PEER-AT2"`, `"K-NET"` or `"CSV"`.
    - `event`, `date`, `station`, `component`: metadata from the header (empty strings when unknown).
    - `units`: the units the values were stored in before conversion (e.g. `"g"`, `"counts*7845/8223790 gal"`).
    - `source`: the path the record was read from.
    - `extra`: other header entries (K-NET: origin time, magnitude, coordinates, header max. acc.).

    `npts` (number of samples), `duration` (s) and `pga` (max |acc|, m/s^2) are derived properties.
    """

    acc: np.ndarray
    dt: float
    format: str
    event: str = ""
    date: str = ""
    station: str = ""
    component: str = ""
    units: str = "m/s2"
    source: str = ""
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def npts(self) -> int:
        return int(self.acc.shape[0])

    @property
    def pga(self) -> float:
        """Peak ground acceleration max |acc|, m/s^2."""
        return float(np.max(np.abs(self.acc))) if self.acc.size else 0.0

    @property
    def duration(self) -> float:
        """(npts - 1) * dt, s."""
        return (self.npts - 1) * self.dt

    @property
    def time(self) -> np.ndarray:
        """Sample times from the first sample, s."""
        return np.arange(self.npts) * self.dt


# ----------------------------------------------------------------------------------------------- helpers

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?"
# `NPTS=   7945, DT=   .0050 SEC,` (comma optional, anything may follow)
_NPTS_DT_OLD = re.compile(rf"NPTS\s*=\s*(\d+)\s*[,;]?\s*DT\s*=\s*({_NUM})", re.IGNORECASE)
# newer NGA-West2 layout: `  7945    .0050    NPTS, DT`
_NPTS_DT_NEW = re.compile(rf"^\s*(\d+)\s*[,;]?\s+({_NUM})\s+NPTS\s*,\s*DT", re.IGNORECASE)


def _read_text(path) -> tuple[str, str]:
    p = Path(path)
    src = str(p)
    if not p.exists():
        raise VbiInputError("file not found", source=src)
    if not p.is_file():
        raise VbiInputError("expected a file, got a directory or special file", source=src)
    raw = p.read_bytes()
    if not raw.strip():
        raise VbiInputError("the file is empty; expected an accelerogram (PEER AT2, K-NET or CSV)", source=src)
    # latin-1 never fails; headers are ASCII in every format handled here
    return raw.decode("latin-1"), src


def _parse_floats(tokens: list[str], lines_of: list[int], src: str, what: str) -> np.ndarray:
    """Tokens -> float64 array; the first bad token is reported with its line number."""
    try:
        vals = np.array([float(t.replace("D", "E").replace("d", "e")) for t in tokens], dtype=np.float64)
    except ValueError:
        for tok, ln in zip(tokens, lines_of):
            try:
                float(tok.replace("D", "E").replace("d", "e"))
            except ValueError:
                raise VbiInputError(
                    f"non-numeric value {tok!r} on line {ln}; expected {what}", source=src, field="data"
                ) from None
        raise  # pragma: no cover
    bad = ~np.isfinite(vals)
    if bad.any():
        k = int(np.argmax(bad))
        raise VbiInputError(
            f"value {tokens[k]!r} on line {lines_of[k]} is not finite; expected {what}", source=src, field="data"
        )
    return vals


def _tokens(lines: list[str], first_line_no: int, splitter=None) -> tuple[list[str], list[int]]:
    toks: list[str] = []
    where: list[int] = []
    for i, line in enumerate(lines):
        parts = line.split() if splitter is None else [t for t in splitter.split(line.strip()) if t]
        toks.extend(parts)
        where.extend([first_line_no + i] * len(parts))
    return toks, where


def detect_format(text: str) -> str:
    """Format of an accelerogram from its content: `"PEER-AT2"`, `"K-NET"` or `"CSV"`."""
    lines = text.splitlines()
    head = lines[:12]
    if any(l.strip().startswith("Origin Time") for l in head[:3]) and any("Scale Factor" in l for l in lines[:20]):
        return "K-NET"
    if any("PEER" in l.upper() for l in head[:2]) or any(
        _NPTS_DT_OLD.search(l) or _NPTS_DT_NEW.search(l) for l in head
    ):
        return "PEER-AT2"
    return "CSV"


# ----------------------------------------------------------------------------------------------- PEER AT2


def read_at2(path) -> ComponentRecord:
    """Read a PEER NGA `.AT2` accelerogram (values in g) into m/s^2.

    The header is 4 lines: a title, `Event, M/D/YYYY, Station, Component`, the units line
    (`ACCELERATION TIME SERIES IN UNITS OF G`) and the NPTS/DT line. NPTS and DT are read by regex, so all
    variants are accepted: `NPTS=  n, DT=  .dddd SEC,` with or without the trailing comma, with filter
    information appended, DT without a leading zero, and the newer `n  dt  NPTS, DT` layout. CRLF and LF
    line endings both work. Exactly NPTS values must follow (any number per line, trailing blank lines
    allowed); fewer or more raise `VbiInputError`.
    """
    text, src = _read_text(path)
    lines = text.splitlines()
    k_hdr, npts, dt = None, None, None
    for i, line in enumerate(lines[:12]):
        m = _NPTS_DT_OLD.search(line) or _NPTS_DT_NEW.search(line)
        if m:
            k_hdr, npts, dt_txt = i, int(m.group(1)), m.group(2)
            dt = float(dt_txt.replace("D", "E").replace("d", "e"))
            break
    if k_hdr is None:
        raise VbiInputError(
            "no NPTS/DT header line found in the first 12 lines; expected e.g. 'NPTS=  7945, DT=  .0050 SEC'",
            source=src,
            field="NPTS/DT",
        )
    if npts <= 0:
        raise VbiInputError(f"NPTS = {npts}; expected a positive number of points", source=src, field="NPTS")
    if not (math.isfinite(dt) and dt > 0):
        raise VbiInputError(f"DT = {dt!r}; expected a time step > 0 s", source=src, field="DT")

    event = date = station = component = ""
    if k_hdr >= 2:
        parts = [p.strip() for p in lines[1].split(",")]
        if len(parts) >= 4:
            event, date, component = parts[0], parts[1], parts[-1]
            station = ", ".join(parts[2:-1])
        elif parts:
            event = ", ".join(parts)
    units = "g"
    for line in lines[:k_hdr]:
        mu = re.search(r"UNITS\s+OF\s+([A-Za-z/\^*0-9]+)", line, re.IGNORECASE)
        if mu:
            units = mu.group(1)
            break
    factor = unit_factor(units, source=src, field="units (header line 3)")

    toks, where = _tokens(lines[k_hdr + 1 :], k_hdr + 2)
    if len(toks) < npts:
        raise VbiInputError(
            f"truncated: header says NPTS = {npts} but only {len(toks)} values follow", source=src, field="NPTS"
        )
    if len(toks) > npts:
        raise VbiInputError(
            f"malformed: header says NPTS = {npts} but {len(toks)} values follow", source=src, field="NPTS"
        )
    vals = _parse_floats(toks, where, src, "a number in units of " + units)
    return ComponentRecord(
        acc=vals * factor,
        dt=dt,
        format="PEER-AT2",
        event=event,
        date=date,
        station=station,
        component=component,
        units=units.lower() if units.upper() == "G" else units,
        source=src,
    )


# ----------------------------------------------------------------------------------------------- K-NET

_KNET_KEYS = (
    "Origin Time",
    "Lat.",
    "Long.",
    "Depth. (km)",
    "Mag.",
    "Station Code",
    "Station Lat.",
    "Station Long.",
    "Station Height(m)",
    "Record Time",
    "Sampling Freq(Hz)",
    "Duration Time(s)",
    "Dir.",
    "Scale Factor",
    "Max. Acc. (gal)",
    "Last Correction",
    "Memo.",
)
_KNET_HEADER_LINES = 17


def read_knet(path) -> ComponentRecord:
    """Read a K-NET / KiK-net ASCII accelerogram (NIED) into m/s^2.

    The 17-line header gives `Sampling Freq(Hz)` (dt = 1/f), `Scale Factor  X(gal)/Y`, `Dir.`,
    `Station Code`, `Origin Time` (JST), `Mag.` and more; integer counts follow (8 per line). The
    acceleration is `count * X / Y` gal, minus its mean (the counts carry a DC offset), times 0.01 to m/s^2.
    `Duration Time(s) * Sampling Freq` values are expected; fewer raise `VbiInputError` (truncated).
    """
    text, src = _read_text(path)
    lines = text.splitlines()
    if len(lines) < _KNET_HEADER_LINES + 1:
        raise VbiInputError(
            f"only {len(lines)} lines; expected the 17-line K-NET header followed by counts", source=src
        )
    hdr: dict[str, str] = {}
    for ln in lines[:_KNET_HEADER_LINES]:
        for key in _KNET_KEYS:
            if ln.startswith(key):
                hdr[key] = ln[len(key) :].strip()
                break
    for key in ("Sampling Freq(Hz)", "Scale Factor"):
        if key not in hdr:
            raise VbiInputError(f"header line {key!r} missing; expected the 17-line K-NET header", source=src)
    mf = re.match(rf"({_NUM})", hdr["Sampling Freq(Hz)"])
    freq = float(mf.group(1)) if mf else float("nan")
    if not (math.isfinite(freq) and freq > 0):
        raise VbiInputError(
            f"{hdr['Sampling Freq(Hz)']!r}; expected a sampling frequency > 0 Hz, e.g. '100Hz'",
            source=src,
            field="Sampling Freq(Hz)",
        )
    ms = re.match(rf"\s*({_NUM})\s*\(gal\)\s*/\s*({_NUM})", hdr["Scale Factor"])
    if not ms:
        raise VbiInputError(
            f"{hdr['Scale Factor']!r}; expected 'X(gal)/Y', e.g. '7845(gal)/8223790'", source=src, field="Scale Factor"
        )
    sx, sy = float(ms.group(1)), float(ms.group(2))
    if not (math.isfinite(sx) and math.isfinite(sy) and sy != 0 and sx != 0):
        raise VbiInputError(
            f"{hdr['Scale Factor']!r}; expected non-zero finite X and Y", source=src, field="Scale Factor"
        )

    toks, where = _tokens(lines[_KNET_HEADER_LINES:], _KNET_HEADER_LINES + 1)
    for tok, ln in zip(toks, where):
        if not re.fullmatch(r"[-+]?\d+", tok):
            raise VbiInputError(
                f"non-integer value {tok!r} on line {ln}; expected integer counts", source=src, field="data"
            )
    if len(toks) < 2:
        raise VbiInputError(f"only {len(toks)} counts; expected a time series", source=src, field="data")
    expected = None
    if "Duration Time(s)" in hdr:
        md = re.match(rf"({_NUM})", hdr["Duration Time(s)"])
        if md:
            expected = int(round(float(md.group(1)) * freq))
    if expected is not None and len(toks) < expected:
        raise VbiInputError(
            f"truncated: Duration Time(s) x Sampling Freq = {expected} samples expected, {len(toks)} found",
            source=src,
            field="data",
        )
    counts = np.array([int(t) for t in toks], dtype=np.float64)
    gal = counts * (sx / sy)
    gal = gal - gal.mean()

    origin = hdr.get("Origin Time", "")
    mag = hdr.get("Mag.", "")
    extra: dict[str, Any] = {}
    for key, name in (
        ("Lat.", "epicentre_lat_deg"),
        ("Long.", "epicentre_long_deg"),
        ("Depth. (km)", "depth_km"),
        ("Mag.", "magnitude"),
        ("Station Lat.", "station_lat_deg"),
        ("Station Long.", "station_long_deg"),
        ("Max. Acc. (gal)", "header_max_acc_gal"),
    ):
        try:
            extra[name] = float(hdr[key])
        except (KeyError, ValueError):
            pass
    extra["origin_time_jst"] = origin
    return ComponentRecord(
        acc=gal * 0.01,
        dt=1.0 / freq,
        format="K-NET",
        event=f"Origin {origin} JST, M{mag}".strip() if origin else "",
        date=origin.split()[0] if origin else "",
        station=hdr.get("Station Code", ""),
        component=hdr.get("Dir.", ""),
        units=f"counts*{ms.group(1)}/{ms.group(2)} gal",
        source=src,
        extra=extra,
    )


# ----------------------------------------------------------------------------------------------- CSV

_SPLIT = re.compile(r"[,;\s]+")
_UNITS_HINT = re.compile(r"[\(\[]\s*([A-Za-z/\^*0-9]+)\s*[\)\]]")
# unit spellings of a header's names (lower case, no spaces) -> the `unit_factor` key
_HEADER_UNITS = {
    **{k: k for k in _UNIT_FACTORS},
    "mps2": "m/s2",
    "ms2": "m/s2",
    "ms-2": "m/s2",
    "m.s-2": "m/s2",
    "m/s**2": "m/s2",
    "cms2": "cm/s2",
    "cm.s-2": "cm/s2",
    "gals": "gal",
}


def header_units(header: Sequence[str], *, source: str | None = None) -> str | None:
    """The acceleration units a CSV header names (a `unit_factor` spelling), or None when it names none.

    Each header line is split into names at commas, semicolons, tabs and spaces; a name gives units when it
    is one (`g`, `gal`, `m/s2`, `m/s^2`, `cm/s2`, ...; case-insensitive), ends in one after an underscore
    or a hyphen (`acc_g`, `acc-m/s2`, `a_cm/s2`, `accel_gal`), or holds one in brackets (`acc (g)`,
    `a[m/s^2]`). Time units (`s`, `time_s`) are not acceleration units and are passed over. Two different
    acceleration units in one header raise `VbiInputError`."""
    found: list[str] = []
    for line in header:
        line = line.lstrip("#")
        cands = [m.group(1) for m in _UNITS_HINT.finditer(line)]
        for name in _SPLIT.split(_UNITS_HINT.sub(" ", line)):
            name = name.strip().strip("\"'")
            if not name:
                continue
            cands.append(name)
            for sep in ("_", "-"):
                if sep in name:
                    cands.append(name.rsplit(sep, 1)[1])
        for c in cands:
            key = c.strip().lower().replace(" ", "")
            if key in _HEADER_UNITS and key != "s":
                found.append(_HEADER_UNITS[key])
    distinct = sorted({f for f in found}, key=found.index)
    same = {_UNIT_FACTORS[f] for f in distinct}
    if len(same) > 1:
        raise VbiInputError(
            f"the header names different acceleration units {distinct}; pass units to choose",
            source=source,
            field="units",
        )
    return distinct[0] if distinct else None


def read_csv_record(
    path,
    *,
    units: str | None = None,
    dt: float | None = None,
    event: str = "",
    station: str = "",
    component: str = "",
) -> ComponentRecord:
    """Read a plain CSV / whitespace text accelerogram.

    Two layouts: two columns `time, acceleration` (dt from the time column, which must be uniform), or one
    column of accelerations with `dt` (s) given. Separators: comma, semicolon, tab or spaces. Lines starting
    with `#` and header lines before the first numeric row are skipped.

    `units`: `"g"`, `"m/s2"`, `"gal"`, `"cm/s2"` (see `unit_factor`), else taken from the header, which may
    name them in brackets (`time (s), acc (g)`), after an underscore (`time_s,acc_g`, `acc_m/s2`,
    `a_cm/s2`) or as a column of their own (`t s acc gal`) (`header_units`). When neither says, or the
    header names two different acceleration units, `VbiInputError`: a record in g read as m/s^2 is off
    by 9.81 without a sign of it. `units` given wins over the header.
    """
    text, src = _read_text(path)
    lines = text.splitlines()
    header: list[str] = []
    rows: list[list[str]] = []
    row_lines: list[int] = []
    for i, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            if s.startswith("#") and not rows:
                header.append(s)
            continue
        parts = [p for p in _SPLIT.split(s) if p]
        if not rows:
            try:
                [float(p) for p in parts]
            except ValueError:
                header.append(s)
                continue
        rows.append(parts)
        row_lines.append(i)
    if not rows:
        raise VbiInputError("no numeric rows; expected 'time, acceleration' or one column of values", source=src)
    ncol = len(rows[0])
    if ncol not in (1, 2):
        raise VbiInputError(
            f"{ncol} columns on line {row_lines[0]}; expected 2 (time, acceleration) or 1 (acceleration, with dt)",
            source=src,
        )
    for r, ln in zip(rows, row_lines):
        if len(r) != ncol:
            raise VbiInputError(f"line {ln} has {len(r)} columns; expected {ncol} like the first data row", source=src)
    toks = [t for r in rows for t in r]
    where = [ln for r, ln in zip(rows, row_lines) for _ in r]
    vals = _parse_floats(toks, where, src, "a number").reshape(-1, ncol)

    if units is None:
        found = header_units(header, source=src)
        if found is None:
            raise VbiInputError(
                "the header does not name the acceleration units; pass units ('g', 'm/s2', 'gal', 'cm/s2'; "
                "`vbi-jax record --units`) or name them in the header, e.g. 'time_s,acc_g' or 'time (s), acc (g)'",
                source=src,
                field="units",
            )
        units_used = units_label = found
    else:
        units_used = units_label = units
    factor = unit_factor(units_used, source=src, field="units")

    if ncol == 2:
        t = vals[:, 0]
        acc = vals[:, 1]
        if t.size < 2:
            raise VbiInputError("only one sample; expected a time series", source=src, field="data")
        steps = np.diff(t)
        step = float(np.median(steps))
        if not step > 0:
            raise VbiInputError(f"time step {step!r} s from the time column; expected > 0", source=src, field="dt")
        if np.max(np.abs(steps - step)) > 1e-6 * step + 1e-9:
            raise VbiInputError(
                "the time column is not uniformly spaced; expected a constant dt (resample first)",
                source=src,
                field="time",
            )
        if dt is not None and abs(float(dt) - step) > 1e-6 * step:
            raise VbiInputError(f"dt = {dt!r} s given but the time column has dt = {step!r} s", source=src, field="dt")
        dt_val = step
    else:
        if dt is None:
            raise VbiInputError(
                "one column of values and no dt; pass dt (s) or add a time column", source=src, field="dt"
            )
        try:
            dt_val = float(dt)
        except (TypeError, ValueError):
            raise VbiInputError(f"dt = {dt!r}; expected a number of seconds", source=src, field="dt") from None
        if not (math.isfinite(dt_val) and dt_val > 0):
            raise VbiInputError(f"dt = {dt!r}; expected a time step > 0 s", source=src, field="dt")
        acc = vals[:, 0]
        if acc.size < 2:
            raise VbiInputError("only one sample; expected a time series", source=src, field="data")
    return ComponentRecord(
        acc=acc * factor,
        dt=dt_val,
        format="CSV",
        event=event,
        station=station,
        component=component,
        units=units_label,
        source=src,
    )


# ----------------------------------------------------------------------------------------------- dispatch


def read_record_file(path, **kw) -> ComponentRecord:
    """Read one accelerogram component, the format detected from the file's content.

    PEER NGA AT2 (title line with `PEER` or an NPTS/DT line), K-NET ASCII (`Origin Time` ... `Scale Factor`
    header), otherwise CSV / column text.

    Arguments:
        path: the accelerogram file.
        **kw: `units`, `dt` (s), `event`, `station`, `component`, passed to `read_csv_record`; they apply to
            CSV files only: AT2 and K-NET files carry their own units and dt, and such keywords are ignored
            for them.

    Returns:
        The `ComponentRecord` (acceleration in m/s^2). Raises `VbiInputError` naming the file if it is missing,
        not a file, empty, or cannot be read in its format.
    """
    text, src = _read_text(path)
    fmt = detect_format(text)
    if fmt == "PEER-AT2":
        return read_at2(path)
    if fmt == "K-NET":
        return read_knet(path)
    return read_csv_record(path, **kw)

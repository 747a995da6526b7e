"""What a folder of recorded accelerograms holds (`vbi-jax records DIR`): per record (one sub-folder per
station, as a campaign's `[ground] records` folder), its components, NPTS, dt and PGA, and whether it makes
a three-component run, and why not.

The files are found and grouped exactly as `GroundMotion.from_folder` (and so a campaign) takes them
(`folder_record_files`, `split_components`); each file is read on its own, so that one bad file is
reported with the reader's message instead of stopping the listing."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .._errors import VbiInputError
from .._constants import GRAVITY
from ._readers import read_record_file
from ._record import folder_record_files, split_components


def _values(xs) -> str:
    return "/".join(xs)


def survey_record_folder(folder) -> dict:
    """One record folder: `record` (the folder's name), `event`, `date`, `station` (from the first readable
    component's header), `components` (in the order a run takes them, H1 = X, H2 = Y, V = Z: dicts with
    `component`, `file`, `header_component`, `format`, `npts`, `dt_s`, `pga_g`), `unreadable` (dicts with
    `file` and `error`, the reader's message), `ignored` (files that are neither PEER AT2 or K-NET by content
    nor CSV files named as components), `usable` (True when it makes a three-component run: every record
    file readable, two horizontals and one vertical), `reasons` (why not) and `notes` (what a run does about
    it: resampling, zero-padding, a zero vertical)."""
    folder = Path(folder)
    files, ignored = folder_record_files(folder)
    recs, unreadable = [], []
    for f in files:
        try:
            recs.append(read_record_file(f))
        except VbiInputError as exc:
            msg = str(exc)
            if exc.source and msg.startswith(f"{exc.source}: "):  # the file is named beside it: no full path
                msg = msg[len(exc.source) + 2 :]
            unreadable.append({"file": f.name, "error": msg})
    horiz, vert = split_components(recs)
    labelled = [(f"H{i + 1}", r) for i, r in enumerate(horiz)] + [
        ("V" if len(vert) == 1 else f"V{i + 1}", r) for i, r in enumerate(vert)
    ]
    comps = [
        {
            "component": lab,
            "file": Path(r.source).name,
            "header_component": r.component,
            "format": r.format,
            "npts": r.npts,
            "dt_s": r.dt,
            "pga_g": r.pga / GRAVITY,
        }
        for lab, r in labelled
    ]
    reasons, notes = [], []
    for u in unreadable:
        reasons.append(f"unreadable file {u['file']}: {u['error']}")
    if not files:
        reasons.append("no PEER AT2 or K-NET file")
    elif unreadable:  # its component is unknown: counting the others would mislead
        pass
    elif len(horiz) == 0:
        reasons.append("no horizontal component")
    elif len(horiz) == 1:
        reasons.append("one horizontal component only")
    elif len(horiz) > 2:
        reasons.append(f"{len(horiz)} horizontal components; expected 2")
    if not files or unreadable:
        pass
    elif len(vert) > 1:
        reasons.append(f"{len(vert)} vertical components; expected 1")
    elif not vert:
        reasons.append("no vertical component")
        if len(horiz) == 2:  # GroundMotion.from_folder takes it with Z = 0
            notes.append("a campaign runs it with a zero vertical")
    dts = [c["dt_s"] for c in comps]
    same_dt = not dts or max(dts) - min(dts) <= 1e-9 * min(dts)
    if not same_dt:
        # as GroundMotion.from_components: the coarser components are resampled linearly to the finest dt
        notes.append(f"dt differs between components ({_values(f'{d:g}' for d in dts)} s): resampled to {min(dts):g} s")
    npts = [c["npts"] for c in comps]
    if len(set(npts)) > 1 and same_dt:
        notes.append(f"NPTS differ ({_values(str(n) for n in npts)}): zero-padded at the end to {max(npts)}")
    if ignored:
        notes.append(f"ignored (not PEER AT2, K-NET or a component-named CSV file): {', '.join(ignored)}")
    first = recs[0] if recs else None
    return {
        "record": folder.name,
        "folder": str(folder),
        "event": first.event if first else "",
        "date": first.date if first else "",
        "station": first.station if first else "",
        "components": comps,
        "unreadable": unreadable,
        "ignored": ignored,
        "usable": not reasons,
        "reasons": reasons,
        "notes": notes,
    }


def survey_records(directory) -> list[dict]:
    """Survey a records folder as a campaign reads it: what each record holds and whether a run can use it.

    Arguments:
        directory: the records folder: one sub-folder per record (sorted by name; hidden ones skipped), or a
            folder without sub-folders that holds record files itself, surveyed as one record.

    Returns:
        A list with the `survey_record_folder` dict of each record (`record`, `event`, `date`, `station`,
        `components`, `unreadable`, `ignored`, `usable`, `reasons`, `notes`). Raises `VbiInputError` when
        `directory` is not a folder or holds neither sub-folders nor PEER AT2 or K-NET files."""
    d = Path(directory)
    if not d.is_dir():
        raise VbiInputError("records folder not found; expected a folder with one sub-folder per record", source=str(d))
    subs = sorted(p for p in d.iterdir() if p.is_dir() and not p.name.startswith("."))
    if subs:
        return [survey_record_folder(p) for p in subs]
    files, _ = folder_record_files(d)
    if files:
        return [survey_record_folder(d)]
    raise VbiInputError(
        "no record sub-folders and no PEER AT2 or K-NET files; expected a folder with one "
        "sub-folder per record (its component files inside)",
        source=str(d),
    )


def survey_table(records: list[dict]):
    """The survey as a pandas DataFrame, one row per record: record, event / station, components, NPTS,
    dt [s], PGA [g] (per component, "/"-separated in component order), usable, why not / notes."""
    rows = []
    for r in records:
        cs = r["components"]
        dts = sorted({c["dt_s"] for c in cs})
        rows.append(
            {
                "record": r["record"],
                "event / station": ", ".join(x for x in (r["event"], r["station"]) if x) or "-",
                "components": " ".join(c["component"] for c in cs) or "-",
                "NPTS": _values(str(c["npts"]) for c in cs) or "-",
                "dt [s]": _values(f"{d:g}" for d in ([c["dt_s"] for c in cs] if len(dts) > 1 else dts)) or "-",
                "PGA [g]": _values(f"{c['pga_g']:.4f}" for c in cs) or "-",
                "usable": "yes" if r["usable"] else "no",
                "why not / notes": "; ".join(r["reasons"] + r["notes"]),
            }
        )
    return pd.DataFrame(
        rows,
        columns=["record", "event / station", "components", "NPTS", "dt [s]", "PGA [g]", "usable", "why not / notes"],
    )


def format_survey(records: list[dict]) -> str:
    """`survey_table` as text: left-aligned columns two spaces apart, one line per record."""
    table = survey_table(records)
    cols = list(table.columns)
    cells = [cols] + table.astype(str).values.tolist()
    widths = [max(len(row[j]) for row in cells) for j in range(len(cols))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in cells)


__all__ = ["format_survey", "survey_record_folder", "survey_records", "survey_table"]

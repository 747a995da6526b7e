"""`vbi-jax records [DIR] [--json]`: the record suite of a folder, and which records make a three-component run."""

from __future__ import annotations

from .._errors import VbiInputError
from .._json import dumps


def add_parser(sub):
    p = sub.add_parser(
        "records",
        help="list the record suite of a folder: components, NPTS, dt, PGA, and whether each makes a "
        "three-component run",
        description="List the records of DIR (one sub-folder per record, as a campaign's [ground] records "
        "folder; default: the shared records folder the studies use, $VBI_RECORDS or ../shared/records) as "
        "a campaign reads them: per record its event and station, its components in the order a run takes "
        "them (H1 = X, H2 = Y, V = Z), NPTS, dt (s) and PGA (g) of each, and whether it makes a "
        "three-component run and why not (an unreadable file with the reader's message, one horizontal "
        "component only, no vertical component, ...). Notes say what a run does about the rest: components "
        "of different dt resampled to the finest, of different NPTS zero-padded, a missing vertical zero. "
        "PEER AT2 and K-NET files are recognised by content, CSV files when named as components (X_H1.csv, "
        "X_H2.csv, X_V.csv; units from the header); other files are ignored, as a campaign ignores them.",
    )
    p.add_argument(
        "dir",
        nargs="?",
        default=None,
        metavar="DIR",
        help="records folder (default: $VBI_RECORDS, else ../shared/records)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print {folder, n_records, n_usable, records: [{record, folder, event, date, station, "
        "components: [{component, file, header_component, format, npts, dt_s, pga_g}], unreadable: "
        "[{file, error}], ignored, usable, reasons, notes}]}",
    )
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the subpackage loads here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..ground import format_survey, survey_records

    folder = args.dir
    if folder is None:
        from ..studies import find_records_dir  # only without DIR: the studies import every subpackage

        folder = find_records_dir()
        if folder is None:
            raise VbiInputError(
                "no records folder found ($VBI_RECORDS unset, no ../shared/records); give DIR", field="DIR"
            )
    records = survey_records(folder)
    n_usable = sum(r["usable"] for r in records)
    if args.json:
        print(dumps({"folder": str(folder), "n_records": len(records), "n_usable": n_usable, "records": records}))
        return 0
    print(f"{folder}: {len(records)} records, {n_usable} usable for a three-component run")
    print(format_survey(records))
    return 0

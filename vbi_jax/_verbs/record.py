"""`vbi-jax record FILE... [--json]`: read accelerogram files and print what they hold."""

from __future__ import annotations

import json


def add_parser(sub):
    p = sub.add_parser(
        "record",
        help="read accelerogram files (PEER AT2, K-NET, CSV) and print format, NPTS, dt and PGA",
        description=(
            "Read one or more accelerogram files, the format detected from the content (PEER NGA AT2, "
            "K-NET ASCII, CSV / column text), and print per file: format, event, station, component, "
            "NPTS, dt (s), the units the values were read in and PGA (g). A bad file stops with an error naming it "
            "(exit status 2)."
        ),
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="accelerogram file(s)")
    p.add_argument("--json", action="store_true", help="print a JSON list of objects instead of a table")
    p.add_argument(
        "--units",
        default=None,
        help="units of CSV files: g, m/s2, gal, cm/s2 (default: the header's, e.g. "
        "'time_s,acc_g' or 'acc (g)'; a CSV file whose header names none is an error)",
    )
    p.add_argument("--dt", type=float, default=None, help="time step (s) of one-column CSV files")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the subpackage loads here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from .._constants import GRAVITY as G
    from ..ground import read_record_file

    kw = {}
    if args.units is not None:
        kw["units"] = args.units
    if args.dt is not None:
        kw["dt"] = args.dt
    rows = []
    for f in args.files:
        r = read_record_file(f, **kw)
        rows.append(
            {
                "file": str(f),
                "format": r.format,
                "event": r.event,
                "station": r.station,
                "component": r.component,
                "npts": r.npts,
                "dt_s": r.dt,
                "units": r.units,
                "pga_g": r.pga / G,
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for row in rows:
        print(row["file"])
        print(
            f"  format {row['format']}  event {row['event'] or '-'}  station {row['station'] or '-'}  "
            f"component {row['component'] or '-'}"
        )
        print(f"  NPTS {row['npts']}  dt {row['dt_s']:g} s  read in {row['units']}  PGA {row['pga_g']:.5f} g")
    return 0

"""`vbi-jax study NAME`: run one of the paper's analyses, write its figures and tables, print a summary."""

from __future__ import annotations

import dataclasses
import inspect
import sys

from .._json import dumps
from ._contact_option import add_contact_option


#: the studies' names, here so that `--help` need not import the package (tested equal to `studies.STUDIES`)
STUDY_NAMES = (
    "modes",
    "bridge-seismic",
    "embankment",
    "no-earthquake",
    "coupled-seismic",
    "paths",
    "timing",
    "record-suite",
    "arrival-positions",
    "sensitivity",
)


def add_parser(sub):
    p = sub.add_parser(
        "study",
        help="run one of the paper's analyses (figures + tables)",
        description="Run a study, write its PNG figures and CSV/JSON tables to --out, print a summary. "
        "Studies: " + ", ".join(STUDY_NAMES) + ".",
    )
    p.add_argument("name", choices=sorted(STUDY_NAMES), help="which study")
    p.add_argument("--out", default=None, help="output folder (default: vbi_out/NAME)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument(
        "--stiffness",
        choices=("uncracked", "effective"),
        default=None,
        help="bridge stiffness case, for the studies that take one (default: the study's own)",
    )
    p.add_argument(
        "--records",
        default=None,
        help="folder of recorded accelerograms (default: $VBI_RECORDS or ../shared/records; "
        "the synthetic generator when none is found)",
    )
    p.add_argument(
        "--bridge",
        metavar="FILE.toml",
        default=None,
        help="the bridge, for bridge-seismic, no-earthquake and coupled-seismic: a BridgeSpec TOML or an imported "
        "FE model's TOML (default: the reference bridge)",
    )
    p.add_argument(
        "--vehicle",
        metavar="FILE.toml",
        default=None,
        help="the vehicle, for embankment, no-earthquake and coupled-seismic: a TOML of VehicleParameters' fields "
        "with an optional [contact] table (the contact model, its profiles and geometry; docs/configuration.md) "
        "(default: the CRH380A-type set)",
    )
    add_contact_option(
        p,
        applies_to="embankment, no-earthquake, coupled-seismic, timing, record-suite and arrival-positions (paths "
        "and sensitivity run the knife-edge model only)",
    )
    p.add_argument("--no-plot", action="store_true", help="write tables only")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the subpackages load here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..scenario import case_from_files, read_vehicle_file
    from ..studies import STUDIES

    fn = STUDIES[args.name]
    kw = {"out": args.out or f"vbi_out/{args.name}"}
    params = inspect.signature(fn).parameters
    train_case = "case" in params and "n_vehicles" in params  # a user's bridge and vehicle under a train
    if "records" in params:
        kw["records"] = args.records
    if "plot" in params:
        kw["plot"] = not args.no_plot
    if args.contact is not None and "contact" not in params and not train_case:
        print(f"vbi-jax study {args.name}: --contact does not apply to this study", file=sys.stderr)
        return 2
    if (args.bridge is not None or args.vehicle is not None) and "case" not in params and "vehicle" not in params:
        print(f"vbi-jax study {args.name}: --bridge and --vehicle do not apply to this study", file=sys.stderr)
        return 2
    if args.bridge is not None and "case" not in params:
        print(f"vbi-jax study {args.name}: --bridge does not apply to this study (no bridge)", file=sys.stderr)
        return 2
    if args.vehicle is not None and not (train_case or "vehicle" in params):
        print(f"vbi-jax study {args.name}: --vehicle does not apply to this study (no train)", file=sys.stderr)
        return 2
    if "case" in params and (args.bridge is not None or args.vehicle is not None or args.contact is not None):
        case = case_from_files(args.bridge, args.vehicle, contact=args.contact)  # checked before any compute
        if args.stiffness is not None:  # over the bridge file's
            case = dataclasses.replace(
                case, bridge=case.bridge.with_mesh(stiffness=args.stiffness, source=args.bridge, prefix="--")
            )
        kw["case"] = case
    else:
        if args.stiffness is not None:
            if "stiffness" not in params:
                print(f"vbi-jax study {args.name}: --stiffness does not apply to this study", file=sys.stderr)
                return 2
            kw["stiffness"] = args.stiffness
        if args.vehicle is not None:  # the embankment's one vehicle: its fields and its [contact]
            vehicle, contact = read_vehicle_file(args.vehicle)  # checked before any compute
            kw["vehicle"] = vehicle
            kw["contact"] = contact.with_model(args.contact, field="--contact")
        elif args.contact is not None:
            kw["contact"] = args.contact
    summary = fn(**kw)
    if args.json:
        print(dumps(summary))
    else:
        for k, v in summary.items():
            print(f"{k}: {v}")
    return 0

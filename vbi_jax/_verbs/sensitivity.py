"""`vbi-jax sensitivity CONFIG.toml`: gradients of the smooth peak measures of one scenario."""

from __future__ import annotations

import dataclasses

from .._errors import VbiInputError
from .._json import dumps
from ._contact_option import add_contact_option


def add_parser(sub):
    p = sub.add_parser(
        "sensitivity",
        help="gradients of the smooth (KS) derailment, offload, car-body and deck measures of one scenario",
        description="Differentiate the Kreisselmeier-Steinhauser aggregates of the derailment factor, offload "
        "factor, car-body accelerations and deck midpoint displacements of the scenario in CONFIG.toml with "
        "respect to its parameters (speed, bridge damping, suspension damping, any scalar of the model), by "
        "forward or reverse mode through the coupled run at a fixed number of steps. --check-fd adds central "
        "finite differences on the same function beside each gradient. --example prints a small configuration.",
    )
    p.add_argument("config", nargs="?", help="sensitivity configuration (TOML)")
    p.add_argument("--check-fd", action="store_true", help="also central finite differences (2 runs per parameter)")
    p.add_argument(
        "--json", action="store_true", help="print a list of {measure, parameter, value, gradient, finite_difference}"
    )
    p.add_argument(
        "--allow-unsafe",
        action="store_true",
        help="run a speed at which the train's steady curving on the curve already exceeds the derailment "
        "(0.8) or offload (0.6) limit or lifts a wheel (otherwise refused before compute with the figures)",
    )
    p.add_argument(
        "--bridge",
        metavar="FILE.toml",
        default=None,
        help="the bridge (a BridgeSpec TOML or an imported FE model's TOML), over the configuration's [model] bridge",
    )
    p.add_argument(
        "--vehicle",
        metavar="FILE.toml",
        default=None,
        help="the vehicle (a TOML of VehicleParameters' fields with an optional [contact] table), over the "
        "configuration's [model] vehicle",
    )
    add_contact_option(p, applies_to="the scenario's train, over the configuration's [model] contact")
    p.add_argument("--example", action="store_true", help="print a small, documented example configuration")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the subpackage loads here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..sensitivity import EXAMPLE_SENSITIVITY_CONFIG, load_sensitivity_config, run_sensitivity

    if args.example:
        print(EXAMPLE_SENSITIVITY_CONFIG, end="")
        return 0
    if not args.config:
        raise VbiInputError("expected CONFIG.toml (or --example)", field="config")
    cfg = load_sensitivity_config(args.config)
    if args.bridge is not None or args.vehicle is not None:
        cfg = cfg.with_case_files(bridge=args.bridge, vehicle=args.vehicle)  # checked before any compute
    if args.contact is not None:  # over [model] contact and the vehicle file's
        cfg = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, contact=args.contact))
    df = run_sensitivity(cfg, check_fd=args.check_fd, allow_unsafe=args.allow_unsafe)
    if args.json:
        keep = ["measure", "parameter", "value", "gradient", "finite_difference"]
        rows = [
            {k: (None if isinstance(v, float) and v != v else v) for k, v in r.items()}
            for r in df[keep].to_dict(orient="records")
        ]
        print(dumps(rows))
    else:
        cols = ["measure", "parameter", "parameter_value", "value", "peak", "bound", "gradient"]
        if args.check_fd:
            cols += ["finite_difference", "relative_error"]
        print(df[cols].to_string(index=False, float_format=lambda x: f"{x:.6g}"))
        a = df.attrs
        print(
            f"mode {a['mode']}, {a['n_steps']} steps of {a['dt'] * 1e3:.3f} ms, rho {a['rho']:g}; gradient "
            f"{a['gradient_s']:.1f} s"
            + (f", finite differences {a['fd_s']:.1f} s" if args.check_fd else "")
            + f"; status {int(df['status'].iloc[0])}"
        )
    return 0

"""`vbi-jax modal`: natural periods, frequencies and mode descriptions of a bridge."""

from __future__ import annotations

import json

from .._errors import VbiInputError


def add_parser(sub):
    p = sub.add_parser(
        "modal",
        help="natural periods and modes of the bridge",
        description="Assemble the bridge's 3D frame model and print its natural periods (s), frequencies (Hz) "
        "and, per mode, the dominant direction of the deck motion and the effective modal mass "
        "in X (along the chord), Y (horizontal) and Z (vertical). Default: the reference bridge.",
    )
    p.add_argument(
        "--stiffness",
        choices=("uncracked", "effective"),
        default=None,
        help="stiffness case (default: the bridge file's, 'effective' for the reference bridge)",
    )
    p.add_argument("--modes", type=int, default=10, metavar="N", help="number of modes (default 10)")
    p.add_argument(
        "--bridge",
        metavar="FILE.toml",
        default=None,
        help="bridge description (TOML, layout of vbi_jax/data/reference_bridge.toml, or an imported FE model: "
        "an [import] table of stiffness, mass and dof_map files, with radius and [track])",
    )
    p.add_argument("--json", action="store_true", help="print a JSON object instead of a table")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the subpackage loads here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..bridge import describe_mode, mode_table
    from ..scenario import BridgeCase, load_bridge

    bridge = load_bridge(args.bridge) if args.bridge else BridgeCase()
    if args.stiffness is not None:
        bridge = bridge.with_mesh(stiffness=args.stiffness, source=args.bridge, prefix="--")
    if args.modes < 1:
        raise VbiInputError(f"expected N >= 1, got {args.modes}", field="--modes")
    stiffness = "imported" if bridge.imported is not None else bridge.spec.stiffness
    modal = bridge.modal(n_modes=args.modes)
    table = mode_table(modal)
    descriptions = [describe_mode(modal, i) for i in range(modal.n_modes)]
    if args.json:
        out = {
            "stiffness": stiffness,
            "periods_s": [float(x) for x in table["period_s"]],
            "frequencies_hz": [float(x) for x in table["frequency_hz"]],
            "directions": list(table["direction"]),
            "descriptions": descriptions,
            "effective_mass_fraction": {ax: [float(x) for x in table[f"frac_{ax}"]] for ax in "XYZ"},
            "cumulative_mass_fraction": {ax: [float(x) for x in table[f"cum_{ax}"]] for ax in "XYZ"},
            "damping_ratio": [float(x) for x in table["zeta"]],
        }
        print(json.dumps(out, indent=2))
        return 0
    print(f"bridge: {args.bridge or 'reference'}; stiffness: {stiffness}; {modal.n_modes} modes")
    print(f"{'mode':>4} {'T (s)':>8} {'f (Hz)':>8}  description")
    for i, row in table.iterrows():
        print(f"{int(row['mode']):4d} {row['period_s']:8.4f} {row['frequency_hz']:8.3f}  {descriptions[i]}")
    return 0

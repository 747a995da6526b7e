"""`vbi-jax modal`."""


def add_parser(sub):
    p = sub.add_parser("modal", help="(not yet available)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    print("vbi-jax modal: not yet available")
    return 1

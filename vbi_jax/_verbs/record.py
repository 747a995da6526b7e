"""`vbi-jax record`."""


def add_parser(sub):
    p = sub.add_parser("record", help="(not yet available)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    print("vbi-jax record: not yet available")
    return 1

"""`vbi-jax study`."""


def add_parser(sub):
    p = sub.add_parser("study", help="(not yet available)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    print("vbi-jax study: not yet available")
    return 1

"""``afmconfocal info`` (placeholder)."""


def register(sub):
    p = sub.add_parser("info", help="describe an instrument file")
    p.set_defaults(func=lambda a: 2)

"""``deadzone-es plot``: not written yet."""


def add_arguments(parser) -> None:
    pass


def main(args) -> int:
    raise SystemExit("deadzone-es plot: not implemented yet")

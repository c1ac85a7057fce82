"""``deadzone-es bench``: not written yet."""


def add_arguments(parser) -> None:
    pass


def main(args) -> int:
    raise SystemExit("deadzone-es bench: not implemented yet")

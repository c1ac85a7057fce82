"""``deadzone-es replay``: not written yet."""


def add_arguments(parser) -> None:
    pass


def main(args) -> int:
    raise SystemExit("deadzone-es replay: not implemented yet")

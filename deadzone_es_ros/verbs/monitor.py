"""``deadzone-es monitor``: not written yet."""


def add_arguments(parser) -> None:
    pass


def main(args) -> int:
    raise SystemExit("deadzone-es monitor: not implemented yet")

"""``deadzone-es summarize``: not written yet."""


def add_arguments(parser) -> None:
    pass


def main(args) -> int:
    raise SystemExit("deadzone-es summarize: not implemented yet")

"""Command line: bearing_sim."""


def main(argv=None) -> int:
    return 0

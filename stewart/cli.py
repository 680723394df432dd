"""Command line (placeholder until the scenario/report work lands)."""

from __future__ import annotations


def main(argv=None) -> int:
    print("stewart: command line not built yet")
    return 2

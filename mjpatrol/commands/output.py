"""What the commands share about output: ``--json [PATH]`` (stdout without PATH)."""

from __future__ import annotations

import argparse
import json
import sys


def add_json_argument(parser: argparse.ArgumentParser, what: str, schema: str) -> None:
    """``--json`` alone prints JSON instead of text; ``--json PATH`` writes it beside it."""
    parser.add_argument("--json", nargs="?", const="-", metavar="PATH",
                        help=f"write {what} as JSON ({schema}) to PATH, or to stdout "
                        "(instead of the text summary) when PATH is left out")


def emit_json(obj: object, dest: str, indent: int | None = None) -> None:
    """Write ``obj`` as one JSON document to ``dest`` ("-": stdout)."""
    text = json.dumps(obj, indent=indent)
    if dest == "-":
        sys.stdout.write(text + "\n")
    else:
        with open(dest, "w") as fh:
            fh.write(text + "\n")

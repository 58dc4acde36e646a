"""``python -m giwt.report readme``: write the README's results excerpt from its summary.

``--check`` changes nothing and exits 1 when the README's excerpt is out of date. The
paper's Table I comes from the composed config (``report.paper_table1``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from giwt.report.readme import ExcerptError, config_gains, render_readme, update_readme


def main(argv: list[str] | None = None) -> int:
    """Parse the command line, then write (or check) the excerpt."""
    parser = argparse.ArgumentParser(prog="python -m giwt.report", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    readme = commands.add_parser("readme", help="the README's results excerpt")
    readme.add_argument("--readme", default="README.md", help="the README to rewrite")
    readme.add_argument("--check", action="store_true", help="only say whether it is current")
    args = parser.parse_args(argv)
    path = Path(args.readme)
    if not path.is_file():
        parser.error(f"--readme {path}: no such file")
    gains = config_gains()
    try:
        if args.check:
            text = path.read_text()
            current = render_readme(text, path, path.parent, gains) == text
            print(f"{path}: results excerpt {'is current' if current else 'is out of date'}")
            return 0 if current else 1
        changed = update_readme(path, path.parent, gains)
    except ExcerptError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{path}: results excerpt {'rewritten' if changed else 'already current'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

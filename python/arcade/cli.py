"""`arcade`: the Python package's command line, `arcade export ...`, `arcade train ...` (the same
as the `arcade-export` and `arcade-train` console scripts) and `arcade review ...`."""

from __future__ import annotations

import sys
from collections.abc import Sequence

USAGE = """usage: arcade <command> [args]

commands:
  export   export a dataset as robomimic HDF5 or a LeRobot v3.0 dataset (arcade export --help)
  train    train the BC policy (GaussianMLP) on a dataset (arcade train --help)
  review   review candidates in the browser, or by rules with --auto (arcade review --help)

Generation, scale and the other pipeline steps are `arcade-cli` (the Rust binary) or
arcade.generate / arcade.scale from Python."""


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(USAGE)
        return 0 if args else 2
    command, rest = args[0], args[1:]
    if command == "export":
        from arcade.export import main as export_main

        return export_main(rest)
    if command == "review":
        from arcade.review import main as review_main

        return review_main(rest)
    if command == "train":
        from arcade.train import main as train_main

        return train_main(rest)
    print(f"arcade: unknown command '{command}'\n\n{USAGE}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())

"""What ``make run`` does: show the default world, infer what the arm can do, plan a goal.

Until the teleoperation program lands this is the product's demonstration; it uses only the
public CLI so that it shows exactly what a user would type.
"""

from __future__ import annotations

import sys

from care_kb.cli.main import main as cli

STEPS = (
    ["scenes"],
    ["objects", "list"],
    ["infer"],
    ["plan", "--goal", "(and (filled bowl water) (on bottle desk))"],
)


def main() -> int:
    for argv in STEPS:
        print(f"\n$ care-kb {' '.join(repr(a) if ' ' in a else a for a in argv)}", flush=True)
        code = cli(argv)
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Prints one of the README Quickstart commands: `install` (the main job) or `test`.

The README's Quickstart holds one code block, marked `<!-- quickstart -->` on the line
before it, with exactly two commands: the main job first, the tests second. CI and the tests
run exactly what a user copies.
"""

import re
import sys

ORDER = ("install", "test")


def quickstart_command(name: str, readme: str) -> str:
    match = re.search(
        r"<!-- quickstart -->\s*```(?:bash|sh|shell)?\n(.*?)\n```", readme, flags=re.S
    )
    if match is None:
        raise SystemExit("README has no <!-- quickstart --> code block")
    commands = [line.strip() for line in match.group(1).splitlines() if line.strip()]
    if len(commands) != len(ORDER):
        raise SystemExit(
            f"the Quickstart block must hold {len(ORDER)} commands, it holds {len(commands)}"
        )
    return commands[ORDER.index(name)]


if __name__ == "__main__":
    name, path = sys.argv[1], sys.argv[2]
    with open(path) as f:
        print(quickstart_command(name, f.read()))

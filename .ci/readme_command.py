"""Prints one of the README Quickstart commands: `install` (the main job) or `test`.

The README marks them with `<!-- quickstart:NAME -->` on the line before their code block,
so that CI and tests run exactly what a user copies.
"""

import re
import sys


def quickstart_command(name: str, readme: str) -> str:
    pattern = rf"<!-- quickstart:{name} -->\s*```(?:bash|sh|shell)?\n(.*?)\n```"
    match = re.search(pattern, readme, flags=re.S)
    if match is None:
        raise SystemExit(f"README has no quickstart:{name} block")
    return match.group(1).strip()


if __name__ == "__main__":
    name, path = sys.argv[1], sys.argv[2]
    with open(path) as f:
        print(quickstart_command(name, f.read()))

"""What an install weighs: the size on disk of every distribution in this environment, largest first,
with the share of the total, and which of iiwa-wipe's direct dependencies pulls each in (docs/measured.md
quotes its output).

    .venv/bin/python bench/install_size.py [--top 25]
"""

from __future__ import annotations

import argparse
import re
from importlib import metadata
from pathlib import Path


def _name(requirement: str) -> str:
    return re.split(r"[\s\[<>=!~;(]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def sizes() -> dict[str, int]:
    """Bytes on disk of each installed distribution's files (its RECORD)."""
    out = {}
    for dist in metadata.distributions():
        total = 0
        for f in dist.files or []:
            path = Path(dist.locate_file(f))
            if path.is_file():
                total += path.stat().st_size
        out[_name(dist.metadata["Name"])] = total
    return out


def pulled_by() -> dict[str, set[str]]:
    """Each distribution and the direct dependencies of iiwa-wipe that need it (transitively)."""
    direct = [_name(r) for r in metadata.requires("iiwa-wipe") or [] if "extra ==" not in r]
    owners: dict[str, set[str]] = {}
    for root in direct:
        todo, seen = [root], set()
        while todo:
            name = todo.pop()
            if name in seen:
                continue
            seen.add(name)
            owners.setdefault(name, set()).add(root)
            try:
                requires = metadata.requires(name) or []
            except metadata.PackageNotFoundError:
                continue
            todo += [_name(r) for r in requires if "extra ==" not in r]
    return owners


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=25)
    args = parser.parse_args()
    size, owners = sizes(), pulled_by()
    runtime = {k: v for k, v in size.items() if k in owners}
    total, everything = sum(runtime.values()), sum(size.values())
    print(
        f"runtime: {total / 1e6:.0f} MB in {len(runtime)} distributions; the whole environment (dev tools, Ray): "
        f"{everything / 1e6:.0f} MB in {len(size)}"
    )
    print("| distribution | MB | share of the runtime | pulled in by |")
    print("|---|---|---|---|")
    for name, n in sorted(runtime.items(), key=lambda kv: -kv[1])[: args.top]:
        others = ", ".join(sorted(owners[name] - {name}))
        by = ("a direct dependency" + (f"; also {others}" if others else "")) if name in owners[name] else others
        print(f"| {name} | {n / 1e6:.1f} | {100 * n / total:.1f} % | {by} |")


if __name__ == "__main__":
    main()

"""The longest functions of the package (lines, def to last line), for a tree or a commit.

Issue 12 asked for a before/after of the longest functions of the refactor; this prints
the top N of the working tree, or of ``--commit REV`` (read with ``git show``, nothing
checked out). Run: python benchmarks/longest_functions.py [--commit REV] [--top 15]
"""

from __future__ import annotations

import argparse
import ast
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FOLDERS = ("generator", "datasets", "models", "cli")


def sources(commit: str | None):
    """(path, text) of every Python file of the package folders, now or at ``commit``."""
    if commit is None:
        for folder in FOLDERS:
            for p in sorted((REPO / folder).rglob("*.py")):
                yield str(p.relative_to(REPO)), p.read_text()
        return
    names = subprocess.run(["git", "ls-tree", "-r", "--name-only", commit, *FOLDERS], cwd=REPO,
                           capture_output=True, text=True, check=True).stdout.split()
    for n in names:
        if n.endswith(".py"):
            yield n, subprocess.run(["git", "show", f"{commit}:{n}"], cwd=REPO, capture_output=True,
                                    text=True, check=True).stdout


def lengths(commit: str | None) -> list[tuple[int, str]]:
    out = []
    for path, text in sources(commit):
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out.append((node.end_lineno - node.lineno + 1, f"{path}:{node.name}"))
    return sorted(out, reverse=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--commit")
    ap.add_argument("--top", type=int, default=15)
    a = ap.parse_args()
    rows = lengths(a.commit)
    print(f"{a.commit or 'working tree'}: {len(rows)} functions, {sum(n for n, _ in rows)} lines in them; "
          f"over 60 lines: {sum(n > 60 for n, _ in rows)}")
    for n, name in rows[:a.top]:
        print(f"{n:5d}  {name}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Lists the functions longer than N lines (default 80) outside tests, in every crate's src/
and the binary's, longest first: `python3 scripts/long-functions.py [N] [REPO]`.

A function runs from its `fn` line to the line of its closing brace at the same indent;
`#[cfg(test)]` modules and files named tests.rs are left out."""
import pathlib, re, sys

limit = int(sys.argv[1]) if len(sys.argv) > 1 else 80
repo = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else ".")
found = []
for src in sorted(repo.glob("*/src")) + [repo / "src"]:
    for f in sorted(src.rglob("*.rs")):
        if f.name == "tests.rs" or "tests" in f.relative_to(src).parts[:-1]:
            continue
        lines = f.read_text().split("\n")
        skip_from = next((k for k, l in enumerate(lines) if l.strip() == "#[cfg(test)]" and k + 1 < len(lines)
                          and re.match(r"\s*(pub(\(crate\))? )?mod \w+", lines[k + 1])), len(lines))
        for k, l in enumerate(lines[:skip_from]):
            m = re.match(r"^(\s*)(pub(\([^)]*\))? )?(const )?(async )?(unsafe )?fn (\w+)", l)
            if not m:
                continue
            indent = m.group(1)
            end = next((j for j in range(k + 1, skip_from) if lines[j] == indent + "}"), None)
            if end is not None and end - k + 1 > limit:
                found.append((end - k + 1, f"{f.relative_to(repo)}:{k + 1}", m.group(7)))
for n, at, name in sorted(found, reverse=True):
    print(f"{n:5}  {at}  {name}")
print(f"{len(found)} functions over {limit} lines")

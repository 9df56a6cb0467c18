#!/usr/bin/env python3
"""Lists import cycles between the top-level modules of each workspace crate.

A module's edges are the `crate::<module>` paths its files name (`use crate::x` and inline
`crate::x::y`), with submodule files folded into their top-level module. Prints each crate's
cycles, or that it has none; exits 1 if any crate has one.
Usage: python3 scripts/module-cycles.py [REPO]
"""
import pathlib, re, sys

repo = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
found = False
for src in sorted(repo.glob("*/src")) + [repo / "src"]:
    if not src.is_dir():
        continue
    edges = {}
    for f in src.rglob("*.rs"):
        rel = f.relative_to(src).parts
        top = rel[0][:-3] if len(rel) == 1 else rel[0]
        if top in ("lib", "main"):
            continue
        text = f.read_text()
        text = text.split("#[cfg(test)]")[0]  # tests may reach anywhere
        edges.setdefault(top, set()).update(m for m in re.findall(r"crate::(\w+)", text) if m != top)
    # Tarjan's strongly connected components.
    index, low, stack, on, sccs, counter = {}, {}, [], set(), [], [0]
    def visit(v):
        index[v] = low[v] = counter[0]; counter[0] += 1; stack.append(v); on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in edges:
                continue
            if w not in index:
                visit(w); low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop(); on.discard(w); comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted(comp))
    for v in sorted(edges):
        if v not in index:
            visit(v)
    crate = src.parent.name if src.parent != repo else "catoa (binary)"
    if sccs:
        found = True
        for c in sccs:
            print(f"{crate}: cycle among {', '.join(c)}")
    else:
        print(f"{crate}: no cycle ({len(edges)} modules)")
sys.exit(1 if found else 0)

#!/usr/bin/env python3
"""The crate's import graph between top-level modules, read from `use`
statements and `crate::` paths in src/ (comments aside): its cycles (strongly connected
components of more than one module) and every edge. Run from the crate
root: `python3 scripts/import-graph.py [--files]` (with --files, the graph
between files instead of top-level modules)."""
import os
import re
import sys

by_file = "--files" in sys.argv
root = "src"
edges = {}


def node_of(path):
    rel = os.path.relpath(path, root)[:-3]  # drop .rs
    parts = rel.split(os.sep)
    if parts[-1] == "mod":
        parts = parts[:-1]
    if not parts or parts == ["lib"] or parts == ["main"]:
        return "crate"
    return "::".join(parts) if by_file else parts[0]


def resolve(path_parts, files):
    # longest prefix of crate::a::b::c that names a file module
    for k in range(len(path_parts), 0, -1):
        cand = "::".join(path_parts[:k])
        if cand in files:
            return cand
    return path_parts[0]


files = set()
mods = set()
sources = {}
for d, _, fs in os.walk(root):
    for f in fs:
        if f.endswith(".rs"):
            p = os.path.join(d, f)
            n = node_of(p)
            files.add(n)
            if f == "mod.rs":
                mods.add(n)
            text = open(p, encoding="utf-8").read()
            # tests inside a file do not count, nor comments (a doc link
            # to a higher layer is navigation, not a dependency)
            text = text.split("#[cfg(test)]")[0]
            text = "\n".join(
                line for line in text.split("\n") if not line.lstrip().startswith("//")
            )
            sources.setdefault(n, []).append(text)

PATH = r"((?:crate|super|self)(?:::[a-z_][a-z0-9_]*)+)"
for n, texts in sources.items():
    here = [] if n == "crate" else n.split("::")
    is_mod = n in mods
    for text in texts:
        for m in re.finditer(PATH, text):
            parts = m.group(1).split("::")
            # `super` of a file module is its folder's module; of a mod.rs,
            # the folder's parent. `self` in a mod.rs is the folder.
            base = list(here) if is_mod else here[:-1]
            if parts[0] == "crate":
                full = parts[1:]
            elif parts[0] == "self":
                full = (here if is_mod else here) + parts[1:]
            else:
                k = 0
                cur = list(here) if not is_mod else list(here)
                while k < len(parts) and parts[k] == "super":
                    cur = cur[:-1]
                    k += 1
                full = cur + parts[k:]
            if not full:
                continue
            target = resolve(full, files) if by_file else full[0]
            if not by_file and target not in files:
                continue
            if target != n and (target in files):
                edges.setdefault(n, set()).add(target)

# Tarjan's strongly connected components
index, low, stack, on, comps = {}, {}, [], set(), []
counter = [0]


def strong(v):
    index[v] = low[v] = counter[0]
    counter[0] += 1
    stack.append(v)
    on.add(v)
    for w in sorted(edges.get(v, ())):
        if w not in index:
            strong(w)
            low[v] = min(low[v], low[w])
        elif w in on:
            low[v] = min(low[v], index[w])
    if low[v] == index[v]:
        comp = []
        while True:
            w = stack.pop()
            on.discard(w)
            comp.append(w)
            if w == v:
                break
        comps.append(sorted(comp))


sys.setrecursionlimit(10000)
for v in sorted(set(edges) | files):
    if v not in index:
        strong(v)
cycles = [c for c in comps if len(c) > 1]
print(f"{len(files)} nodes, {sum(len(t) for t in edges.values())} edges, "
      f"{len(cycles)} cycle(s)")
for c in cycles:
    inner = sum(1 for a in c for b in edges.get(a, ()) if b in c)
    print(f"cycle of {len(c)} ({inner} edges inside): {', '.join(c)}")
# The layers of docs/ARCHITECTURE.md, bottom first: an import from a lower
# layer to a higher one runs back up.
LAYERS = [
    ["input"],
    ["time", "rng", "stats", "poly", "metric"],
    ["kernel", "plant", "actuation", "network", "target", "sensing", "guidance"],
    ["estimate", "topology"],
    ["protocol"],
    ["experiment", "registry"],
    ["batch", "output"],
    ["app"],
    ["cli"],
    ["crate"],
]
if not by_file:
    layer = {m: i for i, ms in enumerate(LAYERS) for m in ms}
    up = [
        (a, b)
        for a in sorted(edges)
        for b in sorted(edges[a])
        if layer.get(a, len(LAYERS)) < layer.get(b, len(LAYERS))
    ]
    unplaced = sorted(files - set(layer))
    print(f"{len(up)} import(s) back up the layers" + "".join(f"\n  {a} -> {b}" for a, b in up))
    if unplaced:
        print("not in a layer: " + ", ".join(unplaced))
if "--edges" in sys.argv:
    for a in sorted(edges):
        print(a, "->", ", ".join(sorted(edges[a])))

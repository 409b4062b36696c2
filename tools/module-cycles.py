#!/usr/bin/env python3
"""Circular imports between the files of a Rust crate: module A uses B and B uses A,
directly or through others.

Usage: tools/module-cycles.py CRATE_DIR...   (each a folder with src/)

A file is a module (src/lib.rs and src/main.rs the root, a/b.rs or a/b/mod.rs the
module a::b). An edge A -> B is a path to B in A's code: `use crate::b::…`,
`crate::b::x` anywhere, `super::…`, and `use b::…` or `b::x` for a child module b.
Comments and the `#[cfg(test)] mod tests` block at a file's end are left out (a test
module's `use super::*` is its own file). Declaring a module (`mod b;`) is no edge.

Prints each crate's modules and edges count and every cycle; exits 1 if any crate
has one."""

import pathlib
import re
import sys


def modules(src: pathlib.Path) -> dict[str, pathlib.Path]:
    """Module path ('' for the root) -> file."""
    out = {}
    for f in sorted(src.rglob("*.rs")):
        rel = f.relative_to(src).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "mod":
            parts = parts[:-1]
        if parts in (["lib"], ["main"]):
            parts = []
        out["::".join(parts)] = f
    return out


def code_of(f: pathlib.Path) -> str:
    text = f.read_text()
    m = re.search(r"^#\[cfg\((?:all\()?test[^\n]*\]\s*\nmod tests\b", text, re.M)
    if m:
        text = text[: m.start()]
    text = re.sub(r"//[^\n]*", "", text)
    return re.sub(r"/\*.*?\*/", "", text, flags=re.S)


def expand(tree: str) -> list[str]:
    """`a::{b, c::{d, e}}` -> ['a::b', 'a::c::d', 'a::c::e']."""
    tree = tree.strip()
    i = tree.find("{")
    if i < 0:
        return [tree.split(" as ")[0].strip()] if tree else []
    head, body = tree[:i], tree[i + 1 : tree.rindex("}")]
    parts, depth, cur = [], 0, ""
    for ch in body:
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        depth += ch == "{"
        depth -= ch == "}"
        cur += ch
    parts.append(cur)
    return [head + p for part in parts for p in expand(part)] if parts else []


def resolve(path: list[str], mods: dict) -> str | None:
    """The longest module prefix of an absolute path (list of segments)."""
    for n in range(len(path), -1, -1):
        m = "::".join(path[:n])
        if m in mods:
            return m
    return None


def edges(mods: dict) -> dict[str, set[str]]:
    graph = {m: set() for m in mods}
    for m, f in mods.items():
        here = m.split("::") if m else []
        code = code_of(f)
        paths = []
        for u in re.finditer(r"\buse\s+([^;]+);", code, re.S):
            paths += expand(re.sub(r"\s+", " ", u.group(1)))
        paths += re.findall(r"(?<![\w:])((?:crate|super)(?:::\w+)+)", code)
        children = {c.split("::")[-1] for c in mods if c.startswith(m + "::" if m else "") and c.count("::") == len(here) and c}
        paths += [p for p in re.findall(r"(?<![\w:])(\w+(?:::\w+)+)", code) if p.split("::")[0] in children]
        for p in paths:
            seg = [s for s in p.replace(" ", "").split("::") if s]
            if not seg:
                continue
            if seg[0] == "crate":
                absolute = seg[1:]
            elif seg[0] == "super":
                base = here[:]
                while seg and seg[0] == "super":
                    base, seg = base[:-1], seg[1:]
                absolute = base + seg
            elif seg[0] in children:
                absolute = here + seg
            else:
                continue
            target = resolve(absolute, mods)
            # A path to one's own items or to an enclosing module's declaration is no use.
            if target is not None and target != m and not (m.startswith(target + "::") if target else m):
                graph[m].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, n = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = n[0]
        n[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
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
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def main(dirs: list[str]) -> int:
    bad = 0
    for d in dirs:
        src = pathlib.Path(d) / "src"
        mods = modules(src)
        graph = edges(mods)
        found = cycles(graph)
        name = pathlib.Path(d).name
        print(f"{name}: {len(mods)} modules, {sum(map(len, graph.values()))} edges, {len(found)} cycles")
        for c in found:
            bad += 1
            shown = ", ".join(x or "(root)" for x in c)
            print(f"  cycle: {shown}")
            for a in c:
                for b in sorted(graph[a] & set(c)):
                    print(f"    {a or '(root)'} -> {b or '(root)'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

#!/usr/bin/env python3
"""Checks that recoat's modules depend one way: each top-level module uses only the modules
declared before it in lib.rs, and no two source files import each other, directly or in a circle.

    python3 scripts/check-layers.py [--src DIR] [--graph]

The layer order is DIR/lib.rs's own: its `mod` declarations, bottom up, one layer each (read from
the file, never copied here). It reads every `crate::`, `super::` and `self::` path in DIR (src/ by
default), `use` trees and paths inside code alike (test modules included: a lower module's tests
must not reach up either), resolves each to the file that defines the item (following a parent's
`pub use` re-exports), and prints every upward edge and every circle. Exit 0: none; 1: some.
`--graph` also prints the module-level edges. Run by `cargo test` (tests/integration/layers.rs).
"""

import argparse
import re
import sys
from pathlib import Path

IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def strip_comments_and_strings(text):
    """The source with comments, string and char literals blanked (newlines kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("/*", i):
            depth, i = 1, i + 2
            while i < n and depth:
                if text.startswith("/*", i):
                    depth, i = depth + 1, i + 2
                elif text.startswith("*/", i):
                    depth, i = depth - 1, i + 2
                else:
                    out.append("\n" if text[i] == "\n" else "")
                    i += 1
        elif c == "r" and re.match(r'r#*"', text[i:]) and not re.match(r"[A-Za-z0-9_]", text[i - 1 : i] or " "):
            hashes = re.match(r"r(#*)\"", text[i:]).group(1)
            end = text.find('"' + hashes, i + 2 + len(hashes))
            end = n if end < 0 else end + 1 + len(hashes)
            out.append('""' + "\n" * text.count("\n", i, end))
            i = end
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append('""' + "\n" * text.count("\n", i, j))
            i = j + 1
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", text[i:]):
            i += len(re.match(r"'(\\.|[^\\'])'", text[i:]).group(0))
        elif c == "'" and re.match(r"'\\u\{[0-9a-fA-F]+\}'", text[i:]):
            i += len(re.match(r"'\\u\{[0-9a-fA-F]+\}'", text[i:]).group(0))
        else:
            out.append(c)
            i += 1
    return "".join(out)


def layer_order(lib_rs):
    """Each top-level module of the crate with its rank: the order of lib.rs's `mod NAME;`
    declarations (attributes, visibility and doc comments around them allowed), lowest first."""
    code = strip_comments_and_strings(lib_rs.read_text())
    declaration = r"^\s*(?:#\[[^\]]*\]\s*)*(?:pub(?:\([^)]*\))?\s+)?mod\s+(" + IDENT + r")\s*;"
    names = re.findall(declaration, code, re.MULTILINE)
    return {name: rank for rank, name in enumerate(names)}


def file_module(src, path):
    """The module path of a source file: src/a/b.rs and src/a/b/mod.rs are ["a", "b"]."""
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] in ("mod", "lib", "main"):
        parts.pop()
    return parts


def expand_use_tree(tree):
    """`a::{b, c::{d, e as f}, self}` as [("a::b", "b"), ("a::c::d", "d"), ("a::c::e", "f"), ("a", "a")]:
    each path with the name it is bound to."""
    tree = re.sub(r"\s*(::|\{|\}|,)\s*", r"\1", tree.strip())

    def split_top(s):
        parts, depth, start = [], 0, 0
        for k, ch in enumerate(s):
            if ch == "{":
                depth += 1
            elif ch == "}":
                depth -= 1
            elif ch == "," and depth == 0:
                parts.append(s[start:k])
                start = k + 1
        parts.append(s[start:])
        return [p for p in parts if p]

    def expand(s, prefix):
        brace = s.find("{")
        if brace < 0:
            path, _, alias = s.partition(" as ")
            full = prefix + path.strip()
            if full.endswith("::self"):
                full = full[: -len("::self")]
            return [(full, alias.strip() or full.split("::")[-1])]
        head, inner = s[:brace], s[brace + 1 : s.rfind("}")]
        return [p for part in split_top(inner) for p in expand(part, prefix + head)]

    return expand(tree, "")


def use_statements(code):
    """(offset, is_pub, tree) for each `use` statement."""
    for m in re.finditer(r"\b(pub(\([^)]*\))?\s+)?use\s+([^;]+);", code):
        yield m.start(), bool(m.group(1)), m.group(3)


def inline_modules(code):
    """(start, end, name) for each inline `mod name { ... }` block."""
    blocks = []
    for m in re.finditer(r"\bmod\s+(" + IDENT + r")\s*\{", code):
        depth, k = 1, m.end()
        while k < len(code) and depth:
            depth += {"{": 1, "}": -1}.get(code[k], 0)
            k += 1
        blocks.append((m.start(), k, m.group(1)))
    return blocks


def scope_at(module, blocks, offset):
    """The module path at `offset`: the file's module plus the inline modules around it."""
    names = [name for start, end, name in blocks if start < offset < end]
    return module + names


class Crate:
    def __init__(self, src):
        self.src = src
        self.files = sorted(p for p in src.rglob("*.rs"))
        self.by_module = {}
        for path in self.files:
            if path.name == "main.rs" and path.parent == src:
                continue  # the binary uses the library through `recoat::`, not `crate::`
            self.by_module[tuple(file_module(src, path))] = path
        self.code = {p: strip_comments_and_strings(p.read_text()) for p in self.files}
        self.reexports = {p: self.pub_uses(p) for p in self.files}

    def pub_uses(self, path):
        """Names that `path` re-exports, each with the full path it stands for."""
        module = file_module(self.src, path)
        names = {}
        for offset, is_pub, tree in use_statements(self.code[path]):
            if not is_pub:
                continue
            for full, name in expand_use_tree(tree):
                segments = self.absolute(module, full.split("::"))
                if segments:
                    names[name] = segments
        return names

    def absolute(self, scope, segments):
        """`segments` (starting with crate, super, self or a child module) from `scope`."""
        if not segments:
            return None
        if segments[0] == "crate":
            return segments[1:]
        base = list(scope)
        while segments and segments[0] in ("super", "self"):
            if segments[0] == "super":
                if not base:
                    return None
                base.pop()
            segments = segments[1:]
        return base + segments

    def resolve(self, segments, seen=()):
        """The file that defines the item `segments` names (a module path, then item names)."""
        if segments is None:
            return None
        for k in range(len(segments), -1, -1):
            path = self.by_module.get(tuple(segments[:k]))
            if path is None:
                continue
            rest = segments[k:]
            if rest and rest[0] in self.reexports.get(path, {}) and (path, rest[0]) not in seen:
                target = self.reexports[path][rest[0]] + rest[1:]
                if target != segments:
                    return self.resolve(target, seen + ((path, rest[0]),)) or path
            return path
        return None

    def edges(self):
        """(from_file, to_file, how) for every use of another file."""
        found = set()
        for path in self.files:
            if path not in self.by_module.values():
                continue
            module = file_module(self.src, path)
            code = self.code[path]
            blocks = inline_modules(code)
            uses = []
            for offset, is_pub, tree in use_statements(code):
                for full, _ in expand_use_tree(tree):
                    segments = full.split("::")
                    if segments[0] in ("crate", "super", "self"):
                        uses.append((offset, is_pub, segments))
            for m in re.finditer(r"(?<![A-Za-z0-9_:])((?:crate|super|self)(?:::" + IDENT + ")+)", code):
                uses.append((m.start(), False, m.group(1).split("::")))
            for offset, is_pub, segments in uses:
                if segments[-1] == "*":
                    segments = segments[:-1]
                target = self.resolve(self.absolute(scope_at(module, blocks, offset), segments))
                if target is None or target == path:
                    continue
                # A parent's `pub use child::X` is its façade, not a use of the child.
                if is_pub and path.name == "mod.rs" and target.parent == path.parent or (
                    is_pub and path.name == "mod.rs" and path.parent in target.parents
                ):
                    continue
                found.add((path, target))
        return sorted(found)


def cycles(nodes, edges):
    """The strongly connected components of more than one file (Tarjan)."""
    graph = {n: [] for n in nodes}
    for a, b in edges:
        graph[a].append(b)
    index, low, stack, on_stack, result = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                result.append(sorted(component))

    sys.setrecursionlimit(10_000)
    for v in nodes:
        if v not in index:
            visit(v)
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--src", default=Path(__file__).resolve().parent.parent / "src", type=Path)
    parser.add_argument("--graph", action="store_true", help="print the module-level edges too")
    args = parser.parse_args()
    crate = Crate(args.src.resolve())
    lib_rs = crate.src / "lib.rs"
    layer_of = layer_order(lib_rs)
    edges = crate.edges()
    rel = lambda p: str(p.relative_to(crate.src))
    top = lambda p: file_module(crate.src, p)[:1] or ["lib"]
    problems = []
    module_edges = set()
    for a, b in edges:
        ma, mb = top(a)[0], top(b)[0]
        if ma == mb or "lib" in (ma, mb):
            continue
        module_edges.add((ma, mb))
        for name in (ma, mb):
            if name not in layer_of:
                problems.append(f"{rel(a)}: module `{name}` is not declared in {lib_rs}")
        if ma in layer_of and mb in layer_of and layer_of[mb] >= layer_of[ma]:
            problems.append(f"upward: {rel(a)} ({ma}) uses {rel(b)} ({mb})")
    for component in cycles(list(crate.by_module.values()), edges):
        members = [rel(p) for p in component]
        problems.append("circle: " + " <-> ".join(members))
    if args.graph:
        for a, b in sorted(module_edges):
            print(f"{a} -> {b}")
    for problem in sorted(set(problems)):
        print(problem)
    files = len(crate.by_module)
    if problems:
        print(f"{len(set(problems))} problems in {files} files")
        return 1
    print(f"one-way: {files} files, {len(edges)} file edges, {len(module_edges)} module edges")
    return 0


if __name__ == "__main__":
    sys.exit(main())

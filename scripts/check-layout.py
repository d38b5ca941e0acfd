#!/usr/bin/env python3
"""Layout checks of the simulator core (docs/architecture.md, "Layers and rooms").

    python3 scripts/check-layout.py [SRC_DIR] [--graph]

SRC_DIR defaults to crates/drivefeel-core/src of this repository. Three checks:

(a) cycles between rooms (unit tests, `tests.rs` files and `#[cfg(test)] mod` blocks, may
    use higher rooms for their fixtures and are left out). A room is a top-level module of
    the crate (`hybrid`, `model`, `spec`, ...; the crate root lib.rs is `lib`); inside
    `elements/` each family file or folder is a room of its own (`elements::friction`,
    `elements::registry`, ...), and elements/mod.rs is the room `elements`. The edges come
    from `use` declarations and from paths in the code: `crate::...`, `super::...`,
    `self::...` and a module's own child modules (`dynamics::...`); a path that stays inside
    one room (a child using `super::` of its own folder, `mod tests { use super::*; }`) is
    no edge. `crate::Name` of a name that lib.rs re-exports counts as the module it comes
    from, and `crate::name!` of an exported macro as the file that defines it. Every
    elementary cycle is listed, each edge with the first place that makes it (capped at 200
    cycles);
(b) functions longer than 120 lines, counted from the `fn` line to its closing brace;
(c) files in hybrid/ longer than 400 lines.

Comments and string literals are blanked before anything is read, so paths in doc comments
and model texts of tests count for nothing. Exit status 1 if any check finds something (it is
printed, with file and line), 2 for a bad argument, else 0 with a one-line summary. `--graph`
also prints the edges between rooms.
"""

from __future__ import annotations

import argparse
import itertools
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

MAX_FN_LINES = 120
MAX_HYBRID_FILE_LINES = 400
MAX_CYCLES = 200
#: The folder whose children are rooms of their own.
SPLIT_FOLDER = "elements"

IDENT = r"[A-Za-z_][A-Za-z0-9_]*"
FN_RE = re.compile(rf"\bfn\s+(?P<name>{IDENT})\s*[<(]")
USE_RE = re.compile(r"(?<![A-Za-z0-9_$])use\s+(?P<tree>[^;]+);")
PATH_RE = re.compile(
    rf"(?<![A-Za-z0-9_:])(?P<path>\$?(?:crate|super|self)(?:\s*::\s*{IDENT})+)(?P<bang>\s*!)?"
)
TEST_MOD_RE = re.compile(rf"#\[cfg\(test\)\]\s*mod\s+{IDENT}\s*\{{")
INLINE_MOD_RE = re.compile(rf"\bmod\s+(?P<name>{IDENT})\s*\{{")
MOD_DECL_RE = re.compile(rf"\bmod\s+(?P<name>{IDENT})\s*;")
MACRO_EXPORT_RE = re.compile(rf"#\[macro_export\]\s*macro_rules!\s*(?P<name>{IDENT})")
PUB_USE_RE = re.compile(r"\bpub\s+use\s+(?P<tree>[^;]+);")


# --- reading Rust text -----------------------------------------------------------------------


def code_only(text: str) -> str:
    """`text` with comments and the contents of string and char literals replaced by spaces
    (newlines kept), so that offsets and line numbers stay those of the file."""
    out = list(text)
    n = len(text)
    i = 0

    def blank(a: int, b: int) -> None:
        for k in range(a, min(b, n)):
            if out[k] != "\n":
                out[k] = " "

    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            blank(i, j)
            i = j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            blank(i, j)
            i = j
        elif (m := re.match(r"b?r(#*)\"", text[i : i + 260])) and (
            i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")
        ):
            close = '"' + m.group(1)
            j = text.find(close, i + m.end())
            j = n if j < 0 else j + len(close)
            blank(i + m.end(), j - len(close))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            blank(i + 1, j)
            i = j + 1
        elif c == "'":
            # A char literal ('a', '\n', '\u{1F600}') or a lifetime ('a, 'static).
            if i + 1 < n and text[i + 1] == "\\":
                j = text.find("'", i + 2)
                j = n if j < 0 else j
                blank(i + 1, j)
                i = j + 1
            elif i + 2 < n and text[i + 2] == "'":
                blank(i + 1, i + 2)
                i += 3
            else:
                i += 1
        else:
            i += 1
    return "".join(out)


def matching_brace(code: str, open_at: int) -> int:
    """Offset of the `}` that closes the `{` at `open_at` (len(code) if none)."""
    depth = 0
    for k in range(open_at, len(code)):
        if code[k] == "{":
            depth += 1
        elif code[k] == "}":
            depth -= 1
            if depth == 0:
                return k
    return len(code)


def split_top(s: str) -> list[str]:
    """Split at the commas that are not inside braces."""
    parts, depth, start = [], 0, 0
    for k, c in enumerate(s):
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(s[start:k])
            start = k + 1
    parts.append(s[start:])
    return [p.strip() for p in parts if p.strip()]


def use_paths(tree: str) -> list[list[str]]:
    """The paths of a use tree: `a::{b, c::{d as e, self}, *}` gives [a, b], [a, c, d],
    [a, c], [a] (`self` and a glob name their parent; aliases are dropped)."""
    tree = re.sub(rf"\s+as\s+{IDENT}", "", tree)
    return _expand(re.sub(r"\s+", "", tree))


def _expand(tree: str) -> list[list[str]]:
    brace = tree.find("{")
    if brace < 0:
        return [_strip_tail([s for s in tree.split("::") if s])]
    prefix = [s for s in tree[:brace].split("::") if s]
    inner = tree[brace + 1 : tree.rfind("}")]
    paths = [_strip_tail(prefix + sub) for part in split_top(inner) for sub in _expand(part)]
    return paths or [prefix]


def _strip_tail(segs: list[str]) -> list[str]:
    """Drop a trailing `*` or `self`."""
    while segs and segs[-1] in ("*", "self"):
        segs = segs[:-1]
    return segs


def line_of(code: str, offset: int) -> int:
    return code.count("\n", 0, offset) + 1


# --- the crate's modules and rooms ---------------------------------------------------------


@dataclass
class SourceFile:
    path: Path
    rel: str
    #: The file's module path: elements/friction/parse.rs is elements, friction, parse.
    module: list[str]
    text: str
    code: str
    children: set[str] = field(default_factory=set)  # `mod x;` declarations


def module_path(rel: Path) -> list[str]:
    parts = list(rel.with_suffix("").parts)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return parts


class Crate:
    def __init__(self, src: Path) -> None:
        self.src = src
        self.files: list[SourceFile] = []
        for p in sorted(src.rglob("*.rs")):
            rel = p.relative_to(src)
            text = p.read_text(encoding="utf-8")
            code = code_only(text)
            f = SourceFile(p, rel.as_posix(), module_path(rel), text, code)
            f.children = {m["name"] for m in MOD_DECL_RE.finditer(code)}
            self.files.append(f)
        self.modules: set[tuple[str, ...]] = {tuple(f.module) for f in self.files}
        self.top = {m[0] for m in self.modules if m}
        self.split = {m[1] for m in self.modules if len(m) >= 2 and m[0] == SPLIT_FOLDER}
        self.reexports: dict[str, list[str]] = {}
        self.macros: dict[str, list[str]] = {}
        for f in self.files:
            for m in MACRO_EXPORT_RE.finditer(f.code):
                self.macros[m["name"]] = f.module
            if not f.module:
                for m in PUB_USE_RE.finditer(f.code):
                    for path in use_paths(m["tree"]):
                        if path:
                            self.reexports[path[-1]] = path

    def room(self, path: list[str]) -> str:
        """The room of an absolute module path (items after the modules are ignored)."""
        if not path or path[0] not in self.top:
            return "lib"
        if path[0] == SPLIT_FOLDER and len(path) >= 2 and path[1] in self.split:
            return f"{path[0]}::{path[1]}"
        return path[0]

    def absolute(self, segs: list[str], here: list[str], is_macro: bool) -> list[str] | None:
        """The absolute path of `segs` seen from module `here`; None for an outside crate."""
        segs = [s.lstrip("$") for s in segs]
        if not segs:
            return None
        if segs[0] == "crate":
            rest = segs[1:]
            if rest and rest[0] not in self.top:
                if is_macro and len(rest) == 1 and rest[0] in self.macros:
                    return self.macros[rest[0]]
                if rest[0] in self.reexports:
                    return self.reexports[rest[0]][:-1]
                return []
            return rest
        if segs[0] in ("super", "self"):
            base = list(here)
            k = 0
            while k < len(segs) and segs[k] in ("super", "self"):
                if segs[k] == "super":
                    base = base[:-1]
                k += 1
            return base + segs[k:]
        if tuple(here + segs[:1]) in self.modules:
            return here + segs
        return None


@dataclass
class Edge:
    where: str  # file:line of the first path that makes it
    path: str


def inline_modules(code: str) -> list[tuple[int, int, str]]:
    """Inline `mod name { ... }` blocks: (start, end, name)."""
    out = []
    for m in INLINE_MOD_RE.finditer(code):
        out.append((m.start(), matching_brace(code, m.end() - 1), m["name"]))
    return out


def without_test_mods(code: str) -> str:
    """`code` with its `#[cfg(test)] mod` blocks blanked (newlines kept)."""
    for m in TEST_MOD_RE.finditer(code):
        end = matching_brace(code, m.end() - 1)
        code = (
            code[: m.start()] + re.sub(r"[^\n]", " ", code[m.start() : end + 1]) + code[end + 1 :]
        )
    return code


def file_edges(crate: Crate, f: SourceFile, edges: dict[tuple[str, str], Edge]) -> None:
    """Add the edges that the paths of file `f` make to `edges` (the first place of each)."""
    code = without_test_mods(f.code)
    mods = inline_modules(code)
    own = crate.room(f.module)

    def add(segs: list[str], pos: int, text: str, is_macro: bool = False) -> None:
        here = f.module + [name for a, b, name in mods if a <= pos <= b]
        path = crate.absolute(segs, here, is_macro)
        if path is None:
            return
        target = crate.room(path)
        if target != own and (own, target) not in edges:
            edges[(own, target)] = Edge(f"{f.rel}:{line_of(code, pos)}", text)

    use_spans = []
    for m in USE_RE.finditer(code):
        use_spans.append((m.start(), m.end()))
        for segs in use_paths(m["tree"]):
            add(segs, m.start(), "use " + "::".join(segs))

    def in_use(pos: int) -> bool:
        return any(a <= pos < b for a, b in use_spans)

    for m in PATH_RE.finditer(code):
        if not in_use(m.start()):
            segs = [s.strip() for s in m["path"].split("::")]
            add(segs, m.start(), "::".join(segs) + ("!" if m["bang"] else ""), bool(m["bang"]))
    if f.children:
        names = "|".join(sorted(f.children))
        child_re = re.compile(rf"(?<![A-Za-z0-9_:])(?P<name>{names})\s*::\s*{IDENT}")
        for m in child_re.finditer(code):
            if not in_use(m.start()):
                add([m["name"]], m.start(), re.sub(r"\s+", "", m.group(0)))


def room_graph(crate: Crate) -> dict[tuple[str, str], Edge]:
    """The edges of the code that ships: a unit-test file (`tests.rs`) and inline
    `#[cfg(test)] mod` blocks may build their fixtures from higher rooms."""
    edges: dict[tuple[str, str], Edge] = {}
    for f in crate.files:
        if Path(f.rel).name != "tests.rs":
            file_edges(crate, f, edges)
    return edges


def cycles(nodes: list[str], succ: dict[str, list[str]]) -> list[list[str]]:
    """Elementary cycles, each once, starting at its smallest node (at most MAX_CYCLES + 1)."""
    order = {n: k for k, n in enumerate(sorted(nodes))}
    found: list[list[str]] = []

    def walk(start: str, node: str, path: list[str], on_path: set[str]) -> None:
        for nxt in succ.get(node, []):
            if len(found) > MAX_CYCLES:
                return
            if nxt == start:
                found.append(path + [start])
            elif order[nxt] > order[start] and nxt not in on_path:
                on_path.add(nxt)
                walk(start, nxt, path + [nxt], on_path)
                on_path.discard(nxt)

    for s in sorted(nodes):
        walk(s, s, [s], {s})
    return found


# --- long functions and long files ---------------------------------------------------------


def long_functions(crate: Crate) -> list[tuple[str, int, str, int]]:
    """(file, line, name, lines) of every function with a body longer than MAX_FN_LINES."""
    out = []
    for f in crate.files:
        for m in FN_RE.finditer(f.code):
            # The body opens at the first `{` after the parameters, unless a `;` comes first
            # (a declaration in a trait or an extern block).
            k = m.end()
            depth = 0
            while k < len(f.code):
                c = f.code[k]
                if c in "([<":
                    depth += 1
                elif c in ")]>" and depth > 0:
                    # `->` is not a closing angle bracket.
                    if not (c == ">" and f.code[k - 1] == "-"):
                        depth -= 1
                elif depth == 0 and c in "{;":
                    break
                k += 1
            if k >= len(f.code) or f.code[k] == ";":
                continue
            first = line_of(f.code, m.start())
            last = line_of(f.code, matching_brace(f.code, k))
            if last - first + 1 > MAX_FN_LINES:
                out.append((f.rel, first, m["name"], last - first + 1))
    return out


def long_hybrid_files(crate: Crate) -> list[tuple[str, int]]:
    return [
        (f.rel, n)
        for f in crate.files
        if f.module[:1] == ["hybrid"] and (n := len(f.text.splitlines())) > MAX_HYBRID_FILE_LINES
    ]


# --- main ----------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    default = Path(__file__).resolve().parents[1] / "crates" / "drivefeel-core" / "src"
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", nargs="?", type=Path, default=default, help=f"default: {default}")
    ap.add_argument("--graph", action="store_true", help="also print the edges between rooms")
    args = ap.parse_args(argv)
    src: Path = args.src
    if not (src / "lib.rs").is_file():
        print(f"check-layout: {src} has no lib.rs", file=sys.stderr)
        return 2

    crate = Crate(src)
    edges = room_graph(crate)
    rooms = sorted({crate.room(f.module) for f in crate.files})
    succ: dict[str, list[str]] = {}
    for a, b in sorted(edges):
        succ.setdefault(a, []).append(b)
    found = cycles(rooms, succ)
    fns = long_functions(crate)
    files = long_hybrid_files(crate)

    if args.graph:
        print(f"rooms and their edges ({src}):")
        for a in rooms:
            for b in succ.get(a, []):
                e = edges[(a, b)]
                print(f"  {a} -> {b}    {e.where}: {e.path}")
    problems = 0
    if found:
        shown = found[:MAX_CYCLES]
        more = f" (the first {MAX_CYCLES})" if len(found) > MAX_CYCLES else ""
        print(f"(a) {len(shown)} cycle(s) between rooms{more}:")
        for cyc in shown:
            print("  " + " -> ".join(cyc))
            for a, b in itertools.pairwise(cyc):
                e = edges[(a, b)]
                print(f"      {a} -> {b}: {e.where}: {e.path}")
        problems += len(shown)
    if fns:
        print(f"(b) {len(fns)} function(s) longer than {MAX_FN_LINES} lines:")
        for rel, line, name, n in sorted(fns, key=lambda t: -t[3]):
            print(f"  {src / rel}:{line}: fn {name}: {n} lines")
        problems += len(fns)
    if files:
        print(f"(c) {len(files)} file(s) in hybrid/ longer than {MAX_HYBRID_FILE_LINES} lines:")
        for rel, n in files:
            print(f"  {src / rel}: {n} lines")
        problems += len(files)
    n_fns = sum(len(FN_RE.findall(f.code)) for f in crate.files)
    summary = (
        f"{len(crate.files)} files, {len(rooms)} rooms, {len(edges)} edges, "
        f"{len(found)} cycles; {n_fns} fns, {len(fns)} over {MAX_FN_LINES} lines; "
        f"{len(files)} hybrid/ files over {MAX_HYBRID_FILE_LINES} lines"
    )
    print(f"check-layout: {'FAILED' if problems else 'ok'}: {summary}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

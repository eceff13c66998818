#!/usr/bin/env python3
"""Lists the longest function bodies of the tracked C++ sources, without compiling anything.

    scripts/function-lengths.py [-n 10] [--over 120] [FILE ...]

A function's length is counted as clang-tidy's readability-function-size counts it: the line
of its closing brace minus the line of its opening brace. Functions are found by a brace scan
over the source with comments, string literals and preprocessor lines blanked out: free and
member functions, constructors, operators and lambdas (named after the function around them;
listed with --lambdas). gtest TEST / TEST_F / TEST_P bodies are listed with --tests only:
clang-tidy does not report them (their function is declared inside gtest's macro). It is a
quick survey for the whole tree; scripts/lint.sh (clang-tidy) is the reference.
"""
import argparse
import os
import re
import subprocess
import sys

IDENT = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")
QUALIFIERS = {"const", "noexcept", "override", "final", "mutable", "constexpr", "volatile"}
CONTROL = {"if", "for", "while", "switch", "catch", "return", "sizeof", "decltype", "alignas",
           "noexcept", "static_assert", "requires", "__attribute__", "alignof", "typeid"}
TEST_MACROS = {"TEST", "TEST_F", "TEST_P", "TYPED_TEST", "TYPED_TEST_P"}


def blank_out(text):
    """Replaces comments, string and character literals and preprocessor lines by spaces,
    keeping every newline, so that offsets and line numbers are unchanged."""
    out = list(text)
    i, n = 0, len(text)
    at_line_start = True

    def blank(a, b):
        for k in range(a, b):
            if out[k] != "\n":
                out[k] = " "

    while i < n:
        c = text[i]
        if c == "\n":
            at_line_start = True
            i += 1
            continue
        if at_line_start and c in " \t":
            i += 1
            continue
        if at_line_start and c == "#":
            j = i
            while j < n:  # the directive, with its backslash continuations
                e = text.find("\n", j)
                if e == -1:
                    e = n
                if text[j:e].rstrip().endswith("\\"):
                    j = e + 1
                    continue
                j = e
                break
            blank(i, j)
            i = j
            continue
        at_line_start = False
        if text.startswith("//", i):
            e = text.find("\n", i)
            e = n if e == -1 else e
            blank(i, e)
            i = e
        elif text.startswith("/*", i):
            e = text.find("*/", i + 2)
            e = n if e == -1 else e + 2
            blank(i, e)
            i = e
        elif c == "R" and text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_") or text[i - 1] in "u8LU"):
            d = text.find("(", i + 2)
            delim = text[i + 2:d]
            e = text.find(")" + delim + '"', d)
            e = n if e == -1 else e + len(delim) + 2
            blank(i, e)
            i = e
        elif c == '"' or (c == "'" and not (i > 0 and text[i - 1].isalnum())):
            # A ' after a digit or letter is a digit separator (1'000) or part of u8'x' prefix
            # handling below; treat it as a character literal otherwise.
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            blank(i, j + 1)
            i = j + 1
        elif c == "'" and i > 0 and text[i - 1] in "uUL8" and (i < 2 or not text[i - 2].isalnum()):
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            blank(i, j + 1)
            i = j + 1
        else:
            i += 1
    return "".join(out)


def match_back(s, end, open_c, close_c):
    """Index of the bracket that opens the group closing at s[end] (s[end] == close_c)."""
    depth = 0
    for k in range(end, -1, -1):
        if s[k] == close_c:
            depth += 1
        elif s[k] == open_c:
            depth -= 1
            if depth == 0:
                return k
    return -1


def strip_tail(prefix):
    """Drops trailing qualifiers, noexcept(...), attributes and a trailing return type."""
    p = prefix.rstrip()
    while True:
        m = re.search(r"->[^(){}\[\];]*$", p)  # trailing return type (without parens)
        if m and not p[: m.start()].rstrip().endswith("operator"):
            p = p[: m.start()].rstrip()
            continue
        m = re.search(r"(&&|&)$", p)
        if m and p[: m.start()].rstrip().endswith(")"):
            p = p[: m.start()].rstrip()
            continue
        m = re.search(r"([A-Za-z_][A-Za-z_0-9]*)$", p)
        if m and m.group(1) in QUALIFIERS:
            p = p[: m.start()].rstrip()
            continue
        if p.endswith(")"):
            o = match_back(p, len(p) - 1, "(", ")")
            before = p[:o].rstrip()
            m = re.search(r"([A-Za-z_][A-Za-z_0-9]*)$", before)
            if m and m.group(1) in ("noexcept", "requires", "__attribute__", "alignas"):
                p = before[: m.start()].rstrip()
                continue
        return p


def top_level(prefix):
    """The prefix with everything inside (), [], {} and <> replaced by spaces."""
    out, depth = [], 0
    for ch in prefix:
        if ch in "([{":
            depth += 1
            out.append(" ")
        elif ch in ")]}":
            depth = max(0, depth - 1)
            out.append(" ")
        else:
            out.append(ch if depth == 0 else " ")
    return "".join(out)


def is_lambda(prefix):
    p = strip_tail(prefix)
    if p.endswith(")"):
        o = match_back(p, len(p) - 1, "(", ")")
        if o < 0:
            return False
        p = p[:o].rstrip()
    if not p.endswith("]"):
        return False
    o = match_back(p, len(p) - 1, "[", "]")
    if o < 0:
        return False
    before = p[:o].rstrip()
    # a[3]{...} is an array initialiser, x[i](...) a call: the capture list follows an operator,
    # a comma, an open bracket, `return` or nothing.
    if not before:
        return True
    if before[-1].isalnum() or before[-1] == "_":
        return re.search(r"(^|[^A-Za-z_0-9])(return|co_return|co_yield)$", before) is not None
    return before[-1] not in ")]"


def function_name(prefix):
    """(name, offset of the name in prefix) of a function definition's prefix, or None."""
    # Drop a leading template header.
    body = prefix
    start = 0
    m = re.match(r"\s*template\s*<", body)
    if m:
        depth, k = 0, m.end() - 1
        while k < len(body):
            if body[k] == "<":
                depth += 1
            elif body[k] == ">":
                depth -= 1
                if depth == 0:
                    break
            k += 1
        start = k + 1
    for m in re.finditer(r"\(", body[start:]):
        k = start + m.start()
        before = body[:k].rstrip()
        om = re.search(r"((?:[A-Za-z_][A-Za-z_0-9]*(?:<[^<>]*>)?\s*::\s*)*)operator\s*(\(\s*\)|[^\sA-Za-z_0-9(][^\s(]*|[A-Za-z_][A-Za-z_0-9:<>, ]*)$", before)
        if om:
            name = re.sub(r"\s+", " ", before[om.start():])
            return re.sub(r"operator (?=[^A-Za-z_])", "operator", re.sub(r" ?:: ?", "::", name)), om.start()
        if re.search(r"(^|[^A-Za-z_0-9])operator$", before) and re.match(r"\(\s*\)\s*\(", body[k:]):
            qual = re.search(r"((?:[A-Za-z_][A-Za-z_0-9]*(?:<[^<>]*>)?\s*::\s*)*)operator$", before)
            return re.sub(r"\s+", "", before[qual.start():]) + "()", qual.start()
        im = re.search(r"((?:[A-Za-z_][A-Za-z_0-9]*(?:<[^<>()]*>)?\s*::\s*)*~?[A-Za-z_][A-Za-z_0-9]*)$", before)
        if not im:
            continue
        name = re.sub(r"\s+", "", im.group(1))
        last = name.split("::")[-1].lstrip("~")
        if last in CONTROL:
            return None
        if last in TEST_MACROS:
            close = body.find(")", k)
            args = [a.strip() for a in body[k + 1:close].split(",")]
            return "TEST " + ".".join(args), im.start()
        return name, im.start()
    return None


def scan(path, text):
    s = blank_out(text)
    line_starts = [0]
    for k, ch in enumerate(s):
        if ch == "\n":
            line_starts.append(k + 1)

    def line_of(off):
        lo, hi = 0, len(line_starts) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if line_starts[mid] <= off:
                lo = mid
            else:
                hi = mid - 1
        return lo + 1

    results = []
    # stack entries: (kind, name, name_offset, open_offset)
    stack = [("root", None, 0, 0)]
    prefix_start = 0
    paren = 0

    def enclosing_function():
        for kind, name, _, _ in reversed(stack):
            if kind == "function":
                return name
        return None

    for k, ch in enumerate(s):
        if ch in "([":
            paren += 1
        elif ch in ")]":
            paren = max(0, paren - 1)
        elif ch == ";" and paren == 0:
            prefix_start = k + 1
        elif ch == "{":
            prefix = s[prefix_start:k]
            ctx = stack[-1][0]
            flat = top_level(prefix)
            words = IDENT.findall(re.sub(r"^\s*template\s*<.*?>", "", flat, flags=re.S))
            kind, name, name_off = "block", None, k
            if is_lambda(prefix):
                outer = enclosing_function()
                kind, name = "lambda", f"lambda in {outer}" if outer else "lambda"
                name_off = k
            elif words[:1] == ["namespace"] or words[:1] == ["extern"] and len(words) == 1:
                kind = "namespace"
            elif words and words[0] in ("class", "struct", "union", "enum") or (
                    len(words) > 1 and words[0] in ("typedef",) and words[1] in ("struct", "union", "enum")):
                kind = "enum" if "enum" in words[:2] else "class"
            elif ctx in ("root", "namespace", "class"):
                tail = strip_tail(prefix)
                is_ctor = re.search(r"\)\s*(noexcept\s*)?:(?!:)", flat) is not None and "?" not in flat
                has_assign = re.search(r"(?<![=!<>+\-*/%&|^])=(?!=)", re.sub(r"operator\s*\S+", "", flat)) is not None
                if (tail.endswith(")") or is_ctor) and not has_assign:
                    fn = function_name(prefix)
                    if fn:
                        kind, name = "function", fn[0]
                        name_off = prefix_start + fn[1]
                        if ctx == "class" and "::" not in name:
                            owner = next((e[1] for e in reversed(stack) if e[0] == "class" and e[1]), None)
                            if owner:
                                name = f"{owner}::{name}"
                else:
                    kind = "init"
            else:
                kind = "init" if re.search(r"[A-Za-z_0-9>\]=,(]\s*$", prefix) and not re.search(
                    r"(^|[^A-Za-z_0-9])(else|do|try)\s*$", prefix) and not prefix.rstrip().endswith(")") else "block"
            if kind == "class":
                cm = re.search(r"(?:class|struct|union)\s+(?:\[\[[^\]]*\]\]\s*)?(?:alignas\s*\([^)]*\)\s*)?([A-Za-z_][A-Za-z_0-9]*)", flat)
                name = cm.group(1) if cm else None
            stack.append((kind, name, name_off, k))
            if kind != "init":
                prefix_start = k + 1
        elif ch == "}":
            if len(stack) > 1:
                kind, name, name_off, open_off = stack.pop()
                if kind in ("function", "lambda"):
                    results.append((line_of(k) - line_of(open_off), path, line_of(name_off), name))
                if kind != "init":
                    prefix_start = k + 1
    return results


def tracked_sources(root):
    out = subprocess.run(["git", "-C", root, "ls-files", "*.cpp", "*.cc", "*.hpp", "*.h"],
                         check=True, capture_output=True, text=True).stdout
    return [f for f in out.split("\n") if f]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*", help="files to scan (default: the tracked C++ sources)")
    ap.add_argument("-n", type=int, default=10, help="how many to list (default 10)")
    ap.add_argument("--over", type=int, default=None, help="list every function longer than this instead")
    ap.add_argument("--lambdas", action="store_true", help="list lambdas too (counted in their function anyway)")
    ap.add_argument("--tests", action="store_true", help="list gtest TEST bodies too")
    args = ap.parse_args()
    root = subprocess.run(["git", "rev-parse", "--show-toplevel"], check=True, capture_output=True,
                          text=True).stdout.strip()
    files = args.files or tracked_sources(root)
    results = []
    for f in files:
        path = f if os.path.isabs(f) or args.files else os.path.join(root, f)
        with open(path, encoding="utf-8", errors="replace") as fh:
            results += scan(f, fh.read())
    if not args.lambdas:
        results = [r for r in results if not r[3].startswith("lambda")]
    if not args.tests:
        results = [r for r in results if not r[3].startswith("TEST ")]
    results.sort(key=lambda r: (-r[0], r[1], r[2]))
    chosen = [r for r in results if r[0] > args.over] if args.over is not None else results[: args.n]
    print(f"{'lines':>5}  location  function")
    for lines, path, line, name in chosen:
        print(f"{lines:>5}  {path}:{line}  {name}")
    return 1 if args.over is not None and chosen else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""longest-functions.py — the longest C++ functions of the tree, per module, and the check that keeps them short.

Usage:
  scripts/longest-functions.py [--top N] [--min-lines L] [ROOT]   # table: per module the N longest functions
  scripts/longest-functions.py --check [--max-lines 80] [ROOT]     # exits 1 for a long function with no reason

A module is `src/<module>` or `apps/` (every `.cc`/`.h` below it). A function is every definition with a body at
namespace or class scope (free functions, methods defined in or out of their class, constructors, operators);
lambdas and local classes count as part of the function that holds them. Its length is the number of lines from
the line of its name to the line of its closing brace.

The parse is a brace-matching scanner rather than a compiler front end, so that the check needs nothing beyond
Python and runs on a tree that has not been built: comments, string and character literals (raw strings too) and
preprocessor lines are blanked first, then every `{` at namespace or class scope is classified by the text before
it (namespace, class/struct/union/enum, function, or an initializer such as a table or a default argument).

--check fails for every function longer than --max-lines whose comment just above it does not start a line with
`Long on purpose:` and a reason (a table, a flat list of flags: code that reads better in one piece), except the
functions ALLOWED names below, which are not split yet. A file the scanner cannot balance fails the check too,
so that a construct it misreads is seen rather than passed.
"""
import argparse
import os
import re
import sys

# Functions that may stay over the limit although no comment says why; each entry is a path glob (relative to the
# root) or a qualified function name (without the `posewatch::` prefix). The check passes them over; the table still
# lists them. Empty: every long function is split or carries its reason ("Long on purpose:") above it, and a name
# belongs here only while work that is splitting it is under way.
ALLOWED = []

REASON = re.compile(r"^\s*//+\s*Long on purpose:\s*\S")
SOURCE_ENDINGS = (".cc", ".h", ".cpp", ".hpp")
KEYWORDS_NOT_NAMES = {"if", "for", "while", "switch", "catch", "return", "sizeof", "decltype", "alignas",
                      "noexcept", "static_assert", "__attribute__", "alignof", "typeid", "throw", "new", "delete"}
QUALIFIER = re.compile(r"\s*(const|noexcept\s*(\([^()]*\))?|noexcept|override|final|volatile|mutable|&&|&|"
                       r"->[^{;]*|try)\s*")


def blank(text):
    """The text with comments, literals' contents and preprocessor lines replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(text)
    line_start = True
    while i < n:
        c = text[i]
        if line_start and c == "#" or (line_start and c in " \t" and re.match(r"[ \t]*#", text[i:i + 200])):
            # A preprocessor line, with its backslash continuations.
            j = i
            while j < n:
                k = text.find("\n", j)
                if k < 0:
                    k = n
                if k > 0 and text[k - 1] == "\\":
                    j = k + 1
                    continue
                break
            out.append(re.sub(r"[^\n]", " ", text[i:k]))
            i = k
            continue
        if c == "/" and text.startswith("//", i):
            k = text.find("\n", i)
            k = n if k < 0 else k
            out.append(" " * (k - i))
            i = k
            continue
        if c == "/" and text.startswith("/*", i):
            k = text.find("*/", i + 2)
            k = n if k < 0 else k + 2
            out.append(re.sub(r"[^\n]", " ", text[i:k]))
            i = k
            line_start = False
            continue
        m = re.match(r'(?:u8|u|U|L)?R"([^()\\ ]{0,16})\(', text[i:i + 24])
        if m and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            end = text.find(")" + m.group(1) + '"', i + m.end())
            end = n if end < 0 else end + len(m.group(1)) + 2
            out.append('"' + re.sub(r"[^\n]", " ", text[i + 1:end - 1]) + '"')
            i = end
            line_start = False
            continue
        if c in "\"'":
            if c == "'" and i > 0 and (text[i - 1].isalnum()) and re.match(r"'[0-9a-fA-F]", text[i:i + 2]) \
                    and re.search(r"[0-9][0-9a-fA-F']*$", text[max(0, i - 20):i]):
                out.append(c)  # a digit separator (1'000'000), not a character literal
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out.append(c + " " * (min(j, n) - i - 1) + (c if j < n else ""))
            i = j + 1
            line_start = False
            continue
        out.append(c)
        if c == "\n":
            line_start = True
        elif c not in " \t":
            line_start = False
        i += 1
    return "".join(out)


def _paren_groups(head):
    """(open, close) of each top-level (...) group of a declaration head, outside template brackets."""
    groups, depth, angle, start = [], 0, 0, -1
    i = 0
    while i < len(head):
        c = head[i]
        if head.startswith("operator", i) and (i == 0 or not (head[i - 1].isalnum() or head[i - 1] == "_")):
            m = re.match(r"operator\s*(\(\)|\[\]|<=>|<<=|>>=|<<|>>|->\*|->|[-+*/%^&|~!=<>,]=?|&&|\|\||\+\+|--|"
                         r"new\s*\[\]|delete\s*\[\]|new|delete|\"\"\s*\w+|[\w:<>\s*&]+?(?=\())", head[i:])
            if m:
                i += m.end()
                continue
        if c == "(":
            if depth == 0 and angle == 0:
                start = i
            depth += 1
        elif c == ")":
            depth -= 1
            if depth == 0 and angle == 0 and start >= 0:
                groups.append((start, i))
        elif c == "<" and depth == 0:
            angle += 1
        elif c == ">" and depth == 0 and angle > 0 and not head[i - 1:i] == "-":
            angle -= 1
        i += 1
    return groups


def _name_before(head, pos):
    """The (qualified) name just before position pos, or None."""
    m = re.search(r"((?:[A-Za-z_]\w*\s*(?:<[^(){};]*>)?\s*::\s*)*~?\s*(?:operator\s*(?:\(\)|[^\s(\w][^\s(]*|\w[\w\s:<>*&]*?)"
                  r"|[A-Za-z_]\w*))\s*$", head[:pos])
    if not m:
        return None
    name = re.sub(r"\s+", "", m.group(1))
    if name in KEYWORDS_NOT_NAMES:
        return None
    return name


def _qualifiers_only(rest):
    """True when the text after a parameter list is only qualifiers, a trailing return type or an init list."""
    s = rest
    while True:
        s = s.strip()
        if not s:
            return True
        if s.startswith(":") and not s.startswith("::"):
            return True  # a constructor's member initializers follow
        m = QUALIFIER.match(s)
        if not m or m.end() == 0:
            return False
        s = s[m.end():]


def classify(head):
    """('namespace'|'class'|'function'|'init', name) for a brace whose preceding declaration text is head."""
    h = re.sub(r"\s+", " ", head).strip()
    h = re.sub(r"^(?:(?:public|private|protected)\s*:(?!:)\s*)+", "", h)
    h = re.sub(r"\[\[[^\]]*\]\]", " ", h).strip()
    if h.count("(") != h.count(")"):
        return "init", None  # a brace inside a parameter list: a default argument, a lambda
    m = re.fullmatch(r"(?:inline\s+)?namespace(?:\s+([\w:]+))?|extern\s*\"\"", h)
    if m:
        return "namespace", (m.group(1) if m and m.group(1) else "")
    t = re.sub(r"^template\s*<.*?>\s*(?=(class|struct|union|enum)\b)", "", h)
    m = re.match(r"(?:typedef\s+)?(class|struct|union|enum(?:\s+class|\s+struct)?)\b\s*(?:alignas\s*\([^)]*\)\s*)?"
                 r"([A-Za-z_][\w:]*)?[^()=]*$", t)
    if m:
        return "class", (m.group(2) or "")
    if h.endswith("=") or h.endswith(",") or h.endswith("return") or h == "":
        return "init", None
    for (open_, close) in _paren_groups(h):
        name = _name_before(h, open_)
        if name is None:
            continue
        rest = h[close + 1:]
        if _qualifiers_only(rest):
            init = re.match(r"\s*(?:(?:const|noexcept|override|final|&&|&)\s*)*:(?!:)", rest)
            if init and not re.search(r"[)}]\s*$", h):
                return "init", None  # a member initializer written with braces: `: field_{value}`
            return "function", name
    return "init", None


class Function:
    def __init__(self, path, name, line, end, reason):
        self.path, self.name, self.line, self.end, self.reason = path, name, line, end, reason

    @property
    def lines(self):
        return self.end - self.line + 1


def _line_of(text, pos):
    return text.count("\n", 0, pos) + 1


def _reason_above(lines, first_line):
    """The reason comment in the comment block just above line first_line (1-based), or None."""
    k = first_line - 2
    while k >= 0 and re.match(r"\s*(template\s*<.*>\s*)?$", lines[k]) and lines[k].strip():
        k -= 1  # a template<...> line of its own
    found = None
    while k >= 0 and re.match(r"\s*//", lines[k]):
        if REASON.match(lines[k]):
            found = lines[k].strip()
        k -= 1
    return found


class ScanError(Exception):
    pass


def scan(path, text, display=None):
    """Every function definition of one source text, as Function records."""
    display = display or path
    code = blank(text)
    raw_lines = text.split("\n")
    functions = []
    # Each scope: (kind, name, head_start); at namespace/class scope head_start is where the current declaration began.
    scopes = [("namespace", "", 0)]
    head_start = 0
    i, n = 0, len(code)
    while i < n:
        c = code[i]
        kind = scopes[-1][0]
        if c == ";" and kind in ("namespace", "class"):
            head_start = i + 1
        elif c == "{":
            if kind not in ("namespace", "class"):
                scopes.append(("block", None, head_start))
                i += 1
                continue
            what, name = classify(code[head_start:i])
            if what == "init":
                end = _match_brace(code, i, display)
                i = end + 1
                continue  # the initializer belongs to the declaration being read
            if what == "function":
                end = _match_brace(code, i, display)
                # The name's line: the head's last occurrence of the name's last part before its parameters.
                head = code[head_start:i]
                short = re.sub(r".*::", "", name)
                m = None
                for m_ in re.finditer(re.escape(short) + r"\s*(?:<[^(){};]*>)?\s*\(", head):
                    m = m_
                    break
                name_pos = head_start + (m.start() if m else len(head) - len(head.lstrip()))
                first = _line_of(code, name_pos)
                last = _line_of(code, end)
                qual = [s[1] for s in scopes if s[1]]
                full = "::".join(qual + [name])
                if full.startswith("posewatch::"):
                    full = full[len("posewatch::"):]
                start_line = _line_of(code, head_start + len(head) - len(head.lstrip()))
                functions.append(Function(display, full, first, last,
                                          _reason_above(raw_lines, min(first, start_line))))
                i = end + 1
                head_start = i
                continue
            scopes.append((what, name, head_start))
            head_start = i + 1
        elif c == "}":
            if len(scopes) == 1:
                raise ScanError(f"{display}:{_line_of(code, i)}: a closing brace with no opening one")
            scopes.pop()
            head_start = i + 1
        elif c == ":" and kind == "class" and re.search(r"\b(public|private|protected)\s*$", code[head_start:i]) \
                and not code.startswith("::", i) and code[i - 1] != ":":
            head_start = i + 1
        i += 1
    if len(scopes) != 1:
        raise ScanError(f"{display}: {len(scopes) - 1} brace(s) never closed")
    return functions


def _match_brace(code, open_pos, display):
    depth = 0
    for j in range(open_pos, len(code)):
        if code[j] == "{":
            depth += 1
        elif code[j] == "}":
            depth -= 1
            if depth == 0:
                return j
    raise ScanError(f"{display}:{_line_of(code, open_pos)}: a brace never closed")


def module_of(rel):
    parts = rel.split("/")
    if parts[0] == "src" and len(parts) > 2:
        return "src/" + parts[1]
    if parts[0] == "apps":
        return "apps"
    return None


def scan_tree(root):
    """(functions, errors) of every source file of src/ and apps/ below root."""
    functions, errors = [], []
    for top in ("src", "apps"):
        for dirpath, dirnames, filenames in os.walk(os.path.join(root, top)):
            dirnames.sort()
            for f in sorted(filenames):
                if not f.endswith(SOURCE_ENDINGS):
                    continue
                path = os.path.join(dirpath, f)
                rel = os.path.relpath(path, root).replace(os.sep, "/")
                with open(path, encoding="utf-8", errors="replace") as fh:
                    text = fh.read()
                try:
                    functions.extend(scan(path, text, rel))
                except ScanError as e:
                    errors.append(str(e))
    return functions, errors


def allowed(fn):
    return fn.name in ALLOWED


def table(functions, top, min_lines):
    by_module = {}
    for fn in functions:
        by_module.setdefault(module_of(fn.path), []).append(fn)
    out = ["| module | function | where | lines |", "|---|---|---|---|"]
    for module in sorted(m for m in by_module if m):
        fns = sorted(by_module[module], key=lambda f: (-f.lines, f.path, f.line))
        fns = [f for f in fns if f.lines >= min_lines][:top]
        for f in fns:
            note = " (reason given)" if f.reason else ""
            out.append(f"| {module} | `{f.name}` | {f.path}:{f.line} | {f.lines}{note} |")
    return "\n".join(out)


def check(functions, errors, max_lines):
    """The lines that make --check fail: unreadable files, long functions without a reason."""
    problems = list(errors)
    for fn in sorted(functions, key=lambda f: (-f.lines, f.path, f.line)):
        if fn.lines > max_lines and not fn.reason and not allowed(fn):
            problems.append(f"{fn.path}:{fn.line}: {fn.name} has {fn.lines} lines (at most {max_lines}): split it "
                            f"into named steps, or say why it is better long in a '// Long on purpose: ...' "
                            f"comment above it")
    return problems


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("root", nargs="?", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    p.add_argument("--check", action="store_true", help="fail for a function over --max-lines with no reason")
    p.add_argument("--max-lines", type=int, default=80, help="the longest a function may be in --check (80)")
    p.add_argument("--top", type=int, default=5, help="how many functions per module in the table (5)")
    p.add_argument("--min-lines", type=int, default=0, help="list only functions at least this long (0)")
    args = p.parse_args(argv)
    functions, errors = scan_tree(os.path.abspath(args.root))
    if args.check:
        problems = check(functions, errors, args.max_lines)
        for line in problems:
            print(line)
        if problems:
            return 1
        print(f"{len(functions)} functions read; none over {args.max_lines} lines without a reason")
        return 0
    print(table(functions, args.top, args.min_lines))
    for e in errors:
        print(e, file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

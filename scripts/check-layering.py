#!/usr/bin/env python3
"""check-layering.py [--repo DIR] — no module includes or links a module above it, and the online API stays
free of datasets.

The layer order is the one docs/ARCHITECTURE.md gives (the backticked `base → io → ... ` line after "Module
order"); a module may use only the modules to its left. Checked, from the sources alone (no build needed):
  - every `#include` in src/<module>/ and include/posewatch/<module>/ that names another module's header, public
    ("posewatch/<m>/...") or private ("<m>/..." below src/), names one to the left;
  - every posewatch:: dependency (DEPS and PRIVATE_DEPS) of `posewatch_add_module(<module> ...)` in
    src/<module>/CMakeLists.txt is to the left;
  - CMakeLists.txt's POSEWATCH_MODULES lists the same modules in the same order (it builds them in that order),
    and every folder of src/ is a module of the order;
  - what a module must not link even through others (FORBIDDEN below): monitors is the online API and never
    reads a dataset, so neither `data` nor `pipeline` may be among the modules it links, directly or not.
Prints every violation with its file and line and exits 1 when there is one; ctest runs it (test
layering.modules_use_only_lower_layers) so that the layering stays as the document says.
"""
import argparse
import os
import re
import sys

# module -> {module it must not link, directly or through others: why}
FORBIDDEN = {
    "monitors": {
        "data": "monitors is the online API: it never reads a dataset (dataset scoring is in pipeline)",
        "pipeline": "monitors is the online API: the offline study is built on it, not under it",
    },
}

ORDER_LINE = re.compile(r"`([a-z_]+(?:\s*→\s*[a-z_]+)+)`")
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^>"]+)[>"]')
MODULE_CALL = re.compile(r"posewatch_add_module\(\s*([a-z_]+)(.*?)\)", re.S)
MODULES_SET = re.compile(r"set\(POSEWATCH_MODULES\s+([^)]*)\)")
CMAKE_COMMENT = re.compile(r"#[^\n]*")


def read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def layer_order(repo, problems):
    """The modules in docs/ARCHITECTURE.md's order, left (lowest) first."""
    doc = os.path.join(repo, "docs", "ARCHITECTURE.md")
    text = read(doc)
    at = text.find("Module order")
    found = ORDER_LINE.search(text, at) if at >= 0 else None
    if found is None:
        problems.append(f"{doc}: no backticked module order (`base → io → ...`) after 'Module order'")
        return []
    return [m.strip() for m in found.group(1).split("→")]


def cmake_module_list(repo):
    text = CMAKE_COMMENT.sub("", read(os.path.join(repo, "CMakeLists.txt")))
    found = MODULES_SET.search(text)
    return found.group(1).split() if found else None


def module_deps(repo, module):
    """{dependency module: line} of posewatch_add_module(module ...), or None when the module declares none."""
    path = os.path.join(repo, "src", module, "CMakeLists.txt")
    if not os.path.exists(path):
        return path, None
    raw = read(path)
    text = CMAKE_COMMENT.sub(lambda m: " " * len(m.group(0)), raw)  # keep offsets, so lines stay right
    for call in MODULE_CALL.finditer(text):
        if call.group(1) != module:
            continue
        deps = {}
        for dep in re.finditer(r"posewatch::([a-z_]+)", call.group(2)):
            deps.setdefault(dep.group(1), raw.count("\n", 0, call.start(2) + dep.start()) + 1)
        return path, deps
    return path, None


def module_files(repo, module):
    for root in (os.path.join(repo, "src", module), os.path.join(repo, "include", "posewatch", module)):
        for folder, _, names in os.walk(root):
            for name in sorted(names):
                if name.endswith((".h", ".cc", ".hpp", ".cpp")):
                    yield os.path.join(folder, name)


def included_module(header, modules, repo):
    """The module whose header `header` (as written in an #include) is, or None for a non-module header."""
    parts = header.split("/")
    if len(parts) >= 3 and parts[0] == "posewatch" and parts[1] in modules:
        return parts[1]
    if len(parts) >= 2 and parts[0] in modules and os.path.exists(os.path.join(repo, "src", header)):
        return parts[0]
    return None


def check(repo):
    problems = []
    order = layer_order(repo, problems)
    if not order:
        return problems
    rank = {m: i for i, m in enumerate(order)}
    modules = set(order)

    listed = cmake_module_list(repo)
    if listed is None:
        problems.append(f"{repo}/CMakeLists.txt: no set(POSEWATCH_MODULES ...)")
    elif listed != order:
        problems.append(f"{repo}/CMakeLists.txt: POSEWATCH_MODULES is {' '.join(listed)}, expected the order of "
                        f"docs/ARCHITECTURE.md: {' '.join(order)}")
    src = os.path.join(repo, "src")
    for name in sorted(os.listdir(src)) if os.path.isdir(src) else []:
        if os.path.isdir(os.path.join(src, name)) and name not in modules:
            problems.append(f"src/{name}: a module that the order in docs/ARCHITECTURE.md does not name")

    # Includes.
    for module in order:
        for path in module_files(repo, module):
            with open(path, encoding="utf-8", errors="replace") as f:
                for n, line in enumerate(f, start=1):
                    found = INCLUDE.match(line)
                    if not found:
                        continue
                    other = included_module(found.group(1), modules, repo)
                    if other is not None and rank[other] > rank[module]:
                        problems.append(f"{os.path.relpath(path, repo)}:{n}: {module} includes {found.group(1)} of "
                                        f"{other}, a module above it (order: {' → '.join(order)})")

    # Links: direct dependencies to the left, and what they add up to.
    direct = {}
    for module in order:
        path, deps = module_deps(repo, module)
        if deps is None:
            continue
        direct[module] = deps
        for dep, n in sorted(deps.items(), key=lambda d: d[1]):
            if dep not in rank:
                problems.append(f"{os.path.relpath(path, repo)}:{n}: {module} links posewatch::{dep}, which is no "
                                f"module of the order")
            elif rank[dep] >= rank[module] and dep != module:
                problems.append(f"{os.path.relpath(path, repo)}:{n}: {module} links posewatch::{dep}, a module "
                                f"above it (order: {' → '.join(order)})")
    for module, banned in FORBIDDEN.items():
        if module not in direct:
            continue
        # Breadth-first over the links, remembering through whom each module came in.
        via = {module: None}
        queue = [module]
        while queue:
            m = queue.pop(0)
            for dep in sorted(direct.get(m, {})):
                if dep not in via:
                    via[dep] = m
                    queue.append(dep)
        for dep, why in banned.items():
            if dep in via:
                chain = [dep]
                while via[chain[-1]] is not None:
                    chain.append(via[chain[-1]])
                problems.append(f"src/{module}/CMakeLists.txt: {module} links {dep} "
                                f"({' → '.join(reversed(chain))}): {why}")
    return problems


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repo", default=os.path.abspath(os.path.join(os.path.dirname(__file__), "..")),
                        help="the repository root (default: the one this script is in)")
    args = parser.parse_args(argv)
    problems = check(args.repo)
    for p in problems:
        print(p)
    if problems:
        return 1
    print("check-layering: every include and link goes to a lower layer; "
          + "; ".join(f"{m} links none of {', '.join(sorted(b))}" for m, b in FORBIDDEN.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

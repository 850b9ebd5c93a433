#!/usr/bin/env python3
"""check-doc-paths.py DOC.md... — every file or folder a document names in backticks exists in the repository.

A backticked token is taken for a path when it has a '/' and no placeholder (<...>, *, {...}, $, spaces). It
exists when it is found from the repository root or below one of the roots the documents abbreviate it from
(include/posewatch/, src/, tests/, apps/posewatch/). Prints every missing path with its document and line and
exits 1 when there is one; ctest runs it on docs/ (test docs.paths_exist) so that the documents stay true to the
tree.
"""
import os
import re
import sys

ROOTS = ["", "include", "include/posewatch", "src", "tests", "apps/posewatch", "docs"]
TOKEN = re.compile(r"`([^`\n]+)`")


def is_path(t):
    if "/" not in t or any(c in t for c in "<>*{}$ ()=,;:"):
        return False
    if t.startswith(("http", "/usr", "/proc", "/dev", "/tmp", "../shared", "~", "build/", "build-", "out/")):
        return False
    return re.fullmatch(r"[A-Za-z0-9_.\-/+]+", t) is not None


def main(argv):
    repo = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
    missing = []
    for doc in argv:
        with open(doc, encoding="utf-8") as f:
            for n, line in enumerate(f, start=1):
                for t in TOKEN.findall(line):
                    t = t.strip()
                    if not is_path(t):
                        continue
                    rel = t.rstrip("/")
                    if not any(os.path.exists(os.path.join(repo, root, rel)) for root in ROOTS):
                        missing.append(f"{doc}:{n}: `{t}` does not exist")
    for m in missing:
        print(m)
    if missing:
        return 1
    print(f"check-doc-paths: every path named in {len(argv)} document(s) exists")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

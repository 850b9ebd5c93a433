#!/usr/bin/env python3
"""check-comment-reasons.py [ROOT] — no source file cites an issue number where a reason belongs.

Comments say why, not when (docs/STYLE.md): "(issue #13)" tells a reader who has the tracker what changed once;
the reason tells everyone why the code is as it is. Scans the C++, CMake and Python files of src/, apps/, include/,
python/, tests/, bench/, examples/ and scripts/ for "issue N" / "issue #N" (any case), prints each hit with its
file and line, and exits 1 when there is one; ctest runs it (style.comments_give_reasons).
"""
import os
import re
import sys

FOLDERS = ["src", "apps", "include", "python", "tests", "bench", "examples", "scripts"]
ENDINGS = (".cc", ".h", ".cpp", ".hpp", ".py", ".txt", ".cmake")
ISSUE = re.compile(r"\bissue\s*#?\d+", re.IGNORECASE)
THIS_FILE = os.path.abspath(__file__)


def hits(root):
    for folder in FOLDERS:
        for base, _, files in os.walk(os.path.join(root, folder)):
            for name in sorted(files):
                path = os.path.join(base, name)
                if not name.endswith(ENDINGS) or os.path.abspath(path) == THIS_FILE:
                    continue
                with open(path, encoding="utf-8", errors="replace") as f:
                    for number, line in enumerate(f, 1):
                        if ISSUE.search(line):
                            yield os.path.relpath(path, root), number, line.strip()


def main(argv):
    root = os.path.abspath(argv[0] if argv else os.path.join(os.path.dirname(__file__), ".."))
    found = list(hits(root))
    for path, number, line in found:
        print(f"{path}:{number}: cites an issue number; say the reason instead: {line}")
    if found:
        return 1
    print("check-comment-reasons: no issue numbers in the sources")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

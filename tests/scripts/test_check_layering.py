"""check-layering.py on small trees made for each case: a clean tree passes; an upward include (public or private),
an upward link, a forbidden link through another module, a build order that differs from the document and an
undocumented module each fail, naming the file and what is wrong."""
import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "check-layering.py"
ORDER = ["base", "data", "synth", "monitors", "pipeline"]
DEPS = {"base": [], "data": ["base"], "synth": ["base", "data"], "monitors": ["base"],
        "pipeline": ["data", "monitors"]}


def make_tree(root, order=ORDER, cmake_order=None, deps=None):
    deps = DEPS if deps is None else deps
    (root / "docs").mkdir()
    (root / "docs" / "ARCHITECTURE.md").write_text(
        "# arch\n\nModule order (each depends only on modules to its left):\n`" + " → ".join(order) + "`, then the CLI.\n")
    (root / "CMakeLists.txt").write_text(
        "# Modules in dependency order\nset(POSEWATCH_MODULES " + " ".join(cmake_order or order) + ")\n")
    for m in order:
        (root / "src" / m).mkdir(parents=True)
        (root / "include" / "posewatch" / m).mkdir(parents=True)
        links = " ".join("posewatch::" + d for d in deps[m])
        (root / "src" / m / "CMakeLists.txt").write_text(
            f"# {m}: a module (posewatch::pipeline named in a comment is no link)\n"
            f"posewatch_add_module({m}\n  SOURCES {m}.cc\n  DEPS {links} opencv_core)\n")
        (root / "include" / "posewatch" / m / f"{m}.h").write_text("#pragma once\n#include <vector>\n")
        (root / "src" / m / f"{m}_private.h").write_text("#pragma once\n")
        below = "".join(f'#include "posewatch/{d}/{d}.h"\n' for d in deps[m])
        (root / "src" / m / f"{m}.cc").write_text(f'#include "posewatch/{m}/{m}.h"\n{below}\nint x_{m};\n')
    return root


def run(root):
    return subprocess.run(["/usr/bin/python3", str(SCRIPT), "--repo", str(root)], capture_output=True, text=True)


def test_a_tree_that_follows_the_order_passes(tmp_path):
    r = run(make_tree(tmp_path))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "monitors links none of data, pipeline" in r.stdout


def test_a_public_include_of_a_module_above_fails_naming_file_and_line(tmp_path):
    root = make_tree(tmp_path)
    cc = root / "src" / "data" / "data.cc"
    cc.write_text(cc.read_text() + '#include "posewatch/pipeline/pipeline.h"\n')
    r = run(root)
    assert r.returncode == 1
    assert "src/data/data.cc:5: data includes posewatch/pipeline/pipeline.h of pipeline, a module above it" in r.stdout


def test_a_private_include_of_a_module_above_fails(tmp_path):
    root = make_tree(tmp_path)
    (root / "include" / "posewatch" / "base" / "base.h").write_text('#pragma once\n#include "synth/synth_private.h"\n')
    r = run(root)
    assert r.returncode == 1
    assert "include/posewatch/base/base.h:2: base includes synth/synth_private.h of synth" in r.stdout


def test_including_a_lower_module_and_system_headers_is_fine(tmp_path):
    root = make_tree(tmp_path)
    cc = root / "src" / "pipeline" / "pipeline.cc"
    cc.write_text(cc.read_text() + '#include "synth/synth_private.h"\n#include <data/not_a_module_header.h>\n')
    assert run(root).returncode == 0


def test_a_link_to_a_module_above_fails_naming_the_cmake_line(tmp_path):
    deps = dict(DEPS, data=["base", "synth"])
    r = run(make_tree(tmp_path, deps=deps))
    assert r.returncode == 1
    assert "src/data/CMakeLists.txt:4: data links posewatch::synth, a module above it" in r.stdout


def test_monitors_linking_data_through_another_module_fails_with_the_chain(tmp_path):
    deps = dict(DEPS, monitors=["base", "synth"])
    r = run(make_tree(tmp_path, deps=deps))
    assert r.returncode == 1
    assert "monitors links data (monitors → synth → data)" in r.stdout
    assert "never reads a dataset" in r.stdout


def test_a_build_order_other_than_the_documents_fails(tmp_path):
    r = run(make_tree(tmp_path, cmake_order=["base", "synth", "data", "monitors", "pipeline"]))
    assert r.returncode == 1
    assert "POSEWATCH_MODULES is base synth data monitors pipeline" in r.stdout


def test_a_module_folder_the_order_does_not_name_fails(tmp_path):
    root = make_tree(tmp_path)
    (root / "src" / "video").mkdir()
    r = run(root)
    assert r.returncode == 1
    assert "src/video: a module that the order in docs/ARCHITECTURE.md does not name" in r.stdout


def test_a_document_without_the_order_fails(tmp_path):
    root = make_tree(tmp_path)
    (root / "docs" / "ARCHITECTURE.md").write_text("# arch\n\nNo order here.\n")
    r = run(root)
    assert r.returncode == 1
    assert "no backticked module order" in r.stdout

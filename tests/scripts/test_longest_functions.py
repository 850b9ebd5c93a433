"""Tests of scripts/longest-functions.py: the scanner finds each kind of definition with its true length, is not
misled by braces in literals, comments, lambdas or initializers, and --check fails exactly when it should."""
import importlib.util
import os
import tempfile

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "..", "..", "scripts", "longest-functions.py")
spec = importlib.util.spec_from_file_location("longest_functions", SCRIPT)
lf = importlib.util.module_from_spec(spec)
spec.loader.exec_module(lf)


def body(n):
    """n lines of statements."""
    return "".join(f"  x += {i};\n" for i in range(n))


def by_name(text):
    return {f.name: f for f in lf.scan("t.cc", text)}


def test_a_free_function_is_counted_from_its_name_to_its_closing_brace():
    fns = by_name("namespace posewatch::a {\nint F(int x) {\n" + body(5) + "  return x;\n}\n}  // namespace\n")
    assert set(fns) == {"a::F"}
    assert (fns["a::F"].line, fns["a::F"].lines) == (2, 8)


def test_methods_in_and_out_of_their_class_carry_the_class_name():
    text = ("namespace n {\nclass C : public B {\n public:\n  int Inline() const { return 1; }\n"
            "  struct Options {\n    bool Validate() const;\n  };\n};\n"
            "bool C::Options::Validate() const {\n  return true;\n}\n"
            "C::C(int a) : a_(a), b_{a, 2} {\n  Init();\n}\n}\n")
    fns = by_name(text)
    assert set(fns) == {"n::C::Inline", "n::C::Options::Validate", "n::C::C"}
    assert fns["n::C::C"].lines == 3


def test_braces_in_strings_comments_and_raw_strings_are_not_code():
    text = ('void F() {\n  const char* a = "}}}{";\n  char b = \'}\';\n  // } a comment\n  /* { */\n'
            '  auto c = R"json({"k": }})json";\n}\nvoid G() {\n}\n')
    fns = by_name(text)
    assert set(fns) == {"F", "G"}
    assert fns["F"].lines == 7


def test_lambdas_default_arguments_and_tables_are_not_functions_of_their_own():
    text = ("const int kTable[] = {1, 2,\n 3};\nvoid F(Options o = {}) {\n  auto l = [&](int i) {\n    return i;\n"
            "  };\n  l(1);\n}\nstd::function<void(int)> G() {\n  return [](int) {};\n}\n")
    fns = by_name(text)
    assert set(fns) == {"F", "G"}
    assert fns["F"].lines == 6


def test_operators_templates_and_a_preprocessor_line_with_a_brace():
    text = ("#define OPEN {\ntemplate <typename T>\nbool operator==(const T& a, const T& b) {\n  return a.x == b.x;\n}\n"
            "auto H() -> std::vector<int> {\n  return {};\n}\nint Id::operator()(int v) const noexcept {\n"
            "  return v;\n}\n")
    fns = by_name(text)
    assert set(fns) == {"operator==", "H", "Id::operator()"}


def test_an_unbalanced_file_is_an_error_not_a_silent_pass():
    with pytest.raises(lf.ScanError):
        lf.scan("t.cc", "void F() {\n")


def write_tree(root, rel, text):
    path = os.path.join(root, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write(text)


def run_check(files):
    with tempfile.TemporaryDirectory() as root:
        for rel, text in files.items():
            write_tree(root, rel, text)
        return lf.main(["--check", root])


def test_check_fails_for_a_long_function_without_a_reason(capsys):
    assert run_check({"src/monitors/m.cc": "void Long() {\n" + body(80) + "}\n"}) == 1
    assert "src/monitors/m.cc:1: Long has 82 lines" in capsys.readouterr().out


def test_check_passes_a_function_of_exactly_the_limit():
    assert run_check({"src/monitors/m.cc": "void Fits() {\n" + body(78) + "}\n"}) == 0


def test_check_passes_a_long_function_whose_comment_says_why():
    text = "// Builds the table.\n// Long on purpose: one row a line reads better than a loop.\nvoid T() {\n" + body(90) + "}\n"
    assert run_check({"apps/posewatch/commands/t_command.cc": text}) == 0


def test_a_reason_comment_with_no_reason_does_not_count():
    text = "// Long on purpose:\nvoid T() {\n" + body(90) + "}\n"
    assert run_check({"src/io/t.cc": text}) == 1


def test_the_allow_list_passes_the_functions_it_names_and_no_other(monkeypatch):
    # An allow-list of its own: the real one shrinks as functions are split, and may end up empty.
    monkeypatch.setattr(lf, "ALLOWED", ["eval::CalibrateThreshold"])
    named = "namespace posewatch::eval {\nvoid CalibrateThreshold() {\n" + body(90) + "}\n}\n"
    other = "namespace posewatch::eval {\nvoid Other() {\n" + body(90) + "}\n}\n"
    assert run_check({"src/eval/thresholds.cc": named}) == 0
    assert run_check({"src/eval/thresholds.cc": other}) == 1


def test_check_fails_for_a_file_it_cannot_balance(capsys):
    assert run_check({"src/io/broken.cc": "void F() {\n"}) == 1
    assert "src/io/broken.cc" in capsys.readouterr().out


def test_the_table_lists_each_module_longest_first(capsys):
    with tempfile.TemporaryDirectory() as root:
        write_tree(root, "src/io/a.cc", "void Short() {\n}\nvoid Longer() {\n" + body(3) + "}\n")
        write_tree(root, "apps/posewatch/main.cc", "int main() {\n}\n")
        assert lf.main(["--top", "5", root]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2:] == ["| apps | `main` | apps/posewatch/main.cc:1 | 2 |",
                       "| src/io | `Longer` | src/io/a.cc:3 | 5 |",
                       "| src/io | `Short` | src/io/a.cc:1 | 2 |"]

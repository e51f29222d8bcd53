"""The docs match the code: every block that docs/generate.py writes, regenerated, equals the
text in the file; every local link of the README and docs/ leads to a file; the README stays a
front door that states the two commands .ci/run relies on."""
from __future__ import annotations

import importlib.util
import os
import re
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: (named here, not in the test: tests/conftest.py marks a test whose source names it "twin")
TWIN_DEPENDENCY = "mujoco"


def _generate():
    spec = importlib.util.spec_from_file_location("omms_docs_generate",
                                                  os.path.join(ROOT, "docs", "generate.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # (its dataclass looks its module up there)
    spec.loader.exec_module(mod)
    return mod


GEN = _generate()


def _param(block):
    marks = []
    if block.runs:
        marks.append(pytest.mark.slow)
    if block.twin:
        marks.append(pytest.mark.twin)
    return pytest.param(block, id=f"{block.path}:{block.name}", marks=marks)


@pytest.mark.parametrize("block", [_param(b) for b in GEN.BLOCKS])
def test_block_matches_what_the_code_gives(block):
    if block.twin:
        pytest.importorskip(TWIN_DEPENDENCY)
    want = GEN.text(block)
    assert GEN.current(block) == want, (
        f"{block.path}: block '{block.name}' is stale; run python docs/generate.py --only "
        f"{block.name}")


def test_every_block_is_in_its_file_once():
    for b in GEN.BLOCKS:
        with open(os.path.join(ROOT, b.path)) as fh:
            text = fh.read()
        assert text.count(f"<!-- docs/generate.py:{b.name} -->") == 1, (b.path, b.name)


def test_check_mode_names_a_stale_block(tmp_path, monkeypatch, capsys):
    """--check fails, naming the block, when a file's block differs from the code's."""
    readme = tmp_path / "README.md"
    with open(os.path.join(ROOT, "README.md")) as fh:
        readme.write_text(fh.read().replace("| `omms run` |", "| `omms runs` |"))
    monkeypatch.setattr(GEN, "ROOT", str(tmp_path))
    assert GEN.main(["--check", "--only", "commands"]) == 1
    assert "block 'commands' no longer matches" in capsys.readouterr().err
    assert GEN.main(["--only", "commands"]) == 0          # and writing it repairs it
    assert GEN.main(["--check", "--only", "commands"]) == 0


def _markdown_files():
    yield os.path.join(ROOT, "README.md")
    for f in sorted(os.listdir(os.path.join(ROOT, "docs"))):
        if f.endswith(".md"):
            yield os.path.join(ROOT, "docs", f)


@pytest.mark.parametrize("path", list(_markdown_files()), ids=os.path.basename)
def test_local_links_lead_to_files(path):
    with open(path) as fh:
        text = fh.read()
    missing = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        file = target.split("#")[0]
        if not os.path.exists(os.path.join(os.path.dirname(path), file)):
            missing.append(target)
    assert not missing, f"{os.path.relpath(path, ROOT)} links to missing {missing}"


def test_readme_is_a_front_door():
    with open(os.path.join(ROOT, "README.md")) as fh:
        text = fh.read()
    assert len(text.splitlines()) <= 150
    assert "pip install -e . && omms run" in text
    assert 'pip install -e ".[test]" && python -m pytest' in text
    with open(os.path.join(ROOT, ".ci", "run")) as fh:
        ci = fh.read()
    # .ci/run runs exactly the README's test command (after installing the test extra).
    assert ci.rstrip().splitlines()[-1].strip() == "python3 -m pytest"
    assert '-e ".[test]"' in ci

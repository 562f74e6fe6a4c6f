"""Docs that cannot rot: every file path, config, CLI command and option, Python name and config
key that the README and docs/ name exists; the site builds with ``mkdocs build --strict``; and
the import rules of docs/architecture.md hold."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TOP = ("configs/", "experiments/", "jaxgrasp/", "docs/", "tests/", "notebooks/", ".ci/")


def _text(page: Path) -> str:
    return page.read_text()


def _code_spans(text: str) -> list[str]:
    """Inline code spans and the lines of fenced code blocks."""
    blocks = re.findall(r"```[a-z]*\n(.*?)```", text, re.S)
    inline = re.findall(r"`([^`\n]+)`", re.sub(r"```.*?```", "", text, flags=re.S))
    return inline + [line for b in blocks for line in b.splitlines()]


def _placeholder(s: str) -> bool:
    return any(t in s for t in ("<", "DIR", "OUT", "*", "FILE", "WHEELS", "..."))


def test_named_paths_exist():
    total = 0
    for page in PAGES:
        named = _named_paths(page)
        total += len(named)
        missing = sorted(p for p in named if not (ROOT / p).exists())
        assert not missing, f"{page.name} names paths that do not exist: {missing}"
    assert total > 40, "too few paths found: the extraction is broken"


def _named_paths(page: Path) -> set[str]:
    text = _text(page)
    named = set()
    for span in _code_spans(text):
        for tok in re.split(r"[\s=(),:;'\"]+", span):
            tok = tok.rstrip(".")
            if tok.startswith(TOP) and not _placeholder(tok):
                named.add(tok)
    # markdown links to files of the repository (relative to the page)
    for target in re.findall(r"\]\(([^)#\s]+)", text):
        if not target.startswith("http"):
            named.add(str((page.parent / target).resolve().relative_to(ROOT)))
    return named


def _jaxgrasp_commands(text: str) -> list[list[str]]:
    out = []
    for span in _code_spans(text):
        for m in re.finditer(r"(?:\.venv/bin/)?jaxgrasp ((?:reproduce|bench|info)\b[^#|&]*)", span):
            cmd = m.group(1).strip()
            if "..." in cmd:
                continue
            out.append(shlex.split(cmd))
    return out


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_named_commands_parse(page):
    """Each ``jaxgrasp ...`` command parses with the real CLI parser (subcommands, options and
    their values), and a reproduction's ``--set`` keys are keys of its config."""
    from jaxgrasp import cli
    from jaxgrasp import config as config_lib
    from jaxgrasp.experiments import CONFIG_DIR, REPRODUCTIONS

    parser = cli.build_parser()
    for argv in _jaxgrasp_commands(_text(page)):
        try:
            args = parser.parse_args(argv)
        except SystemExit:
            pytest.fail(f"{page.name}: `jaxgrasp {shlex.join(argv)}` does not parse")
        if args.command == "reproduce" and args.name:
            assert args.name in REPRODUCTIONS, argv
            module_name, cfg_file, _ = REPRODUCTIONS[args.name]
            module = importlib.import_module(module_name)
            path = args.config or str(CONFIG_DIR / cfg_file)
            if not _placeholder(path):
                config_lib.load(path, module.Config, args.set or [])  # unknown keys raise


def test_named_python_names_and_config_keys_exist():
    """``jg.X``, ``jaxgrasp.X.Y`` and the short ``pick_place.X`` / ``clutter.X`` names resolve;
    ``world.X`` / ``cell.X`` are fields of the action-learning world and cell settings."""
    from jaxgrasp.sim import clutter, pick_place

    prefixes = {
        "jg.": "jaxgrasp.",
        "jaxgrasp.": "jaxgrasp.",
        "pick_place.": "jaxgrasp.sim.pick_place.",
        "clutter.": "jaxgrasp.sim.clutter.",
        "ik_mlp.": "jaxgrasp.learning.ik_mlp.",
    }
    keys = {
        "world": {f.name for f in dataclasses.fields(pick_place.WorldConfig)},
        "cell": {f.name for f in dataclasses.fields(clutter.CellConfig)},
    }
    checked, bad = 0, []
    for page in PAGES:
        for span in _code_spans(_text(page)):
            for tok in re.findall(r"[A-Za-z_][\w.]*", span):
                tok = tok.rstrip(".")
                head = tok.split(".", 1)[0]
                if head in keys and "." in tok:
                    checked += 1
                    if tok.split(".")[1] not in keys[head]:
                        bad.append(f"{page.name}: {tok}")
                    continue
                for short, full in prefixes.items():
                    if tok.startswith(short) and tok != short.rstrip("."):
                        checked += 1
                        if not _resolves(full + tok[len(short) :]):
                            bad.append(f"{page.name}: {tok}")
                        break
    assert checked > 50, "too few names found: the extraction is broken"
    assert not bad, f"names that do not exist: {bad}"


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if dataclasses.is_dataclass(obj) and attr in {f.name for f in dataclasses.fields(obj)}:
                obj = None  # a field of a settings class
                continue
            if obj is None or not hasattr(obj, attr):
                return obj is None and attr == parts[-1]
            obj = getattr(obj, attr)
        return True
    return False


def test_named_pytest_markers_exist():
    import tomllib

    markers = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]
    names = {m.split(":")[0] for m in markers["ini_options"]["markers"]}
    for page in PAGES:
        for m in re.findall(r"pytest -m (\w+)", _text(page)):
            assert m in names, f"{page.name} names the marker {m!r}; known: {sorted(names)}"


def test_site_builds_strict(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert (tmp_path / "site" / "api" / "index.html").read_text().count("jaxgrasp.") > 50


# --- the import rules of docs/architecture.md ---------------------------------------------------
FORBIDDEN = {
    "jaxgrasp/kinematics": ("mujoco", "cv2", "jaxgrasp.sim", "jaxgrasp.perception",
                            "jaxgrasp.learning", "jaxgrasp.grasp", "jaxgrasp.experiments"),
    "jaxgrasp/robots": ("cv2", "jaxgrasp.sim", "jaxgrasp.perception"),
    "jaxgrasp/perception": ("mujoco", "jaxgrasp.sim", "jaxgrasp.learning", "jaxgrasp.experiments"),
    "jaxgrasp/grasp": ("mujoco", "cv2", "jaxgrasp.sim", "jaxgrasp.perception"),
    "jaxgrasp/learning": ("mujoco", "cv2", "jaxgrasp.sim", "jaxgrasp.experiments"),
    "jaxgrasp/sim": ("jaxgrasp.experiments", "jaxgrasp.cli", "jaxgrasp.bench"),
    "jaxgrasp/io.py": ("jaxgrasp.",),
    "jaxgrasp/stats.py": ("jaxgrasp.",),
    "jaxgrasp/config.py": ("jaxgrasp.",),
    "jaxgrasp/sweep": ("jaxgrasp.cli",),
}  # fmt: skip


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return out


def test_import_rules_of_the_layers():
    bad = []
    for where, forbidden in FORBIDDEN.items():
        base = ROOT / where
        files = [base] if base.suffix == ".py" else sorted(base.rglob("*.py"))
        assert files, where
        for f in files:
            for name in _imports(f):
                if any(name == x or name.startswith(x.rstrip(".") + ".") for x in forbidden):
                    bad.append(f"{f.relative_to(ROOT)} imports {name}")
    assert not bad, bad


def test_no_private_names_imported_across_modules():
    bad = []
    for f in sorted((ROOT / "jaxgrasp").rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("jaxgrasp"):
                bad += [f"{f.relative_to(ROOT)}: {node.module}.{a.name}" for a in node.names
                        if a.name.startswith("_") and a.name != "__version__"]  # fmt: skip
    assert not bad, bad

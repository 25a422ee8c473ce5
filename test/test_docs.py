"""docs/: the generated pages are current; each contract page (scenario, CLI, plan JSON,
result JSON, node parameters) matches the code it documents; README.md links every page."""

from __future__ import annotations

import argparse
import ast
import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

from msgs_py.topics import topic_table

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"


def _generator():
    spec = importlib.util.spec_from_file_location("gen_reference", DOCS / "gen_reference.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_generated_pages_are_current() -> None:
    for page, text in _generator().pages().items():
        assert page.read_text() == text, (
            f"{page} is stale: run .venv/bin/python docs/gen_reference.py"
        )


def test_reference_lists_every_topic_of_the_table() -> None:
    text = (DOCS / "reference.md").read_text()
    for spec in topic_table("chief", ["deputy1", "deputy2"]):
        generic = spec.name.replace("/chief/", "/<sc>/")
        generic = generic.replace("/deputy1/", "/<dep>/").replace("/deputy2/", "/<dep>/")
        assert f"| `{generic}` | `{spec.type_name}` |" in text, spec.name


# The node files, read when the test runs (their parameters change with the nodes).
NODE_FILES = (
    "formation_guidance/guidance_node.py",
    "formation_guidance/viz_node.py",
    "formation_sim/sim_node.py",
    "msgs_py/recorder_node.py",
    "msgs_py/player_node.py",
)


def _declared(path: Path) -> list[str]:
    """NAME of every ``declare(self, "NAME", ...)``, ``declare_parameter("NAME", ...)`` and
    node-local ``param("NAME", ...)`` call."""
    names = []
    for call in ast.walk(ast.parse(path.read_text())):
        if not isinstance(call, ast.Call):
            continue
        f, args = call.func, call.args
        if isinstance(f, ast.Name) and f.id == "declare" and len(args) >= 2:
            arg = args[1]
        elif isinstance(f, ast.Name) and f.id == "param" and args:  # a node-local helper
            arg = args[0]
        elif isinstance(f, ast.Attribute) and f.attr == "declare_parameter" and args:
            arg = args[0]
        else:
            continue
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            names.append(arg.value)
    return names


def test_parameters_page_documents_every_declared_parameter() -> None:
    text = (DOCS / "parameters.md").read_text()
    for module in NODE_FILES:
        names = _declared(REPO / module)
        assert names, module
        for name in names:
            assert f"| `{name}` |" in text, (module, name)


def test_scenario_page_documents_every_key_of_the_table() -> None:
    from formation_guidance.scenario import FORMATIONS, SECTIONS

    text = (DOCS / "scenario.md").read_text()
    for section in (*SECTIONS.values(), *FORMATIONS.values()):
        assert section.path in text, section.path
        for key in section.keys:
            assert f"| `{key.name}` |" in text, (section.path, key.name)
            if key.kind == "refused":  # a recognised key not implemented: the page says why
                assert key.doc in text, (section.path, key.name)
    assert "Why" in text


def _commands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    """(subcommand path, option strings) for every parser under ``formation``."""
    options = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, (*prefix, name))
        elif action.option_strings and action.dest != "help":
            options.extend(action.option_strings)
    yield prefix, options


def test_cli_page_documents_every_subcommand_and_option() -> None:
    from formation_guidance.cli import build_parser

    text = (DOCS / "cli.md").read_text()
    for path, options in _commands(build_parser()):
        if path:
            # A nested subcommand (bag info) is documented in its parent's section.
            assert f"`formation {' '.join(path)}" in text or f"`{path[-1]} " in text, path
        section = text.split(f"## `formation {path[0]}", 1)[1].split("\n## ")[0] if path else text
        for option in options:
            assert f"`{option}" in section, (path, option)


def _documented_fields(page: str) -> set[str]:
    rows = re.findall(r"^\| `([^`]+)` \|", (DOCS / page).read_text(), re.MULTILINE)
    return set(rows)


def _fields(value, prefix: str, names: dict[str, str], opaque: set[str]) -> set[str]:
    """Dotted paths of a JSON value's leaves: list items as ``[]``, spacecraft and zonal
    names by their placeholder, ``opaque`` objects as one field."""
    if prefix in opaque:
        return {prefix}
    if isinstance(value, dict):
        out = set()
        for k, v in value.items():
            k = names.get(k, "<Jn>" if re.fullmatch(r"J\d", k) else k)
            out |= _fields(v, f"{prefix}.{k}" if prefix else k, names, opaque)
        return out
    if isinstance(value, list) and value and isinstance(value[0], dict):
        return set().union(*(_fields(v, prefix + "[]", names, opaque) for v in value))
    return {prefix}


@pytest.fixture(scope="module")
def plan_and_result(tmp_path_factory) -> tuple[dict, dict]:
    from formation_guidance import cli

    out = tmp_path_factory.mktemp("contract")
    plan, result = out / "plan.json", out / "result.json"
    assert cli.main(["plan", "canx45_ato1000_ato500", "-o", str(plan)]) == 0
    assert (
        cli.main(["simulate", "canx45_ato1000_ato500", "--plan", str(plan), "-o", str(result)])
        == 0
    )
    return json.loads(plan.read_text()), json.loads(result.read_text())


def test_plan_json_page_matches_a_written_plan(plan_and_result) -> None:
    plan, _ = plan_and_result
    assert _fields(plan, "", {}, {"extra"}) == _documented_fields("plan_json.md")


def test_result_json_page_matches_a_written_result(plan_and_result) -> None:
    _, result = plan_and_result
    names = {"chief": "<sc>", "deputy1": "<dep>"}
    # final holds every spacecraft (<sc>); the chief has no relative state or errors (<dep>).
    got = {re.sub(r"^final\.<dep>\.", "final.<sc>.", f) for f in _fields(result, "", names, set())}
    assert got == _documented_fields("result_json.md")


def test_method_pages_and_colcon_page_are_linked_from_readme() -> None:
    readme = (REPO / "README.md").read_text()
    for page in (
        "docs/methods/stm.md",
        "docs/methods/lyapunov.md",
        "docs/methods/mean_oe_feedback.md",
        "docs/reference.md",
        "docs/colcon.md",
        "docs/scenario.md",
        "docs/cli.md",
        "docs/plan_json.md",
        "docs/result_json.md",
        "docs/parameters.md",
    ):
        assert (REPO / page).is_file(), page
        assert page in readme, page

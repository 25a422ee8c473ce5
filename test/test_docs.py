"""docs/: the generated reference is current and names every topic of the table; the method
pages and the colcon page exist and are linked from README.md."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from msgs_py.topics import topic_table

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"


def _generator():
    spec = importlib.util.spec_from_file_location("gen_reference", DOCS / "gen_reference.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_reference_page_is_generated_from_the_code() -> None:
    gen = _generator()
    assert (DOCS / "reference.md").read_text() == gen.render(), (
        "docs/reference.md is stale: run .venv/bin/python docs/gen_reference.py"
    )


def test_reference_lists_every_topic_of_the_table() -> None:
    text = (DOCS / "reference.md").read_text()
    for spec in topic_table("chief", ["deputy1", "deputy2"]):
        generic = spec.name.replace("/chief/", "/<sc>/")
        generic = generic.replace("/deputy1/", "/<dep>/").replace("/deputy2/", "/<dep>/")
        assert f"| `{generic}` | `{spec.type_name}` |" in text, spec.name


def test_reference_lists_every_declared_parameter() -> None:
    gen = _generator()
    text = (DOCS / "reference.md").read_text()
    for module in gen.NODES.values():
        params = gen.node_params(REPO / module)
        assert params, module
        for p in params:
            assert f"| `{p.name}` |" in text, (module, p.name)


def test_method_pages_and_colcon_page_are_linked_from_readme() -> None:
    readme = (REPO / "README.md").read_text()
    for page in (
        "docs/methods/stm.md",
        "docs/methods/lyapunov.md",
        "docs/methods/mean_oe_feedback.md",
        "docs/reference.md",
        "docs/colcon.md",
    ):
        assert (REPO / page).is_file(), page
        assert page in readme, page

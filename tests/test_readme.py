"""The README says what the code does: its env card is the env's docstring,
its configuration keys are the engine's, and its Python blocks run.

    python tests/test_readme.py --write    # copies the card into the README
"""

from __future__ import annotations

import importlib.util
import inspect
import re
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
CARD_START = "<!-- The card is the docstring of robocover.CoverageEnv"
CARD_END = "<!-- end of the card -->"
# A block whose first line is "# needs: a, b" runs only where a and b import.
NEEDS = re.compile(r"#\s*needs:\s*(.+)")


def card() -> str:
    import robocover

    return inspect.cleandoc(robocover.CoverageEnv.__doc__)


def split_readme(text: str) -> tuple[str, str, str]:
    """(before the card, the card, from its end marker on)."""
    start = text.index(CARD_START)
    body = text.index("\n", text.index("-->", start)) + 1
    end = text.index(CARD_END, body)
    return text[:body], text[body:end].strip("\n"), text[end:]


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", text, flags=re.MULTILINE | re.DOTALL)


def test_the_card_is_the_env_docstring():
    _, readme_card, _ = split_readme(README.read_text())
    assert readme_card == card(), "run `python tests/test_readme.py --write`"


def test_the_config_keys_are_the_engines():
    from robocover import _core

    _, readme_card, _ = split_readme(README.read_text())
    table = readme_card[readme_card.index("| key | default | domain |") :].split("\n\n")[0]
    keys = re.findall(r"^\| `(\w+)` \|", table, flags=re.MULTILINE)
    assert keys == _core.config_keys()


BLOCKS = python_blocks(README.read_text())


def test_the_readme_has_python_blocks():
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize("code", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_readme_block_runs(code):
    first = code.splitlines()[0]
    needs = NEEDS.fullmatch(first)
    if needs:
        missing = [
            m
            for m in (n.strip() for n in needs.group(1).split(","))
            if not importlib.util.find_spec(m)
        ]
        if missing:
            pytest.skip(f"the block needs {', '.join(missing)}")
    exec(compile(code, str(README), "exec"), {"__name__": "__readme__"})


def write() -> None:
    before, _, after = split_readme(README.read_text())
    README.write_text(before + card() + "\n" + after)


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(__doc__)
    write()

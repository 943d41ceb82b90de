"""The Python examples of the README and of the user guide run as written: every ```python block of
a page, in order, in one namespace, from the repository's root (blocks fenced as ```py are shown, not
run: they need an MPI launch)."""

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAGES = ["README.md", "docs/getting-started.md", "docs/scenes.md", "docs/python.md", "docs/accuracy.md",
         "docs/sweeps.md"]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def test_the_pages_have_python_examples():
    assert all(BLOCK.search((ROOT / page).read_text()) for page in PAGES)


@pytest.mark.parametrize("page", PAGES)
def test_the_python_examples_of_a_page_run(page, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    namespace = {"__name__": "__main__"}
    for n, block in enumerate(BLOCK.findall((ROOT / page).read_text()), 1):
        if "dask.distributed" in block:
            pytest.importorskip("distributed", reason="dask.distributed is not installed")
        try:
            exec(compile(block, f"{page}, python block {n}", "exec"), namespace)
        except Exception as e:
            raise AssertionError(f"{page}, python block {n} failed: {e!r}\n{block}") from e

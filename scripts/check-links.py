#!/usr/bin/env python3
"""Fails on a relative link that points to nothing, in every Markdown file of the repository and
in the Markdown cells of its notebooks.

    scripts/check-links.py            # the files git tracks or would track (not the ignored ones)
    scripts/check-links.py FILE...    # these files
    scripts/check-links.py --self-test

A link is `[text](target)`, `![alt](target)`, `[label]: target`, or an HTML `href`/`src`
attribute. A target with a scheme (https:, mailto:) is left alone; any other must name an existing
file or directory relative to the file that links it, and its `#anchor`, if any, a heading of the
Markdown file it names (the file itself for a bare `#anchor`), with the anchors GitHub gives
headings: lower case, punctuation dropped, spaces as hyphens, `-1`, `-2`, … on repeats. Code
(fenced blocks and `inline` spans) is not read. Prints one line per broken link, `FILE:LINE:
target: why`, and exits 1 if there is any.
"""

import json
import pathlib
import re
import subprocess
import sys
import tempfile
import urllib.parse

INLINE = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^()\s>]*(?:\([^()\s]*\)[^()\s>]*)*)>?(?:\s+\"[^\"]*\")?\s*\)")
DEFINITION = re.compile(r"""^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?\s*(?:"[^"]*"|'[^']*'|\([^)]*\))?\s*$""")
HTML = re.compile(r"""(?:href|src)\s*=\s*["']([^"']+)["']""")
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
FENCE = re.compile(r"^\s{0,3}(`{3,}|~{3,})")
SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")


def lines_of(path):
    """The Markdown text of a file as (line number, line) pairs: a notebook's Markdown cells,
    numbered by cell and line ("cell 3, line 2" becomes 3002)."""
    if path.suffix == ".ipynb":
        cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
        for c, cell in enumerate(cells, 1):
            if cell["cell_type"] == "markdown":
                source = cell["source"]
                text = "".join(source) if isinstance(source, list) else source
                for n, line in enumerate(text.splitlines(), 1):
                    yield c * 1000 + n, line
        return
    yield from enumerate(path.read_text(encoding="utf-8").splitlines(), 1)


def prose(path, code=False):
    """(line number, line) of the lines outside fenced code, with inline code blanked unless `code`."""
    fence = None
    for n, line in lines_of(path):
        m = FENCE.match(line)
        if fence is not None:
            if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence):
                fence = None
            continue
        if m:
            fence = m.group(1)
            continue
        yield n, line if code else re.sub(r"(`+)(?:(?!\1).)+?\1", "", line)


def slug(heading):
    """GitHub's anchor of a heading's text."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links and images: their text
    text = re.sub(r"<[^>]+>", "", text)  # HTML tags
    text = text.replace("`", "").lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path, cache={}):
    """The anchors of a Markdown file's headings."""
    if path not in cache:
        seen = {}
        found = set()
        for _, line in prose(path, code=True):
            m = HEADING.match(line)
            if m:
                base = slug(m.group(2))
                k = seen.get(base, 0)
                seen[base] = k + 1
                found.add(base if k == 0 else f"{base}-{k}")
        cache[path] = found
    return cache[path]


def targets(line):
    yield from INLINE.findall(line)
    m = DEFINITION.match(line)
    if m:
        yield m.group(1)
    yield from HTML.findall(line)


def check(path):
    """The broken links of one file, as messages."""
    broken = []
    for n, line in prose(path):
        for target in targets(line):
            if not target or SCHEME.match(target):
                continue
            where, _, anchor = target.partition("#")
            name = urllib.parse.unquote(where)
            goal = path if not name else (path.parent / name)
            if not goal.exists():
                broken.append(f"{path}:{n}: {target}: no such file")
                continue
            if anchor and goal.is_file() and goal.suffix == ".md" and urllib.parse.unquote(anchor) not in anchors(goal):
                broken.append(f"{path}:{n}: {target}: no heading #{anchor} in {goal}")
            elif anchor and goal.is_file() and goal.suffix not in (".md",):
                # Anchors into other files (line anchors of source files) are not checked.
                pass
    return broken


def tracked():
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "*.md", "*.ipynb"],
        check=True, capture_output=True, text=True,
    ).stdout
    return [pathlib.Path(p) for p in out.splitlines() if pathlib.Path(p).exists()]


def self_test():
    """The checker finds what it should and nothing else."""
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        (d / "sub").mkdir()
        (d / "sub" / "b.md").write_text("# Bad input and faults\n## A `code` heading, with (punctuation)\n## Repeat\n## Repeat\n")
        (d / "a.md").write_text(
            "# Top\n[ok](sub/b.md#bad-input-and-faults) [ok](sub/b.md#a-code-heading-with-punctuation)\n"
            "[ok](sub/b.md#repeat-1) [ok](#top) [ok](https://example.org/x) ![ok](sub/)\n"
            "[missing](sub/c.md) [anchor](sub/b.md#nothing) [self](#nowhere)\n"
            "`[in code](nowhere.md)`\n```\n[in a fence](nowhere.md)\n```\n[label]: gone.md\n<img src=\"gone.png\">\n"
        )
        notebook = {"cells": [{"cell_type": "markdown", "source": ["[nb](sub/b.md#repeat)\n", "[nb bad](x.md)"]},
                              {"cell_type": "code", "source": ["'[code](y.md)'"]}]}
        (d / "n.ipynb").write_text(json.dumps(notebook))
        got = [m.split(": ", 1)[1] for m in check(d / "a.md") + check(d / "n.ipynb")]
        want = ["sub/c.md: no such file", f"sub/b.md#nothing: no heading #nothing in {d / 'sub' / 'b.md'}",
                f"#nowhere: no heading #nowhere in {d / 'a.md'}", "gone.md: no such file", "gone.png: no such file",
                "x.md: no such file"]
        if got != want:
            print("check-links: self-test FAILED:\n  got  " + "\n       ".join(got) + "\n  want " + "\n       ".join(want))
            return 1
    print("check-links: self-test passed")
    return 0


def main(args):
    if args == ["--self-test"]:
        return self_test()
    files = [pathlib.Path(a) for a in args] or tracked()
    broken = [m for f in files for m in check(f)]
    for m in broken:
        print(m)
    print(f"check-links: {len(files)} files, {len(broken)} broken links")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

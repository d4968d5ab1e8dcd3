"""Generated documents shared by several tools: each tool owns one marked section of a file.

    <!-- section: NAME -->
    ...what the tool printed...
    <!-- /section: NAME -->

`write_section` replaces the tool's own section and leaves every other one as it was, so
two tools (the hostile-input fuzzer and the radio-link run) can regenerate one page.
"""

from __future__ import annotations

from pathlib import Path


def write_section(path: str | Path, name: str, text: str, title: str = "") -> None:
    """Put text into the section `name` of the markdown file at path (created if missing)."""
    path = Path(path)
    begin, end = f"<!-- section: {name} -->", f"<!-- /section: {name} -->"
    block = f"{begin}\n{text.rstrip()}\n{end}"
    old = path.read_text(encoding="utf-8") if path.exists() else (f"# {title}\n" if title else "")
    if begin in old and end in old:
        head, rest = old.split(begin, 1)
        new = head + block + rest.split(end, 1)[1]
    else:
        new = old.rstrip() + "\n\n" + block + "\n"
    path.write_text(new, encoding="utf-8")

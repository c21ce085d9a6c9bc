#!/usr/bin/env python3
"""Checks the guide and the README against the code, so that what they say stays true:

- every internal link of the built guide (guide/book, `mdbook build guide`) reaches a page
  and, with a `#fragment`, a heading on it; every image it shows exists;
- every relative link of the README reaches a file, and a `guide/src/X.md#fragment` a
  heading of that chapter;
- every repository path the README or a chapter names in backquotes (`src/…`, `tests/…`,
  `experiments/…`, `scripts/…`, …) exists;
- every ```toml,check block is an experiment that `eventmimo check` accepts;
- the columns the experiment file's reference gives for a sweep's CSV and the trajectory
  are those `eventmimo reproduce` writes;
- the README's figure is the one `eventmimo reproduce` draws, byte for byte.

    scripts/check-guide.py BIN        (BIN: the eventmimo binary, e.g. target/release/eventmimo)
    scripts/check-guide.py --python-blocks DIR
                                      writes every ```python block of the README and the
                                      guide into DIR, one file each, for scripts/test-python.sh

Exits 1 naming each failure.
"""

import re
import subprocess
import sys
import tempfile
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

ROOT = Path(__file__).resolve().parent.parent
GUIDE = ROOT / "guide"
BOOK = GUIDE / "book"
# Folders of the repository whose paths the documents name.
TOP = ("src", "tests", "scripts", "experiments", "benches", "examples", "python", "data",
       "guide", ".ci", ".cargo")
FIGURE = "guide/src/images/fig3a_snr_deviation.png"


class Page(HTMLParser):
    """The ids, links and images of one HTML page."""

    def __init__(self):
        super().__init__()
        self.ids, self.links, self.images = set(), [], []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if tag == "a" and attrs.get("href"):
            self.links.append(attrs["href"])
        if tag == "img" and attrs.get("src"):
            self.images.append(attrs["src"])


def parse(path):
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def documents():
    return [ROOT / "README.md", *sorted((GUIDE / "src").glob("*.md"))]


def blocks(text, info):
    """The bodies of the fenced blocks whose info string is `info`."""
    return re.findall(r"^```" + re.escape(info) + r"\n(.*?)^```", text, re.S | re.M)


def check_book(failures):
    pages = {p: parse(p) for p in BOOK.glob("*.html")}
    if not pages:
        failures.append(f"{BOOK}: no pages; run `mdbook build guide` first")
    for path, page in pages.items():
        if path.name in ("print.html", "toc.html", "404.html"):
            continue  # whole-book views that mdBook generates from the pages checked here
        for href in page.links:
            url = urlsplit(href)
            if url.scheme or href.startswith("//"):
                continue
            target = path if not url.path else (path.parent / unquote(url.path)).resolve()
            if not target.exists():
                failures.append(f"guide {path.name}: link {href}: no such page")
            elif url.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else parse(target).ids
                if unquote(url.fragment) not in ids:
                    failures.append(f"guide {path.name}: link {href}: no such heading")
        if "{{#" in path.read_text(encoding="utf-8"):
            failures.append(f"guide {path.name}: an mdBook include or link left unresolved")
        for src in page.images:
            if not urlsplit(src).scheme and not (path.parent / unquote(src)).exists():
                failures.append(f"guide {path.name}: image {src}: no such file")


def check_readme(failures):
    readme = ROOT / "README.md"
    for target in re.findall(r"\]\(([^)\s]+)\)", readme.read_text(encoding="utf-8")):
        url = urlsplit(target)
        if url.scheme:
            continue
        if not (ROOT / url.path).exists():
            failures.append(f"README.md: link {target}: no such file")
        elif url.fragment and url.path.startswith("guide/src/") and url.path.endswith(".md"):
            page = BOOK / (Path(url.path).stem + ".html")
            if not page.exists() or url.fragment not in parse(page).ids:
                failures.append(f"README.md: link {target}: no such heading in the guide")


def check_paths(failures):
    for doc in documents():
        text = doc.read_text(encoding="utf-8")
        for span in re.findall(r"`([^`\n]+)`", text):
            token = span.split()[0].rstrip(":,;") if span.split() else ""
            if not token.startswith(tuple(p + "/" for p in TOP)):
                continue
            if any(c in token for c in "*{}<>$") or re.search(r"[A-Z]{2,}|my_", token):
                continue  # a pattern or a placeholder, not a path
            if not (ROOT / token).exists():
                failures.append(f"{doc.relative_to(ROOT)}: names `{token}`, which does not exist")


def check_experiments(binary, failures):
    with tempfile.TemporaryDirectory() as tmp:
        for doc in documents():
            for i, body in enumerate(blocks(doc.read_text(encoding="utf-8"), "toml,check")):
                path = Path(tmp) / f"{doc.stem}-{i}.toml"
                path.write_text(body)
                run = subprocess.run([binary, "check", str(path)], capture_output=True, text=True)
                if run.returncode != 0:
                    failures.append(f"{doc.relative_to(ROOT)}: toml block {i + 1}: "
                                    f"eventmimo check refuses it: {run.stderr.strip()}")
        out = Path(tmp) / "reproduce"
        subprocess.run([binary, "reproduce", "--out", str(out)], check=True,
                       capture_output=True)
        # The CSV headers the reference documents are the ones `reproduce` writes.
        reference = (GUIDE / "src/experiment-file.md").read_text(encoding="utf-8")
        for csv in ("snr_sweep.csv", "trajectory.csv"):
            header = (out / csv).read_text().splitlines()[0]
            if f"`{header}`" not in reference:
                failures.append(f"guide/src/experiment-file.md: does not give {csv}'s columns "
                                f"as `reproduce` writes them: `{header}`")
        drawn = out / Path(FIGURE).name
        if drawn.read_bytes() != (ROOT / FIGURE).read_bytes():
            failures.append(f"{FIGURE} is not the figure `reproduce` draws; copy {drawn.name} "
                            "from a fresh `eventmimo reproduce`")


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--python-blocks":
        out = Path(sys.argv[2])
        out.mkdir(parents=True, exist_ok=True)
        count = 0
        for doc in documents():
            for i, body in enumerate(blocks(doc.read_text(encoding="utf-8"), "python")):
                (out / f"{doc.stem}_{i + 1}.py").write_text(body)
                count += 1
        print(count)
        return
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    failures = []
    check_book(failures)
    check_readme(failures)
    check_paths(failures)
    check_experiments(sys.argv[1], failures)
    for failure in failures:
        print(f"check-guide: {failure}", file=sys.stderr)
    if failures:
        sys.exit(1)
    print("check-guide: every link, path, experiment block and the README's figure hold")


if __name__ == "__main__":
    main()

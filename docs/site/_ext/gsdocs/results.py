"""The results pages: one per committed study's README, and their reports copied into the site."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from .common import GENERATED, NOTE, _cell

#: the committed studies with a README under docs/results/, in the order the Results page lists them
STUDIES = (
    "small",
    "small-fast",
    "medium",
    "large",
    "ensembles",
    "riverbed-conventions",
    "friction-pilot",
)
#: what each study folder is, one line (the Results page's table)
STUDY_TITLES = {
    "small": "The small-scale reproduction (3288 runs, the spec's settings)",
    "small-fast": "The small-scale reproduction with the fast settings",
    "medium": "The medium-scale reproduction (42 570 runs, the fast settings)",
    "ensembles": "The larger time step validated as ensembles",
    "riverbed-conventions": "The riverbed's critical Sigma' under each reading of the paper",
    "friction-pilot": "A pilot study of frictional grains",
}
#: sections of the README before the docs site, which the results folders' READMEs cite by title: where
#: they are now
README_SECTIONS = {
    "The riverbed's critical Sigma'": "../guide/geometries.md",
    "Departures from the spec": "departures.md",
    "The larger time step as ensembles": "../guide/fast-settings.md",
}
#: the files of a study folder that the site copies (the run tables and stores stay in the repository)
REPORT_FILES = ("index.html", "report.md")
REPORT_DIRS = ("figures", "tables")


def _shift_headings(text: str, by: int) -> str:
    out, fence = [], False
    for line in text.splitlines():
        if line.startswith("```"):
            fence = not fence
        if not fence and re.match(r"#{1,5} ", line):
            line = "#" * by + line
        out.append(line)
    return "\n".join(out)


def results_page(results: Path, study: str) -> str:
    folder = results / study
    readme = (folder / "README.md").read_text(encoding="utf-8")

    def link(m):
        text, target = m.group(1), m.group(2)
        if re.match(r"[a-z]+://|#", target):
            return m.group(0)
        rel = target.rstrip("/")
        if rel.startswith("../"):  # another study folder
            other = rel[3:].split("/")[0]
            if other in STUDIES:
                return f"[{text}]({other}.md)"
        return f"{text} (`docs/results/{study}/{target}`)"

    body = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", link, readme)
    # "the README's ..." names a section that is now a page of this site
    for title, page in README_SECTIONS.items():
        body = re.sub(rf'"{re.escape(title)}"', f'"[{title}]({page})"', body)
    body = _shift_headings(body, 1)
    lines = [GENERATED, f"# {_title(results, study)}", ""]
    where = report_folder(results, study)
    present = [f for f in REPORT_FILES if where is not None and (where / f).exists()]
    if present:
        links = " and ".join(
            f'<a href="../reports/{study}/{f}">{"the report (HTML)" if f.endswith(".html") else f}</a>'
            for f in present
        )
        lines += [
            f"The committed report: {links}; its figures and tables are in `docs/results/{study}/`.",
            "",
        ]
    files = sorted(p.name for p in folder.iterdir() if p.name != "README.md")
    lines += [
        (
            f"The folder `docs/results/{study}/` holds: {', '.join(f'`{f}`' for f in files)}. "
            "Its README follows."
        ),
        "",
        body,
        "",
    ]
    return "\n".join(lines)


def studies(results: Path) -> list[str]:
    """The study folders of docs/results with a README: STUDIES' order first, then any other, by name."""
    found = {p.parent.name for p in results.glob("*/README.md")}
    return [s for s in STUDIES if s in found] + sorted(found - set(STUDIES))


def _title(results: Path, study: str) -> str:
    if study in STUDY_TITLES:
        return STUDY_TITLES[study]
    first = (results / study / "README.md").read_text(encoding="utf-8").splitlines()[:1]
    return first[0].lstrip("# ").strip() if first and first[0].startswith("#") else study


def studies_include(results: Path) -> str:
    """The Results page's table of studies and their toctree (included by results/index.md)."""
    lines = [f"% {NOTE}", "", "| study | what | report |", "|---|---|---|"]
    for study in studies(results):
        report = (
            f'<a href="../reports/{study}/index.html">HTML</a>'
            if (results / study / "index.html").exists()
            else ""
        )
        lines.append(f"| [{study}]({study}.md) | {_cell(_title(results, study))} | {report} |")
    lines += ["", "```{toctree}", ":maxdepth: 1", ":hidden:", "", *studies(results), "```", ""]
    return "\n".join(lines)


def report_folder(results: Path, study: str) -> Path | None:
    """Where a study's report is: its folder, or its ``report/`` (a study that grows keeps it apart)."""
    for folder in (results / study, results / study / "report"):
        if (folder / "index.html").exists():
            return folder
    return None


def copy_reports(results: Path, dest: Path) -> None:
    for study in studies(results):
        folder = report_folder(results, study)
        if folder is None:
            continue
        out = dest / "reports" / study
        out.mkdir(parents=True, exist_ok=True)
        for f in REPORT_FILES:
            if (folder / f).exists():
                shutil.copy2(folder / f, out / f)
        for d in REPORT_DIRS:
            if (folder / d).is_dir():
                shutil.copytree(folder / d, out / d, dirs_exist_ok=True)

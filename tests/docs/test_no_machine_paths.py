"""No committed result names the machine it was made on: every report, table, figure and archive under
docs/results/ (and the pictures under docs/images/ and docs/img/) is searched for an absolute path
(/work/, /home/, /tmp/, /root/, /Users/, ..., C:\\...), inside compressed tables, tar archives, the SQLite
stores and .npz packings they hold, too. The search is first shown to find a path in each kind of file.
"""

from __future__ import annotations

import gzip
import io
import re
import sqlite3
import tarfile
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"
ROOTS = [DOCS / "results", DOCS / "images", DOCS / "img"]

#: the top folders of machine paths (Linux, macOS, cluster scratch) and a Windows drive
_UNIX = rb"(?<![\w.~-])/(?:work|home|tmp|root|Users|scratch|mnt|private|var/folders|opt/[\w.-]+/runs)/"
UNIX_PATH = re.compile(_UNIX)
ANY_PATH = re.compile(_UNIX + rb"|(?<![\w\\])[A-Za-z]:\\\\?[\w.-]")
TEXT = {".md", ".html", ".csv", ".json", ".toml", ".txt", ".svg", ".tex", ".py", ".sh", ".yaml", ".yml"}


#: a fast first look: a file with none of these cannot hold a match
_TOKENS = (b"/work/", b"/home/", b"/tmp/", b"/root/", b"/Users/", b"/scratch/", b"/mnt/", b"/private/",
           b"/var/folders/", b"/opt/", b":\\")  # fmt: skip


def _hits(name: str, data: bytes, pattern=ANY_PATH) -> list[str]:
    if not any(t in data for t in _TOKENS):
        return []
    out = []
    for m in pattern.finditer(data):
        context = data[max(0, m.start() - 40) : m.end() + 40].decode("utf-8", "replace")
        out.append(f"{name}: ...{context!r}...")
    return out


def _sqlite(name: str, data: bytes) -> list[str]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "store.sqlite"
        path.write_bytes(data)
        con = sqlite3.connect(path)
        try:
            out = []
            tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
            for table in tables:
                cols = [r[1] for r in con.execute(f'PRAGMA table_info("{table}")')]
                for col in cols:  # every text and blob of the column, as one text
                    (text,) = con.execute(
                        f'SELECT group_concat(CAST("{col}" AS TEXT), char(10)) FROM "{table}" '
                        f"WHERE typeof(\"{col}\") IN ('text', 'blob')"
                    ).fetchone()
                    if text:
                        out += _hits(f"{name} [{table}.{col}]", text.encode("utf-8", "replace"))
            return out
        finally:
            con.close()


def _npz(name: str, data: bytes) -> list[str]:
    """The text arrays of a packing (its metadata): numbers cannot hold a path."""
    out = []
    fmt = np.lib.format
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        for member in z.namelist():
            with z.open(member) as fh:  # the header first: only text arrays are read whole
                version = fmt.read_magic(fh)
                read_header = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
                _, _, dtype = read_header(fh)
                if dtype.kind not in "US":
                    continue
            with z.open(member) as fh:
                arr = fmt.read_array(fh, allow_pickle=False)
            text = "\n".join(str(v) for v in arr.ravel())
            out += _hits(f"{name}::{member.removesuffix('.npy')}", text.encode("utf-8"))
    return out


def scan_file(name: str, data: bytes) -> list[str]:
    """The machine paths in one file's content (``name`` says what kind of file it is)."""
    lower = name.lower()
    if lower.endswith((".tar.gz", ".tgz", ".tar")):
        out = []
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            for m in tar.getmembers():
                out += _hits(f"{name} (member name)", m.name.encode())
                if m.isfile():
                    out += scan_file(f"{name}::{m.name}", tar.extractfile(m).read())
        return out
    if lower.endswith(".gz"):
        return scan_file(f"{name} (gunzipped)", gzip.decompress(data))
    if lower.endswith((".sqlite", ".db")):
        return _sqlite(name, data)
    if lower.endswith(".npz"):
        return _npz(name, data)
    suffix = Path(lower).suffix
    # a binary (PNG, PDF) is searched for the Unix folders only: a drive letter's two bytes occur by chance
    return _hits(name, data, ANY_PATH if suffix in TEXT else UNIX_PATH)


def scan(roots) -> list[str]:
    out = []
    for root in roots:
        for path in sorted(Path(root).rglob("*")):
            if path.is_file():
                out += scan_file(str(path.relative_to(root.parent)), path.read_bytes())
    return out


def test_the_search_finds_a_machine_path_in_each_kind_of_file(tmp_path):
    d = tmp_path / "results"
    d.mkdir()
    (d / "report.md").write_text("- **Command**: `grainshear reproduce --out /work/main/runs/small`\n")
    (d / "ok.md").write_text("relative: runs/small, DIR/report, a ratio 1/2, https://example.org/home/x\n")
    (d / "win.csv").write_text("path\nC:\\Users\\me\\runs\n")
    (d / "table.csv.gz").write_bytes(gzip.compress(b"out\n/home/someone/runs/x\n"))
    store = tmp_path / "sweep.sqlite"
    con = sqlite3.connect(store)
    con.execute("CREATE TABLE results (traceback TEXT)")
    con.execute("INSERT INTO results VALUES ('File \"/root/src/grainshear/x.py\", line 1')")
    con.commit()
    con.close()
    packing = io.BytesIO()
    np.savez(packing, meta=np.array('{"source": "/tmp/gs-abc/initial.npz"}'))
    with tarfile.open(d / "sweeps.tar.gz", "w:gz") as tar:
        tar.add(store, arcname="a/sweep.sqlite")
        info = tarfile.TarInfo("a/packings/p.npz")
        info.size = len(packing.getvalue())
        tar.addfile(info, io.BytesIO(packing.getvalue()))
    found = scan([d])
    assert {f.split(":")[0].split(" ")[0] for f in found} == {
        "results/report.md",
        "results/win.csv",
        "results/table.csv.gz",
        "results/sweeps.tar.gz",
    }, found
    assert any("sweep.sqlite [results.traceback]" in f for f in found)
    assert any("p.npz::meta" in f for f in found)


@pytest.mark.parametrize("root", ROOTS, ids=lambda p: p.name)
def test_no_committed_result_names_a_machine_path(root):
    if not root.exists():
        pytest.skip(f"{root.name} is not in this checkout")
    found = scan([root])
    assert found == [], "\n".join(found[:30])

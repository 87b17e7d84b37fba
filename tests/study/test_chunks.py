"""A committed study grows by chunks (issue 28): `grainshear export DIR --chunks FOLDER` writes the runs no
chunk holds yet as the next part, never rewriting one; a fresh directory merged from the chunks and swept
further chunks only its new runs, not the runs it was merged from, nor those of another study's run table it
started from; merging the chunks gives back every run. Real sweeps (L = 5) on a real Dask cluster."""

import os
import pathlib

import pandas as pd

from grainshear.cli import main
from grainshear.study.chunks import chunk_files, write_chunk
from grainshear.study.merge import merge
from grainshear.sweep import load_results, run_sweep

from .conftest import study_file


def _study(tmp_path, name, **kw):
    return study_file(tmp_path, name, L=(5,), sigma=(0.05, 0.15), **kw)


def _ids(path) -> set:
    return set(pd.read_csv(path).task_id.astype(str))


def test_chunks_grow_by_new_parts_and_merge_back(tmp_path, cluster, capsys):
    addr = cluster.scheduler_address
    first, folder = tmp_path / "first", tmp_path / "runs"
    run_sweep(_study(tmp_path, "two", runs=2), first, scheduler=addr)
    assert main(["export", str(first), "--chunks", str(folder)]) == 0
    (p1,) = chunk_files(folder)
    assert os.path.basename(p1) == "part-0001.csv.gz" and len(_ids(p1)) == 4
    before = pathlib.Path(p1).read_bytes()
    assert write_chunk(first, folder) == (None, 0)  # nothing new: no empty chunk, nothing rewritten

    # a later session: a fresh directory merged from the chunks, swept further, chunked again
    later = tmp_path / "later"
    merge(later, [folder])
    run_sweep(_study(tmp_path, "four", runs=4), later, scheduler=addr)
    path, n = write_chunk(later, folder)
    assert os.path.basename(path) == "part-0002.csv.gz" and n == 4
    assert pathlib.Path(p1).read_bytes() == before
    assert not (_ids(p1) & _ids(path))

    # the chunks merged into a third directory are every run, with the values of the sweeps
    again = tmp_path / "again"
    merge(again, [folder])
    got = load_results(again).set_index("task_id").sort_index().gamma_ms
    want = load_results(later).set_index("task_id").sort_index().gamma_ms
    assert len(got) == 8 and got.equals(want)


def test_runs_merged_from_a_run_table_are_not_chunked_again(tmp_path, cluster):
    addr = cluster.scheduler_address
    base = tmp_path / "base"
    run_sweep(_study(tmp_path, "two", runs=2), base, scheduler=addr)
    table = tmp_path / "committed.csv.gz"  # another study's committed runs, which this one starts from
    assert main(["export", str(base), "-o", str(table)]) == 0
    grown = tmp_path / "grown"
    merge(grown, [table])
    run_sweep(_study(tmp_path, "three", runs=3), grown, scheduler=addr)
    path, n = write_chunk(grown, tmp_path / "runs")
    assert n == 2 and not (_ids(path) & _ids(table))  # seed 2 at both Sigma: only the runs made here
    # runs merged from another results directory (not a table) are chunked: nothing else holds them
    other = tmp_path / "other"
    merge(other, [grown])
    path, n = write_chunk(other, tmp_path / "other-runs")
    assert n == 2 and _ids(path) == set(load_results(grown).task_id.astype(str)) - _ids(table)

"""run_sweep on a real LocalCluster and a real SQLite file: results equal direct runs bit for bit,
preparations are made once per (L, seed) and reused, re-runs skip what is done and extensions run only what
is new, failed and censored runs are recorded (never dropped), packings are kept when asked."""

import os
import urllib.request
import warnings

import numpy as np
import pytest
import tornado.web
from tornado.httputil import HTTPHeaders, HTTPServerRequest, RequestStartLine

from grainshear.errors import PhysicsWarning, SimulationError
from grainshear.model.state import Packing
from grainshear.params import ShearParams
from grainshear.protocols import prepare_packing, shear_to_ms
from grainshear.sweep import (
    SweepProgress,
    SweepSpec,
    load_preps,
    load_results,
    load_sessions,
    local_cluster,
    run_sweep,
)
from grainshear.sweep.layout import CHECKPOINT_DIR, db_path


def test_values_match_direct_runs_and_preparations_are_shared(tmp_path, write_study, cluster):
    out = tmp_path / "out"
    seen = []
    s = run_sweep(
        write_study(L=(5,), sigma=(0.05, 0.15), runs=2),
        out,
        scheduler=cluster.scheduler_address,
        progress=seen.append,
    )
    assert (s.total, s.executed, s.done, s.failed, s.preps_run, s.preps_reused) == (4, 4, 4, 0, 2, 0)
    df = load_results(out)
    assert len(df) == 4 and set(df.status) == {"ms"} and not df.censored.any() and df.converged.all()
    for row in df.itertuples():
        # the sweep's value is the value of a direct prepare + shear of the same seed, bit for bit
        p = ShearParams(dim=2, L=5, sigma=row.sigma)
        direct = shear_to_ms(prepare_packing(p, row.seed).packing, p, seed=row.seed)
        assert row.gamma_ms == direct.value and row.steps == direct.steps
        assert row.phi_ms == direct.phi_ms and row.version == "0.1.0"
    # both Sigma of one seed start from the same stored Sigma = 0 packing
    assert df.groupby("seed").prep_id.nunique().eq(1).all() and df.prep_id.nunique() == 2
    assert (df.groupby("seed").prepare_steps.nunique() == 1).all()
    preps = load_preps(out)
    assert len(preps) == 2 and set(preps.status) == {"ms"}
    for r in preps.itertuples():
        stored = Packing.from_npz(out / r.packing_file)
        direct = prepare_packing(ShearParams(dim=2, L=5), r.seed).packing
        for name in ("pos", "vel", "diam", "plate_pos", "image"):
            assert np.array_equal(getattr(stored, name), getattr(direct, name))
    # progress: counts only grow, and the last report is final and complete
    assert all(isinstance(p, SweepProgress) for p in seen) and seen[-1].finished
    assert (seen[-1].done, seen[-1].failed, seen[-1].pending, seen[-1].running) == (4, 0, 0, 0)
    assert [p.done for p in seen] == sorted(p.done for p in seen)
    # microstructure columns of the final and of the Sigma = 0 packing, when grainshear.measure exists
    import importlib.util

    if importlib.util.find_spec("grainshear.measure") is not None:
        assert {"z", "sigma_xy", "init_z", "init_sigma_xy"} <= set(df.columns)
        assert df.z.notna().all() and df.init_z.notna().all()


def test_rerun_skips_and_extension_runs_only_the_new(tmp_path, write_study, cluster):
    out = tmp_path / "out"
    addr = cluster.scheduler_address
    first = run_sweep(write_study(L=(5,), sigma=(0.1,), runs=2), out, scheduler=addr)
    assert (first.executed, first.preps_run) == (2, 2)
    before = load_results(out).set_index("task_id")
    again = run_sweep(write_study(L=(5,), sigma=(0.1,), runs=2), out, scheduler=addr)
    assert (again.skipped, again.executed, again.preps_run, again.scheduler) == (2, 0, 0, "")
    # a new Sigma and a new seed: the new Sigma reuses the two stored preparations; the new seed prepares one
    ext = run_sweep(write_study(L=(5,), sigma=(0.1, 0.2), runs=3), out, scheduler=addr)
    assert (ext.total, ext.skipped, ext.executed, ext.preps_run, ext.preps_reused) == (6, 2, 4, 1, 2)
    after = load_results(out).set_index("task_id")
    assert len(after) == 6 and after.index.is_unique
    # the runs of the first sweep are untouched
    assert after.loc[before.index, "finished_at"].equals(before.finished_at)
    assert (after.loc[before.index, "session"] == 1).all()
    sessions = load_sessions(out)
    assert list(sessions.n_submitted) == [2, 0, 4] and list(sessions.outcome) == ["complete"] * 3
    # a run at the new Sigma from a reused preparation equals a direct run
    row = after[(after.sigma == 0.2) & (after.seed == 1)].iloc[0]
    p = ShearParams(dim=2, L=5, sigma=0.2)
    assert row.gamma_ms == shear_to_ms(prepare_packing(p, 1).packing, p, seed=1).value


def test_a_sweep_with_checkpoints_removes_what_killed_saves_left_of_stored_runs(
    tmp_path, write_study, cluster
):
    """A worker stopped mid-save (scancel, SIGKILL) leaves its temporary ``.run-ID.tmpPID.npz``, possibly while
    the sweep runs (after its start has cleared the old ones); once the run's row is stored, the sweep's end
    removes it with the run's checkpoint. The checkpoint of a run not stored is kept."""
    out = tmp_path / "out"
    study = write_study(L=(5,), sigma=(0.1,), runs=1)
    (point,) = SweepSpec.from_toml(study).statepoints()
    ckdir = out / CHECKPOINT_DIR
    left = [f".run-{point.task_id}.tmp999999.npz", f".prep-{point.prep_id}.tmp7.npz"]
    foreign = ["run-0123456789abcdef.npz"]

    planted = []

    def plant(progress):  # a save killed mid-write, by a worker of this sweep, while the sweep runs
        if not planted and not progress.finished:
            planted.append(progress)
            ckdir.mkdir(exist_ok=True)
            for name in left + foreign:
                (ckdir / name).write_bytes(b"half a save")

    s = run_sweep(study, out, scheduler=cluster.scheduler_address, checkpoint_every=10.0, progress=plant)
    assert s.done == 1 and planted
    assert os.listdir(ckdir) == foreign


def test_keep_packings(tmp_path, write_study, cluster):
    out = tmp_path / "out"
    run_sweep(
        write_study(L=(5,), sigma=(0.1,), runs=2, keep_packings=True),
        out,
        scheduler=cluster.scheduler_address,
    )
    df = load_results(out)
    names = sorted(os.listdir(out / "packings" / "final"))
    assert names == sorted(f"{t}.npz" for t in df.task_id)
    for row in df.itertuples():
        pk = Packing.from_npz(out / row.packing_file)
        assert pk.plate_pos[0] == row.plate_final_x and pk.meta["sigma"] == row.sigma


def test_a_run_that_raises_is_recorded_and_the_sweep_goes_on(tmp_path, write_study, cluster):
    """A real numerical failure in the driven stage: a stored Sigma = 0 packing damaged on disk (two grains
    nearly on top of each other), then the study extended to a new Sigma that starts from it."""
    out = tmp_path / "out"
    addr = cluster.scheduler_address
    run_sweep(write_study(L=(5,), sigma=(0.1,), runs=3), out, scheduler=addr)
    preps = load_preps(out).set_index("seed")
    path = out / preps.loc[1, "packing_file"]
    pk = Packing.from_npz(path)
    pk.pos[1] = pk.pos[0] + 0.01  # an overlap far beyond half the contact distance
    pk.to_npz(path)
    s = run_sweep(write_study(L=(5,), sigma=(0.1, 0.2), runs=3), out, scheduler=addr)
    assert (s.executed, s.failed, s.done) == (3, 1, 5)
    df = load_results(out)
    bad = df[df.status == "failed"]
    assert list(bad.seed) == [1] and list(bad.sigma) == [0.2]
    assert "SimulationError" in bad.error.iloc[0] and "overlap" in bad.error.iloc[0]
    assert "Traceback" in bad.traceback.iloc[0] and "shear_to_ms" in bad.traceback.iloc[0]
    assert bad.censored.isna().all() and np.isnan(bad.gamma_ms.iloc[0])
    assert (df[df.status != "failed"].status == "ms").all()
    # failed runs count as finished: a plain re-run skips them; --retry-failed runs them again
    assert run_sweep(write_study(L=(5,), sigma=(0.1, 0.2), runs=3), out, scheduler=addr).executed == 0
    r = run_sweep(write_study(L=(5,), sigma=(0.1, 0.2), runs=3), out, scheduler=addr, retry_failed=True)
    assert (r.executed, r.failed) == (1, 1)  # the damaged packing is still there: it fails again
    assert load_results(out).attempts.max() == 2


def test_failed_and_unconverged_preparations_are_recorded(tmp_path, write_study, cluster):
    """No damping and a too-large time step (dt_factor 0.75, Gamma 0): some seeds blow up while being prepared
    (SimulationError, a real numerical failure), the others reach the step cap without an MS packing. Which
    seed does which is decided here by preparing each one directly (the engine is reproducible by seed)."""
    params = {"dt_factor": 0.75, "Gamma": 0.0, "max_steps_prepare": 30000}
    seeds = range(4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicsWarning)
        expected = {}
        for seed in seeds:
            try:
                prepare_packing(ShearParams(dim=2, L=5, **params), seed)
                expected[seed] = "prepare_cap"  # without damping it cannot reach MS
            except SimulationError:
                expected[seed] = "failed"
        out = tmp_path / "out"
        s = run_sweep(
            write_study(L=(5,), sigma=(0.1, 0.2), runs=4, params=params),
            out,
            scheduler=cluster.scheduler_address,
        )
    n_failed = 2 * sum(v == "failed" for v in expected.values())
    assert n_failed > 0, "no seed blew up: pick a larger dt_factor for this test"
    # prepare_cap runs are finished (done) but no observation: counted apart, never as censored
    assert (s.total, s.executed, s.failed, s.done) == (8, 8, n_failed, 8 - n_failed)
    assert (s.censored, s.prepare_cap) == (0, 8 - n_failed)
    df = load_results(out)
    for row in df.itertuples():
        assert row.status == expected[row.seed]
    failed = df[df.status == "failed"]
    assert failed.error.str.startswith("preparation failed: SimulationError").all()
    assert failed.traceback.str.contains("prepare_packing").all()
    cap = df[df.status == "prepare_cap"]
    assert not cap.censored.any() and not cap.converged.any() and (cap.gamma_ms == 0.0).all()
    assert (cap.prepare_steps == 30000).all()
    preps = load_preps(out).set_index("seed").sort_index()
    assert list(preps.status) == [expected[seed] for seed in seeds]
    assert preps[preps.status == "prepare_cap"].packing_file.notna().all()
    assert preps[preps.status == "failed"].packing_file.isna().all()


def test_local_cluster_listens_on_loopback_only(tmp_path):
    # a cluster with a dashboard first: without bokeh its scheduler adds a page to Dask's routes in place,
    # which must not reach the next scheduler of the process (the CI failure of a fresh clone)
    local_cluster(1, dashboard=True).close()
    c = local_cluster(1)
    try:
        assert c.scheduler_address.startswith("tcp://127.0.0.1:")
        info = c.scheduler_info
        assert all(a.startswith("tcp://127.0.0.1:") for a in info["workers"])
        # the scheduler's HTTP server (health and metrics; no dashboard pages) binds loopback only
        http = c.scheduler.http_server
        hosts = {sock.getsockname()[0] for sock in http._sockets.values()}
        assert hosts == {"127.0.0.1"}
        # no dashboard page is routed: the scheduler's own router answers /status and / with tornado's 404
        # handler (asked in-process: over the network, a busy machine's other clusters made this flaky)
        app = c.scheduler.http_application
        for path in ("/status", "/"):
            line = RequestStartLine("GET", path, "HTTP/1.1")
            request = HTTPServerRequest(start_line=line, headers=HTTPHeaders({"Host": "127.0.0.1"}))
            handler = app.find_handler(request)
            assert issubclass(handler.handler_class, tornado.web.ErrorHandler), path
        port = c.scheduler.http_server.port
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=10) as r:  # health is served
            assert r.read() == b"ok"
    finally:
        c.close()
    assert not os.path.exists(db_path(tmp_path))


def test_bad_arguments(tmp_path, write_study):
    with pytest.raises(ValueError, match="workers"):
        run_sweep(write_study(), tmp_path / "o", workers=0)
    with pytest.raises(ValueError, match="retries"):
        run_sweep(write_study(), tmp_path / "o", retries=-1)
    assert not (tmp_path / "o").exists()


def test_riverbed_reached_by_geometry_name(tmp_path, write_study, cluster):
    out = tmp_path / "out"
    study = write_study(L=(3,), sigma=(0.2, 0.6), runs=2, geometry="riverbed", params={"delta_cap": 20.0})
    s = run_sweep(study, out, scheduler=cluster.scheduler_address)
    assert (s.executed, s.failed, s.preps_run) == (4, 0, 2)
    df = load_results(out)
    assert "delta_ms" in df.columns and "gamma_ms" not in df.columns
    assert set(df.geometry) == {"riverbed"} and set(df.observable) == {"delta_ms"}
    assert df.delta_ms.notna().all() and (df.param_delta_cap == 20.0).all()
    from grainshear.params import params_from_dict

    row = df[(df.sigma == 0.6) & (df.seed == 1)].iloc[0]
    p = params_from_dict({"geometry": "riverbed", "L": 3, "sigma": 0.6, "delta_cap": 20.0})
    direct = shear_to_ms(prepare_packing(p, 1).packing, p, seed=1)
    assert row.delta_ms == direct.value and row.status == direct.status


def test_cpu_time_is_recorded_beside_wall_time_and_older_stores_still_read(tmp_path, write_study, cluster):
    """Every run and preparation records the CPU time of its task (the worker is single-threaded, so it is
    at most its wall time plus the clocks' resolution); a store made before the column existed reads with
    the column missing, and opening it for writing adds it back."""
    import sqlite3

    from grainshear.sweep import layout, load_results
    from grainshear.sweep.results import point_summary, prep_summary
    from grainshear.sweep.store import Store

    out = tmp_path / "o"
    run_sweep(write_study(L=(5,), sigma=(0.1, 0.2), runs=2), out, scheduler=cluster.scheduler_address)
    df = load_results(out)
    assert len(df) == 4 and df.cpu_seconds.notna().all() and (df.cpu_seconds > 0).all()
    assert (df.cpu_seconds <= df.task_seconds + 0.05).all()
    assert df.prepare_cpu_seconds.notna().all()
    pts = point_summary(out)
    assert (pts.cpu_runs == 2).all() and pts.cpu_seconds.sum() == pytest.approx(df.cpu_seconds.sum())
    assert (prep_summary(out).cpu_preps == 2).all()
    db = layout.db_path(out)
    with sqlite3.connect(db) as conn:  # the store as an older version wrote it
        for table in ("results", "preps", "increments"):
            conn.execute(f"ALTER TABLE {table} DROP COLUMN cpu_seconds")
    old = load_results(out)
    assert len(old) == 4 and old.cpu_seconds.isna().all() and old.gamma_ms.equals(df.gamma_ms)
    assert (point_summary(out).cpu_runs == 0).all()
    Store.open(db).close()
    assert "cpu_seconds" in Store.open_readonly(db).columns("results")

"""The replica runner and run files (hcs_tracer.pool, hcs_tracer.store)."""


import numpy as np
import pytest

from hcs_tracer import __version__
from hcs_tracer.pool import replica_seeds, run_replicas
from hcs_tracer.store import RunFile, read_run


def _draws(replica, seed, progress):
    """A replica whose result depends only on its seed (and reports progress)."""
    rng = np.random.default_rng(seed)
    for _ in range(4):
        progress(1)
    return replica, rng.standard_normal(5)


def test_replica_seeds_are_distinct_and_stable():
    s = replica_seeds(7, 16)
    assert len(set(s)) == 16
    assert s == replica_seeds(7, 16)
    assert replica_seeds(7, 4) == s[:4]  # adding replicas never changes earlier ones
    assert replica_seeds(8, 4) != s[:4]
    assert all(0 <= x < 2**63 for x in s)


@pytest.mark.parametrize("bad", [dict(replicas=0), dict(seed=-1), dict(workers=0)])
def test_runner_rejects_bad_arguments(bad):
    kw = dict(replicas=2, seed=1, workers=1) | bad
    with pytest.raises(ValueError):
        run_replicas(_draws, kw.pop("replicas"), kw.pop("seed"), quiet=True, **kw)


def test_results_do_not_depend_on_workers():
    serial = run_replicas(_draws, 5, seed=3, workers=1, quiet=True)
    parallel = run_replicas(_draws, 5, seed=3, workers=2, quiet=True)
    assert [r[0] for r in parallel] == list(range(5))
    for a, b in zip(serial, parallel):
        assert np.array_equal(a[1], b[1])
    # and the replicas are not copies of one another
    assert not np.array_equal(serial[0][1], serial[1][1])


def test_on_result_sees_every_replica():
    seen = {}
    run_replicas(_draws, 3, seed=1, workers=2, quiet=True, on_result=lambda i, r: seen.setdefault(i, r))
    assert sorted(seen) == [0, 1, 2]


def test_run_file_round_trip(tmp_path):
    path = tmp_path / "run.h5"
    params = {"alpha": 0.8, "mass_ratio": 1.0}
    with RunFile(path, method="dsmc", parameters=params, seed=11, units={"length": "l"}) as rf:
        rf.add_replica(0, seed=5, scalars={"temperature_ratio": 0.99})
        rf.set_summary({"ratios": [0.5, float("nan")]})
    out = read_run(path)
    assert out["method"] == "dsmc" and out["seed"] == 11
    assert out["parameters"] == params and out["units"] == {"length": "l"}
    assert out["package_version"] == __version__
    assert out["replicas"] == [{"index": 0, "seed": 5, "scalars": {"temperature_ratio": 0.99},
                                "has_analysis": False, "results": {}}]
    assert out["summary_results"] == {}  # no c_k in this summary: no datasets
    assert out["summary"]["ratios"][0] == 0.5 and np.isnan(out["summary"]["ratios"][1])


def test_interrupted_run_file_keeps_finished_replicas(tmp_path):
    path = tmp_path / "run.h5"
    rf = RunFile(path, method="dsmc", parameters={}, seed=1, units={})
    rf.add_replica(0, seed=1, scalars={"a2": 0.01})
    rf.close()  # no summary: the run was interrupted
    out = read_run(path)
    assert out["summary"] is None and len(out["replicas"]) == 1


def test_read_run_rejects_foreign_files(tmp_path):
    import h5py

    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f.attrs["x"] = 1
    with pytest.raises(ValueError, match="not an hcs-tracer run file"):
        read_run(path)


def test_cli_without_command_shows_help_and_fails(capsys):
    from hcs_tracer.cli import main

    assert main([]) == 2
    assert "usage" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main(["no-such-command"])
    assert exc.value.code == 2

"""`hcs-tracer inspect` on trajectories, collision logs and lookalike files; a run's picture."""

import h5py
import numpy as np
import pytest

from hcs_tracer.cli import main

import strict_json
from test_edmd_io import hdf5_maker, killed_writer, lookalike_files

# 30 real tracer spheres among the 300 of the box
RUN = dict(alpha=0.8, alpha0=0.8, mass_ratio=2.0, size_ratio=1.0, gas_particles=270, tracers=30,
           tracer_model="real", density=0.05, equilibration=2.0, max_lag=4, msd_max_collisions=4)
OPTIONS = ["--alpha", "0.8", "--mass-ratio", "2", "--particles", "300", "--density", "0.05",
           "--tracer-model", "real", "--tracer-fraction", "0.1", "--transient", "2",
           "--max-lag", "4", "--msd-max-collisions", "4", "--tracer-collisions", "600",
           "--replicas", "1", "--seed", "5", "--frame-interval", "2", "--quiet", "--json"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One short EDMD run from the command line: {"trajectory", "log", "output", "summary"}."""
    import io
    from contextlib import redirect_stdout

    d = tmp_path_factory.mktemp("edmd")
    paths = {"trajectory": d / "traj.h5md", "log": d / "log.h5", "output": d / "run.h5"}
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["edmd", *OPTIONS, "--trajectory", str(paths["trajectory"]),
                     "--collision-log", str(paths["log"]), "--output", str(paths["output"])]) == 0
    return paths | {"summary": strict_json.loads(buf.getvalue())}


def inspect_json(capsys, *argv):
    code = main(["inspect", *map(str, argv), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return strict_json.loads(captured.out)


def test_inspect_trajectory(run, capsys):
    from edmd import EDMDParameters
    from edmd.io import read_frames

    p = EDMDParameters(**RUN, tracer_collisions=600)
    t = read_frames(run["trajectory"])
    info = inspect_json(capsys, run["trajectory"])
    assert info["kind"] == "trajectory" and info["complete"] and info["status"] == "complete"
    assert info["frames"] == t.n_frames >= 3 and info["frames_partial"] == 0
    assert info["particles"] == 300 and info["n_tracers"] == p.tracers == 30
    assert info["species"] == [{"name": "gas", "count": 270, "masses": [1.0], "radii": [0.5]},
                               {"name": "tracer", "count": 30, "masses": [2.0], "radii": [0.5]}]
    assert info["box"] == [pytest.approx(p.box_length, rel=1e-12)] * 3
    assert info["box_over_critical_length"] == pytest.approx(p.box_length / p.critical_length,
                                                             rel=1e-12)
    assert info["md_time"] == [t.time[0], t.time[-1]]
    assert info["physical_time"] == [t.physical_time[0], t.physical_time[-1]]
    assert info["parameters"]["mass_ratio"] == 2.0 and info["package_version"]
    assert "length" in info["units"] and "physical_time" in info["units"]
    assert main(["inspect", str(run["trajectory"])]) == 0
    text = capsys.readouterr().out
    assert "H5MD 1.1 trajectory" in text and "complete" in text
    assert "tracer 30 (mass 2, radius 0.5)" in text and "L_c" in text
    assert f"frames          {t.n_frames}" in text


def test_inspect_collision_log(run, capsys):
    from edmd.io import read_collision_log

    events = read_collision_log(run["log"])
    info = inspect_json(capsys, run["log"])
    assert info["kind"] == "collision log" and info["complete"] and info["n_rows"] == len(events)
    assert info["md_time"] == [events.time[0], events.time[-1]] and info["tracers"] is None
    assert main(["inspect", str(run["log"])]) == 0
    assert "rows            " in capsys.readouterr().out


def test_inspect_edmd_run_file_datasets_in_its_units(run, capsys):
    from edmd.simulation import UNITS

    info = inspect_json(capsys, run["output"])
    data = info["summary_results"]
    assert data["ratios"]["values"] == run["summary"]["ratios"]
    assert data["free_path_edges"]["units"] == UNITS["length"]      # sigma, as the accumulator
    assert data["free_time_edges"]["units"] == UNITS["time"]        # MD time
    assert sum(data["free_path_counts"]["values"]) == run["summary"]["free_paths"]


def test_inspect_cut_short_trajectory(tmp_path, capsys):
    """A writer killed with SIGKILL: inspect says so and how many whole frames it holds."""
    path, _ = killed_writer(tmp_path)
    info = inspect_json(capsys, path)
    assert not info["complete"] and info["status"] == "writing" and info["frames"] >= 3
    assert main(["inspect", str(path)]) == 0
    text = capsys.readouterr().out
    assert "CUT SHORT" in text and f"{info['frames']} whole frames readable" in text


def test_plot_from_the_command_line(run, tmp_path, capsys):
    png = tmp_path / "run.png"
    assert main(["inspect", str(run["trajectory"]), "--plot", str(png)]) == 0
    assert f"picture         {png}" in capsys.readouterr().out
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and 30_000 < len(data) < 400_000
    logged = tmp_path / "logged.png"
    info = inspect_json(capsys, run["trajectory"], "--plot", logged, "--collision-log", run["log"],
                        "--tracers", 2)
    assert info["picture"] == str(logged) and logged.read_bytes()[:4] == b"\x89PNG"


def test_plot_run_from_python(run):
    """The same figure from Python: its panels, labels with units, and how collisions are shown."""
    from edmd.inspection import plot_run

    fig = plot_run(run["trajectory"], tracers=3)
    axes = fig.axes
    assert len(axes) == 6  # five panels and the text panel
    assert axes[3].child_axes[0].get_ylabel() == "gas T / Haff"  # the inset of panel (d)
    labels = [(a.get_xlabel(), a.get_ylabel()) for a in axes[:5]]
    assert labels[0] == ("x (σ, unwrapped)", "y (σ, unwrapped)")
    assert labels[1] == ("x (σ, unwrapped)", "z (σ, unwrapped)")
    assert "HCS time" in labels[3][0] and "T(t)" in labels[3][1]
    assert "HCS time" in labels[4][0] and "σ²" in labels[4][1]
    assert "velocity direction changed" in axes[1].get_title()
    legend = [t.get_text() for t in axes[2].get_legend().get_texts()]
    assert any("measured a2" in t for t in legend) and "Maxwellian" in legend
    assert any("Haff" in t.get_text() for t in axes[3].get_legend().get_texts())
    assert len(axes[0].lines) == 3 * 3  # per tracer: path, collision marks, first frame
    logged = plot_run(run["trajectory"], tracers=3, collision_log=run["log"])
    assert "collision log" in logged.axes[1].get_title()


def test_plot_needs_a_trajectory_and_a_writable_path(run, tmp_path, capsys):
    cases = [
        (["inspect", str(run["output"]), "--plot", str(tmp_path / "x.png")], "--plot"),
        (["inspect", str(run["trajectory"]), "--plot", str(tmp_path / "no" / "x.png")], "no"),
        (["inspect", str(run["trajectory"]), "--plot", str(tmp_path / "x.xyz")], "format"),
        (["inspect", str(run["trajectory"]), "--plot", str(run["trajectory"])], "--plot"),
        (["inspect", str(run["trajectory"]), "--collision-log", str(run["log"])], "--plot"),
        (["inspect", str(run["trajectory"]), "--plot", str(tmp_path / "x.png"),
          "--collision-log", str(run["output"])], "collision log"),
        (["inspect", str(run["trajectory"]), "--tracers", "0"], "--tracers"),
    ]
    for argv, word in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert word in err and err.count("\n") == 1 and "Traceback" not in err, (argv, err)
    assert not (tmp_path / "x.png").exists()


def run_file_lookalikes(directory, good_run):
    """Files that are marked or shaped as run files and logs but are not whole ones."""
    files = []
    make = hdf5_maker(directory, files)
    make("format_only.h5", lambda f: f.attrs.__setitem__("format", "hcs-tracer-run"), "lacks")

    def copy_run(change):
        def build(f):
            with h5py.File(good_run, "r") as g:
                for k, v in g.attrs.items():
                    f.attrs[k] = v
                for k in g:
                    g.copy(g[k], f, name=k)
            change(f)
        return build

    make("no_replicas.h5", copy_run(lambda f: f.__delitem__("replicas")), "/replicas")
    make("bad_json.h5", copy_run(lambda f: f.attrs.__setitem__("units", "{oops")), "units")
    make("summary_no_text.h5", copy_run(lambda f: f["summary"].attrs.__delitem__("summary")),
         "/summary")
    make("replica_no_seed.h5",
         copy_run(lambda f: f["replicas/000000"].attrs.__delitem__("seed")), "/replicas/000000")
    make("replica_named_badly.h5",
         copy_run(lambda f: f["replicas"].move("000000", "first")), "/replicas/first")
    make("log_format_only.h5",
         lambda f: f.attrs.__setitem__("format", "hcs-tracer-collision-log"), "collision log")
    make("other_format.h5", lambda f: f.attrs.__setitem__("format", "something-else"),
         "not an hcs-tracer run file, trajectory or collision log")
    return files


def corrupted_copies(directory, path):
    """Copies of ``path`` with 4000 bytes overwritten in place (same size) at a few offsets."""
    data = path.read_bytes()
    out = []
    for offset in (800, 2000, 5000, len(data) // 3, len(data) // 2):
        copy = directory / f"corrupt_{offset}_{path.name}"
        copy.write_bytes(data[:offset] + b"\xa5" * 4000 + data[offset + 4000:])
        out.append(copy)
    return out


def test_files_corrupted_in_place_give_one_line_or_their_metadata(run, tmp_path, capsys):
    """Bytes overwritten in place: where HDF5 structure is hit, exit 2 with one line naming the
    file; where only raw frame data is hit (no checksums), inspect reads the metadata (exit 0).
    Never a traceback (main would raise)."""
    failed = 0
    for path in corrupted_copies(tmp_path, run["output"]) + corrupted_copies(tmp_path,
                                                                            run["trajectory"]):
        for extra in ([], ["--json"]):
            code = main(["inspect", str(path), *extra])
            err = capsys.readouterr().err
            assert code in (0, 2), path
            if code == 2:
                failed += 1
                assert str(path) in err and err.count("\n") == 1 and "Traceback" not in err
    assert failed >= 4  # the offsets near the start always hit the file's structure


def test_lookalike_files_exit_2_with_one_line(run, tmp_path, capsys):
    """Every kind of lookalike: exit 2, one line naming the file, no traceback."""
    cases = lookalike_files(tmp_path) + run_file_lookalikes(tmp_path, run["output"])
    cases.append((tmp_path / "missing.h5", "does not exist"))
    for path, word in cases:
        for extra in ([], ["--json"]):
            code = main(["inspect", str(path), *extra])
            captured = capsys.readouterr()
            assert code == 2, (path, captured)
            err = captured.err
            assert word in err and str(path) in err, (path, err)
            assert err.count("\n") == 1 and "Traceback" not in err and captured.out == ""

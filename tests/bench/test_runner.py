"""The runner with small fake tracks (test doubles): skip, failure, resumability, current-stamp logic."""

from __future__ import annotations

import json
import sys
import textwrap

import pandas as pd
import pytest

from bench.__main__ import main
from bench.runner import RunSettings, run, track_key
from dataformat.seal import seal


def _dataset(tmp_path):
    d = tmp_path / "data" / "fake"
    d.mkdir(parents=True)
    (d / "manifest.jsonl").write_text("")
    seal(d, {"name": "fake", "totals": {"frames": 2}})
    (d / "SHA256SUMS").write_text("abc  scenes/room_0000/frames/000000.exr\n")  # what the fingerprint reads
    return d


class _Calls:
    def __init__(self):
        self.n = {}

    def hit(self, name):
        self.n[name] = self.n.get(name, 0) + 1


def _registry(calls, fail_once_dir=None):
    class Counting:
        name = "counting"

        def skip_reason(self, ctx):
            return None

        def run(self, ctx):
            calls.hit(self.name)
            pd.DataFrame({"seed": [ctx.seed], "profile": [ctx.profile], "wall_s": [0.0]}).to_csv(
                ctx.out_dir / "rows.csv", index=False)

        def report(self, out_dir):
            return "counting report\n"

    class Skipping(Counting):
        name = "skipping"

        def skip_reason(self, ctx):
            return "no ior pass in this dataset"

    class Failing(Counting):
        name = "failing"

        def run(self, ctx):
            calls.hit(self.name)
            raise RuntimeError("boom in failing track")

    class Resuming(Counting):
        """Writes part 1, fails the first time; the second run must find part 1 and finish."""

        name = "resuming"

        def run(self, ctx):
            calls.hit(self.name)
            part = ctx.out_dir / "part1.csv"
            if not part.exists():
                part.write_text("x\n1\n")
                raise RuntimeError("interrupted after part 1")
            (ctx.out_dir / "part2.csv").write_text("x\n2\n")

    return {"counting": Counting, "skipping": Skipping, "failing": Failing, "resuming": Resuming}


def _settings(tmp_path, data, **kw):
    return RunSettings(dataset_dir=data, out_dir=tmp_path / "results" / "fake", profile="quick", **kw)


class TestRunner:
    def test_skip_fail_and_current(self, tmp_path):
        data, calls = _dataset(tmp_path), _Calls()
        reg = _registry(calls)
        s = _settings(tmp_path, data)
        status = {o.name: o.status for o in run(s, progress=False, registry=reg)}
        assert status == {"counting": "done", "skipping": "skipped", "failing": "failed", "resuming": "failed"}
        out = s.out_dir
        assert json.loads((out / "skipped.json").read_text()) == {"skipping": "no ior pass in this dataset"}
        rec = json.loads((out / "run.json").read_text())
        assert "boom in failing track" in rec["tracks"]["failing"]["traceback"]
        assert "Traceback" in rec["tracks"]["failing"]["traceback"]
        assert set(rec["versions"]) >= {"torch", "bpy", "numpy", "open3d"} and rec["machine"]["cores"] >= 1
        assert rec["seeds"] == {"base": 0} and "gaussian_weights=True" in rec["ssim_call"]
        assert rec["tracks"]["counting"]["wall_s"] >= 0 and rec["finished"]
        for name in ("counting", "skipping", "failing"):  # a fixed CPU workload timed around every track
            cal = rec["tracks"][name]["calibration"]
            assert set(cal) == {"before", "after"}
            assert all(cal[k][m] > 0 for k in cal for m in ("matmul_s", "python_loop_s")), cal

        # Second run: counting is current (not re-run, wall time kept), resuming resumes and finishes.
        status = {o.name: o.status for o in run(s, progress=False, registry=reg)}
        assert status["counting"] == "current" and calls.n["counting"] == 1
        assert status["resuming"] == "done" and (out / "resuming" / "part1.csv").exists()
        assert (out / "resuming" / "part2.csv").exists() and calls.n["resuming"] == 2
        rec2 = json.loads((out / "run.json").read_text())
        assert rec2["tracks"]["counting"]["wall_s"] == rec["tracks"]["counting"]["wall_s"]
        # a current track keeps the calibration of the run that made its results, and records this run's beside it
        assert rec2["tracks"]["counting"]["calibration"] == rec["tracks"]["counting"]["calibration"]
        assert rec2["tracks"]["counting"]["calibration_now"]["before"]["matmul_s"] > 0

    def test_force_and_changed_inputs_rerun(self, tmp_path):
        data, calls = _dataset(tmp_path), _Calls()
        reg = {"counting": _registry(calls)["counting"]}
        s = _settings(tmp_path, data)
        run(s, progress=False, registry=reg)
        (s.out_dir / "counting" / "stale.txt").write_text("left from an old run")
        run(s, progress=False, registry=reg)
        assert calls.n["counting"] == 1
        run(_settings(tmp_path, data, force=True), progress=False, registry=reg)
        assert calls.n["counting"] == 2 and not (s.out_dir / "counting" / "stale.txt").exists()  # fresh folder
        (data / "SHA256SUMS").write_text("def  scenes/room_0000/frames/000000.exr\n")  # the dataset changed
        [o] = run(s, progress=False, registry=reg)
        assert o.status == "done" and calls.n["counting"] == 3
        run(_settings(tmp_path, data, seed=1), progress=False, registry=reg)  # another seed
        assert calls.n["counting"] == 4
        assert pd.read_csv(s.out_dir / "counting" / "rows.csv")["seed"].tolist() == [1]
        run(_settings(tmp_path, data, seed=1), progress=False, registry=reg)
        assert calls.n["counting"] == 4

    def test_changed_track_source_reruns(self, tmp_path, monkeypatch):
        data = _dataset(tmp_path)
        mod = tmp_path / "fake_track_mod.py"
        body = """
            import pandas as pd
            class T:
                name = "t"
                def skip_reason(self, ctx): return None
                def run(self, ctx): pd.DataFrame({{"v": [{v}], "wall_s": [0.0]}}).to_csv(ctx.out_dir / "t.csv")
                def report(self, out_dir): return ""
        """
        mod.write_text(textwrap.dedent(body.format(v=1)))
        monkeypatch.syspath_prepend(str(tmp_path))
        monkeypatch.delitem(sys.modules, "fake_track_mod", raising=False)
        reg = {"t": "fake_track_mod:T"}
        s = _settings(tmp_path, data)
        import fake_track_mod

        k1 = track_key(fake_track_mod.T(), data, "quick", 0)
        assert [o.status for o in run(s, progress=False, registry=reg)] == ["done"]
        assert [o.status for o in run(s, progress=False, registry=reg)] == ["current"]
        mod.write_text(textwrap.dedent(body.format(v=2)))  # the track's source changed on disk
        assert track_key(fake_track_mod.T(), data, "quick", 0) != k1
        assert [o.status for o in run(s, progress=False, registry=reg)] == ["done"]
        assert track_key(fake_track_mod.T(), data, "default", 0) != track_key(fake_track_mod.T(), data, "quick", 0)

    def test_lazily_imported_dependency_is_hashed(self, tmp_path, monkeypatch):
        # A first-party helper imported inside run() (a lazy import) decides the results too.
        import bench.runner as R

        pkg = tmp_path / "fakepkg"
        pkg.mkdir()
        (pkg / "__init__.py").write_text("")
        (pkg / "helper.py").write_text("VALUE = 1\n")
        (tmp_path / "fake_lazy_track.py").write_text(textwrap.dedent("""
            class T:
                name = "t"
                def skip_reason(self, ctx): return None
                def run(self, ctx):
                    from fakepkg import helper
                def report(self, out_dir): return ""
        """))
        monkeypatch.syspath_prepend(str(tmp_path))
        monkeypatch.setattr(R, "_FIRST_PARTY", (*R._FIRST_PARTY, "fakepkg"))
        import fake_lazy_track

        data = _dataset(tmp_path)
        names = {p.name for p in R.track_sources(fake_lazy_track.T())}
        assert {"fake_lazy_track.py", "helper.py", "__init__.py"} <= names
        k1 = track_key(fake_lazy_track.T(), data, "quick", 0)
        (pkg / "helper.py").write_text("VALUE = 2\n")
        assert track_key(fake_lazy_track.T(), data, "quick", 0) != k1

    def test_cli_exit_code_and_errors(self, tmp_path, capsys):
        data, calls = _dataset(tmp_path), _Calls()
        reg = _registry(calls)
        out = tmp_path / "results" / "fake"
        argv = ["run", str(data), "--profile", "quick", "--out", str(out), "--no-progress", "--device", "cpu"]
        assert main([*argv, "--tracks", "counting,skipping"], registry=reg) == 0
        assert main([*argv, "--tracks", "failing"], registry=reg) == 1
        assert "failed tracks: failing" in capsys.readouterr().err
        assert main([*argv, "--tracks", "nope"], registry=reg) == 2
        assert "unknown track 'nope'" in capsys.readouterr().err
        assert main(["run", str(tmp_path / "missing"), "--out", str(out), "--no-progress"], registry=reg) == 2
        assert "missing: no such dataset folder" in capsys.readouterr().err
        (data / ".s2m-unsealed").write_text("{}")  # a build running or killed: refused before any track runs
        assert main([*argv, "--tracks", "counting"], registry=reg) == 2
        assert "fake: unsealed — a build started at an unknown time" in capsys.readouterr().err
        (data / ".s2m-unsealed").unlink()
        assert main([*argv, "--tracks", ","], registry=reg) == 2
        assert "--tracks ',' names no track" in capsys.readouterr().err
        assert main([*argv[:-2], "--device", "tpu", "--tracks", "counting"], registry=reg) == 2
        assert "--device 'tpu': expected cpu, cuda or cuda:N" in capsys.readouterr().err
        with pytest.raises(SystemExit):
            main([*argv, "--profile", "huge"], registry=reg)


def test_cpu_calibration_is_short_and_restores_the_thread_count():
    import torch

    from bench.runner import cpu_calibration

    threads = torch.get_num_threads()
    cal = cpu_calibration()
    assert set(cal) == {"matmul_s", "python_loop_s"}
    assert all(0 < v < 10 for v in cal.values()), cal  # seconds; generous: a loaded machine, not a speed test
    assert torch.get_num_threads() == threads
